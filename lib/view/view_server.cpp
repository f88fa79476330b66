#include "gf/view/view_server.h"

#include <sys/socket.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <list>
#include <mutex>
#include <optional>
#include <string_view>
#include <thread>

#include <fmt/core.h>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/runtime/command_language.h"
#include "view_assets.h"
#include "view_protocol.h"

namespace gf {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

std::vector<ViewModel> load_view_models(const std::vector<std::string>& paths) {
  std::vector<ViewModel> out;
  for (const std::string& p : paths) {
    ViewModel m;
    m.path = p;
    m.name = std::filesystem::path(p).filename().string();
    try {
      m.op = load_greens_operator(p);
    } catch (const Error& e) {
      // The loaders' messages name the file already ("PATH: not an HDF5 file ...").
      const std::string what = e.what();
      throw Error(what.rfind(p, 0) == 0 ? what : fmt::format("{}: not a gf model ({})", p, what));
    }
    out.push_back(std::move(m));
  }
  return out;
}

namespace {

double us_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
}

std::string json_string(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\')
      out += std::string("\\") + c;
    else if (static_cast<unsigned char>(c) < 0x20)
      out += fmt::format("\\u{:04x}", static_cast<int>(c));
    else
      out += c;
  }
  return out + "\"";
}

}  // namespace

struct ViewServer::Impl {
  std::vector<ViewModel> models;
  std::vector<std::string> model_messages;  // the binary model message of each (formats/view.md)
  std::string models_json;
  ViewServerOptions options;
  asio::io_context ioc;
  tcp::acceptor acceptor{ioc};
  std::uint16_t port = 0;
  std::atomic<bool> stopping{false};

  std::mutex mutex;  // guards the fields below
  struct Connection {
    std::thread thread;
    bool done = false;  // its session returned: join() is prompt
  };
  std::list<Connection> connections;
  std::list<int> sockets;  // native handles of live connections, to shut them down at stop()
  int websockets = 0;
  ViewCounters counters;
  std::int64_t next_client = 1;

  void accept_next();
  void session(tcp::socket socket, std::int64_t client);
  void session_body(tcp::socket& socket, std::int64_t client);
  void serve_websocket(tcp::socket& socket, http::request<http::string_body>& req, int model, std::int64_t client);
};

ViewServer::ViewServer(std::vector<ViewModel> models, ViewServerOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  if (models.empty()) throw Error("gf-view: no model to serve");
  s.models = std::move(models);
  s.options = std::move(options);
  std::string list;
  for (std::size_t i = 0; i < s.models.size(); ++i) {
    const ViewModel& m = s.models[i];
    s.model_messages.push_back(view::encode_model_message(*m.op, static_cast<int>(i)));
    list += fmt::format(
        "{}{{\"index\":{},\"name\":{},\"kind\":{},\"vertices\":{},\"free\":{},\"levels\":{},\"youngs_modulus\":{:.17g},"
        "\"poisson_ratio\":{:.17g},\"size\":{:.17g}}}",
        i ? "," : "", i, json_string(m.name), json_string(m.op->kind()), m.op->num_vertices(),
        m.op->support().num_free(), m.op->mesh().levels, m.op->youngs_modulus(), m.op->poisson_ratio(),
        view::bounding_box_diagonal(*m.op));
  }
  s.models_json = fmt::format("{{\"protocol\":{},\"max_message_bytes\":{},\"models\":[{}]}}", view::protocol_version,
                              s.options.max_message_bytes, list);

  boost::system::error_code ec;
  const asio::ip::address address = asio::ip::make_address(s.options.host, ec);
  if (ec) throw Error(fmt::format("cannot listen on {}: not an IP address (give one, e.g. 127.0.0.1)", s.options.host));
  const tcp::endpoint endpoint(address, s.options.port);
  const std::string where = fmt::format("{}:{}", s.options.host, s.options.port);
  s.acceptor.open(endpoint.protocol(), ec);
  if (!ec) s.acceptor.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) s.acceptor.bind(endpoint, ec);
  if (ec == asio::error::address_in_use)
    throw Error(
        fmt::format("cannot listen on {}: the port is in use (another gf-view? try --port 0 for a free one)", where));
  if (!ec) s.acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) throw Error(fmt::format("cannot listen on {}: {}", where, ec.message()));
  s.port = s.acceptor.local_endpoint().port();
}

