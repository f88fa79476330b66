// gf-view's server: one page and a WebSocket on one port (formats/view.md), so that a person can
// press on a model in a browser and watch it answer.
//
//   HTTP     GET / (the page), its scripts (three.js, embedded at build time: no network needed),
//            GET /models.json (the models served).
//   /ws?model=K  a WebSocket: the model message (rest mesh, normals, bounding box), then command
//            lines of the stream language (formats/stream.md) in text messages; each reply line
//            comes back as text, and every successful `solve` is followed by a binary frame: a
//            header (frame number, force, contact count, level, timings) and the displacements.
//
// Each connection gets its own Simulator on the shared, immutable model (GreensOperator is const
// and shared by pointer), so clients cannot disturb each other; a connection runs in its own
// thread, and a client that misbehaves or vanishes ends only its own connection.
//
// Units: the model's (lengths as the mesh, forces in the pressure unit of E times length²).
#pragma once
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"

namespace gf {

struct ViewModel {
  std::string name;  // what the page shows: the file's name
  std::string path;  // as given
  std::shared_ptr<const GreensOperator> op;
};

// Loads each file (gf-greens, gf-wavelet-greens, gf-sparse-greens or gf-hier-greens). Throws
// gf::Error "PATH: not a gf model (...)" for a file that does not open as one, naming it.
std::vector<ViewModel> load_view_models(const std::vector<std::string>& paths);

struct ViewServerOptions {
  std::string host = "127.0.0.1";        // an IP address to bind (loopback by default: nothing leaves the machine)
  std::uint16_t port = 8080;             // 0: the system picks a free port (port() tells which)
  std::size_t max_message_bytes = 4096;  // a longer WebSocket message closes its connection (1009)
  int max_clients = 16;                  // WebSocket connections at once; more are refused (HTTP 503),
                                         // and TCP connections of any kind beyond 4x this are closed at once
  SimulatorOptions simulator;            // for every connection's Simulator
};

// Per-server counts, for tests and the tool's exit report.
struct ViewCounters {
  std::int64_t connections = 0;  // WebSocket connections accepted
  std::int64_t frames = 0;       // binary frames sent
  std::int64_t dropped = 0;      // connections that ended in an error (oversize, bad framing, a vanished client)
};

class ViewServer {
 public:
  // Binds and listens. Throws gf::Error "cannot listen on HOST:PORT: MESSAGE" (a port in use, a
  // host that is not an address of this machine) and for an empty model list.
  ViewServer(std::vector<ViewModel> models, ViewServerOptions options);
  ~ViewServer();  // stop(), and waits for every connection's thread
  ViewServer(const ViewServer&) = delete;
  ViewServer& operator=(const ViewServer&) = delete;

  std::uint16_t port() const;
  std::string url() const;  // http://HOST:PORT/

  // Serves until stop() (from another thread). Errors of one connection are reported on stderr
  // (gf::notice) and end that connection only.
  void run();
  void stop();

  ViewCounters counters() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gf
