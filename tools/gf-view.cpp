// gf-view: press on a model in a browser and watch it answer. A local server (one page and a
// WebSocket on one port, formats/view.md) runs the model's Simulator for each page connected.
#include <csignal>
#include <cstdio>
#include <string>
#include <vector>

#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/view/view_server.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{
      "Serve a model to a browser: a page (three.js, embedded: works offline) shows the surface coloured by\n"
      "displacement magnitude; drag with the mouse to press a spherical probe into it and read the contact force,\n"
      "contact vertex count, constraint level and solve time. With two models (dense and compressed) the page\n"
      "switches between them. The WebSocket takes the command language of gf-simulate --stream\n"
      "(formats/stream.md, formats/view.md). Binds the loopback address unless --host says otherwise.\n\n"
      "Examples:\n"
      "  gf-view dragon.greens.h5                        # then open http://127.0.0.1:8080/\n"
      "  gf-view dragon.greens.h5 dragon.sparse.h5 --port 9000\n"
      "  gf-view ico.greens.h5 --port 0                  # a free port, printed on stderr",
      "gf-view"};
  std::vector<std::string> paths;
  gf::ViewServerOptions options;
  int port = 8080;
  // A probe is a sphere: check penetration near it only and evaluate the field there (the page then
  // asks for the whole field once per frame), as the C API does (SimulatorOptions::local_contact).
  options.simulator.local_contact = true;
  bool whole_field_contact = false;
  app.add_option("models", paths,
                 "Model files (gf-greens, gf-wavelet-greens, gf-sparse-greens, gf-hier-greens): "
                 "one, or a dense and a compressed one to switch between")
      ->required()
      ->expected(1, 2);
  app.add_option("--port", port, "TCP port (0: a free one)")->check(CLI::Range(0, 65535));
  app.add_option("--host", options.host, "Address to bind (127.0.0.1: this machine only)");
  app.add_option("--max-clients", options.max_clients, "WebSocket connections at once")->check(CLI::Range(1, 1024));
  app.add_option("--max-contact-iterations", options.simulator.max_contact_iterations, "Active-set rounds per solve")
      ->check(CLI::Range(1, 100000));
  app.add_option("--budget-us", options.simulator.budget_us,
                 "Per-solve time budget in microseconds for hierarchical models (0: none)")
      ->check(gf::tool::finite_non_negative);
  app.add_flag("--whole-field-contact", whole_field_contact,
               "Check every vertex against the sphere in every active-set round (as gf-simulate does) instead of "
               "only the vertices near it");
  return gf::tool::run(app, argc, argv, [&] {
    options.simulator.local_contact = !whole_field_contact;
    std::signal(SIGPIPE, SIG_IGN);  // a page closed mid-frame is an error of that connection, not of the server
    options.port = static_cast<std::uint16_t>(port);
    std::vector<gf::ViewModel> models = gf::load_view_models(paths);
    for (const gf::ViewModel& m : models) gf::detail("{}: {} vertices, {}", m.path, m.op->num_vertices(), m.op->kind());
    gf::ViewServer server(std::move(models), options);
    // Always printed (also with -q): a test or script reads the port from this line.
    fmt::print(stderr, "gf-view: serving {}\n", server.url());
    std::fflush(stderr);
    server.run();
  });
}