ViewServer::~ViewServer() {
  stop();
  std::list<Impl::Connection> connections;
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    connections.swap(impl_->connections);
  }
  for (Impl::Connection& c : connections)
    if (c.thread.joinable()) c.thread.join();
}

std::uint16_t ViewServer::port() const { return impl_->port; }
std::string ViewServer::url() const {
  const std::string& h = impl_->options.host;
  return fmt::format("http://{}:{}/", h.find(':') != std::string::npos ? "[" + h + "]" : h, impl_->port);
}

ViewCounters ViewServer::counters() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->counters;
}

void ViewServer::run() {
  impl_->accept_next();
  impl_->ioc.run();
}

void ViewServer::stop() {
  Impl& s = *impl_;
  if (s.stopping.exchange(true)) return;
  asio::post(s.ioc, [&s] {
    boost::system::error_code ec;
    s.acceptor.close(ec);
  });
  s.ioc.stop();
  std::lock_guard<std::mutex> lock(s.mutex);
  for (int fd : s.sockets) ::shutdown(fd, SHUT_RDWR);  // wakes the connection threads' blocking reads
}

void ViewServer::Impl::accept_next() {
  acceptor.async_accept([this](boost::system::error_code ec, tcp::socket socket) {
    if (stopping) return;
    if (!ec) {
      std::lock_guard<std::mutex> lock(mutex);
      // Threads of finished connections are joined here, so that a long run keeps no garbage.
      for (auto it = connections.begin(); it != connections.end();) {
        if (it->done) {
          it->thread.join();
          it = connections.erase(it);
        } else {
          ++it;
        }
      }
      // Plain HTTP connections count too (a page's few, kept alive), so idle sockets cannot pile up threads.
      if (connections.size() >= 4 * static_cast<std::size_t>(options.max_clients)) {
        notice("gf-view: {} connections open already; refusing another", connections.size());
        boost::system::error_code ignored;
        socket.close(ignored);
        accept_next();
        return;
      }
      const std::int64_t client = next_client++;
      Connection& c = connections.emplace_back();
      c.thread = std::thread([this, client, &c, sock = std::move(socket)]() mutable {
        session(std::move(sock), client);
        std::lock_guard<std::mutex> done_lock(mutex);
        c.done = true;
      });
    } else {
      notice("gf-view: accept failed: {}", ec.message());
    }
    accept_next();
  });
}

namespace {

struct Asset {
  std::string_view type;
  std::string_view body;
};

std::optional<Asset> asset_for(std::string_view target) {
  const std::size_t q = target.find('?');
  if (q != std::string_view::npos) target = target.substr(0, q);
  if (target == "/") target = "/index.html";
  for (const view::EmbeddedFile& f : view::embedded_files())
    if (target == f.path) return Asset{f.type, std::string_view(reinterpret_cast<const char*>(f.data), f.size)};
  return std::nullopt;
}

// The model index in "/ws?model=K" (0 without one), -1 when malformed.
int model_of(std::string_view target, std::size_t count) {
  const std::size_t q = target.find('?');
  if (q == std::string_view::npos) return 0;
  std::string_view query = target.substr(q + 1);
  if (query.rfind("model=", 0) != 0) return -1;
  query.remove_prefix(6);
  int k = 0;
  if (query.empty() || query.size() > 6) return -1;
  for (char c : query) {
    if (c < '0' || c > '9') return -1;
    k = 10 * k + (c - '0');
  }
  return k < static_cast<int>(count) ? k : -1;
}

}  // namespace

void ViewServer::Impl::session(tcp::socket socket, std::int64_t client) {
  const int fd = socket.native_handle();
  {
    std::lock_guard<std::mutex> lock(mutex);
    sockets.push_back(fd);
  }
  session_body(socket, client);
  boost::system::error_code ec;
  socket.shutdown(tcp::socket::shutdown_both, ec);
  {
    std::lock_guard<std::mutex> lock(mutex);
    sockets.remove(fd);
  }
  socket.close(ec);
}

void ViewServer::Impl::session_body(tcp::socket& socket, std::int64_t client) {
  boost::system::error_code ec;
  socket.set_option(tcp::no_delay(true), ec);  // frames are small and latency is the point
  // Room in the kernel for a whole frame (the dragon's is 60 KB), so that a write returns at once
  // instead of waiting for a busy browser to drain a small initial window.
  socket.set_option(asio::socket_base::send_buffer_size(1 << 20), ec);
  try {
    beast::flat_buffer buffer;
    for (;;) {
      http::request_parser<http::string_body> parser;
      parser.header_limit(8192);
      parser.body_limit(options.max_message_bytes);
      http::read(socket, buffer, parser, ec);
      if (ec == http::error::end_of_stream || ec == asio::error::eof || stopping) break;
      if (ec) {
        http::response<http::string_body> res{http::status::bad_request, 11};
        res.set(http::field::content_type, "text/plain");
        res.set(http::field::connection, "close");
        res.body() = fmt::format("bad request: {}\n", ec.message());
        res.prepare_payload();
        boost::system::error_code ignored;
        http::write(socket, res, ignored);
        break;
      }
      http::request<http::string_body> req = parser.release();
      if (websocket::is_upgrade(req)) {
        const std::string_view target(req.target().data(), req.target().size());
        const int model = model_of(target, models.size());
        bool full = false;
        {
          std::lock_guard<std::mutex> lock(mutex);
          full = websockets >= options.max_clients;
          if (!full && target.rfind("/ws", 0) == 0 && model >= 0) ++websockets;
        }
        if (target.rfind("/ws", 0) != 0 || model < 0 || full) {
          http::response<http::string_body> res{full ? http::status::service_unavailable : http::status::not_found,
                                                req.version()};
          res.set(http::field::content_type, "text/plain");
          res.body() = full ? fmt::format("gf-view serves {} clients at once\n", options.max_clients)
                            : fmt::format("no WebSocket at {} (use /ws?model=0..{})\n", target, models.size() - 1);
          res.prepare_payload();
          http::write(socket, res);
          break;
        }
        serve_websocket(socket, req, model, client);
        std::lock_guard<std::mutex> lock(mutex);
        --websockets;
        break;
      }
      http::response<http::string_body> res{http::status::ok, req.version()};
      res.set(http::field::server, "gf-view");
      res.set(http::field::cache_control, "no-cache");
      res.keep_alive(req.keep_alive());
      const std::string_view target(req.target().data(), req.target().size());
      if (req.method() != http::verb::get && req.method() != http::verb::head) {
        res.result(http::status::method_not_allowed);
        res.set(http::field::content_type, "text/plain");
        res.body() = "gf-view answers GET only\n";
      } else if (target == "/models.json") {
        res.set(http::field::content_type, "application/json");
        res.body() = models_json;
      } else if (const std::optional<Asset> a = asset_for(target)) {
        res.set(http::field::content_type, std::string(a->type) + "; charset=utf-8");
        res.body() = std::string(a->body);
      } else {
        res.result(http::status::not_found);
        res.set(http::field::content_type, "text/plain");
        res.body() = fmt::format("not found: {}\n", target);
      }
      res.prepare_payload();
      if (req.method() == http::verb::head) res.body().clear();
      http::write(socket, res);
      if (!res.keep_alive()) break;
    }
  } catch (const std::exception& e) {
    // A client that went away mid-response: its connection ends, the server goes on.
    if (!stopping) detail("gf-view: client {}: {}", client, e.what());
  }
}

void ViewServer::Impl::serve_websocket(tcp::socket& socket, http::request<http::string_body>& req, int model,
                                       std::int64_t client) {
  websocket::stream<tcp::socket&> ws(socket);
  ws.read_message_max(options.max_message_bytes);
  ws.auto_fragment(false);
  ws.set_option(websocket::stream_base::decorator(
      [](websocket::response_type& res) { res.set(http::field::server, "gf-view"); }));
  try {
    ws.accept(req);
  } catch (const std::exception& e) {
    notice("gf-view: client {}: WebSocket handshake failed: {}", client, e.what());
    std::lock_guard<std::mutex> lock(mutex);
    ++counters.dropped;
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex);
    ++counters.connections;
  }
  detail("gf-view: client {} opened {}", client, models[static_cast<std::size_t>(model)].name);
  try {
    Simulator sim(models[static_cast<std::size_t>(model)].op, options.simulator);
    std::optional<SolveReport> solved;
    CommandInterpreter interpreter(sim, [&](const SolveReport& r) { solved = r; });
    view::FrameEncoder encoder;
    std::int64_t line = 0;
    std::string reply;
    ws.binary(true);
    ws.write(asio::buffer(model_messages[static_cast<std::size_t>(model)]));
    beast::flat_buffer in;
    for (;;) {
      in.clear();
      ws.read(in);
      if (!ws.got_text()) {
        reply = fmt::format("error {}: a binary message is not a command (send command lines as text)\n", ++line);
        ws.text(true);
        ws.write(asio::buffer(reply));
        continue;
      }
      const std::string text = beast::buffers_to_string(in.data());
      std::string_view rest(text);
      bool open = true;
      while (open && !rest.empty()) {
        const std::size_t nl = rest.find('\n');
        const std::string_view one = rest.substr(0, nl);
        rest = nl == std::string_view::npos ? std::string_view() : rest.substr(nl + 1);
        reply.clear();
        solved.reset();
        const auto t0 = std::chrono::steady_clock::now();
        open = interpreter.execute_line(one, ++line, reply);
        // Field time: what the command took beyond the solve (parsing, the reply), then the field.
        const std::string* frame =
            solved ? &encoder.encode(sim, *solved, us_since(t0) - solved->microseconds) : nullptr;
        const auto t1 = std::chrono::steady_clock::now();
        if (!reply.empty()) {
          ws.text(true);
          ws.write(asio::buffer(reply));
        }
        if (frame) {
          ws.binary(true);
          ws.write(asio::buffer(*frame));
          encoder.sent(us_since(t1));  // the reply and the frame
          std::lock_guard<std::mutex> lock(mutex);
          ++counters.frames;
        }
      }
      if (!open) {
        ws.close(websocket::close_code::normal);
        break;
      }
    }
  } catch (const boost::system::system_error& e) {
    const boost::system::error_code& code = e.code();
    if (code == websocket::error::closed || stopping) return;  // the client closed: a normal end
    if (code == asio::error::eof) {
      notice("gf-view: client {} left without closing its WebSocket", client);
      std::lock_guard<std::mutex> lock(mutex);
      ++counters.dropped;
      return;
    }
    const bool too_big = code == websocket::error::message_too_big;
    notice("gf-view: client {}: {}; its connection is closed, the server goes on", client,
           too_big ? fmt::format("a message over {} bytes", options.max_message_bytes) : code.message());
    std::lock_guard<std::mutex> lock(mutex);
    ++counters.dropped;
  } catch (const std::exception& e) {
    notice("gf-view: client {}: {}; its connection is closed, the server goes on", client, e.what());
    std::lock_guard<std::mutex> lock(mutex);
    ++counters.dropped;
  }
}

}  // namespace gf
