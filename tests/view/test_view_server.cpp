// gf-view's server as clients meet it (formats/view.md): the page and the model list over HTTP,
// command lines in and stream replies plus binary frames out over the WebSocket, and every kind of
// bad input ending at most its own connection while other clients are still served.
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <sys/socket.h>
#include <sys/time.h>

#include <fmt/core.h>
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include "gf/core/error.h"
#include "gf/runtime/command_language.h"
#include "gf/runtime/simulator.h"
#include "gf/view/view_server.h"
#include "sphere_models.h"
#include "test_support.h"

using namespace gf;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

namespace {

const std::vector<ViewModel>& models() {
  static const std::vector<ViewModel> m = load_view_models({test::sphere_greens_file(2)});
  return m;
}

// A server on a free loopback port, running in its own thread for the test's length.
struct Running {
  std::unique_ptr<ViewServer> server;
  std::thread thread;
  explicit Running(ViewServerOptions o = {}) {
    o.port = 0;
    server = std::make_unique<ViewServer>(models(), o);
    thread = std::thread([this] { server->run(); });
  }
  ~Running() {
    server->stop();
    thread.join();
  }
  std::uint16_t port() const { return server->port(); }
};

struct Client {
  asio::io_context ioc;
  websocket::stream<tcp::socket> ws{ioc};
  explicit Client(std::uint16_t port, const std::string& target = "/ws?model=0") {
    ws.next_layer().connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    ws.handshake(fmt::format("127.0.0.1:{}", port), target);
  }
  // The next message, and whether it was text.
  std::pair<std::string, bool> read() {
    beast::flat_buffer b;
    ws.read(b);
    return {beast::buffers_to_string(b.data()), ws.got_text()};
  }
  void send(const std::string& text) {
    ws.text(true);
    ws.write(asio::buffer(text));
  }
};

http::response<http::string_body> get(std::uint16_t port, const std::string& target,
                                      http::verb verb = http::verb::get) {
  asio::io_context ioc;
  tcp::socket s(ioc);
  s.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  http::request<http::string_body> req{verb, target, 11};
  req.set(http::field::host, "127.0.0.1");
  req.keep_alive(false);
  http::write(s, req);
  beast::flat_buffer b;
  http::response_parser<http::string_body> parser;
  parser.body_limit(64 << 20);
  http::read(s, b, parser);
  return parser.release();
}

template <class T>
T at(const std::string& m, std::size_t offset) {
  T v;
  std::memcpy(&v, m.data() + offset, sizeof(T));
  return v;
}

// The top vertex of the model: a probe line against it.
std::string poke_line(double depth) {
  const MultiresMesh& mesh = models()[0].op->mesh();
  Eigen::Index top = 0;
  mesh.V.col(2).maxCoeff(&top);
  return fmt::format("probe tool {:.17g} {:.17g} {:.17g} 0 0 1 0.3 {}", mesh.V(top, 0), mesh.V(top, 1), mesh.V(top, 2),
                     depth);
}

bool is_served(std::uint16_t port) {
  Client c(port);
  const auto model = c.read();
  c.send("solve");
  const bool ok = c.read().first.rfind("ok force ", 0) == 0 && c.read().first.substr(0, 4) == "GFVF";
  c.ws.close(websocket::close_code::normal);
  return ok;
}

}  // namespace

TEST(ViewServer, ServesThePageItsScriptsAndTheModelList) {
  Running r;
  const auto page = get(r.port(), "/");
  EXPECT_EQ(page.result(), http::status::ok);
  EXPECT_NE(page.body().find("importmap"), std::string::npos);
  EXPECT_NE(page[http::field::content_type].find("text/html"), std::string::npos);
  std::ifstream three(std::string(GF_SOURCE_DIR) + "/lib/view/web/node_modules/three/build/three.core.js",
                      std::ios::binary);
  const std::string want((std::istreambuf_iterator<char>(three)), std::istreambuf_iterator<char>());
  EXPECT_EQ(get(r.port(), "/three.core.js").body(), want);  // embedded byte for byte
  const std::string list = get(r.port(), "/models.json").body();
  EXPECT_NE(list.find("\"vertices\":162"), std::string::npos) << list;
  EXPECT_NE(list.find("\"max_message_bytes\":4096"), std::string::npos) << list;
  EXPECT_EQ(get(r.port(), "/nothing-here").result(), http::status::not_found);
  EXPECT_EQ(get(r.port(), "/", http::verb::post).result(), http::status::method_not_allowed);
}

TEST(ViewServer, SendsTheModelThenStreamRepliesAndAFramePerSolve) {
  Running r;
  Client c(r.port());
  const auto [model, text] = c.read();
  ASSERT_FALSE(text);
  ASSERT_EQ(model.substr(0, 4), "GFVM");
  const std::uint32_t n = at<std::uint32_t>(model, 8), m = at<std::uint32_t>(model, 12);
  EXPECT_EQ(n, 162u);
  EXPECT_EQ(m, 320u);
  EXPECT_EQ(model.size(), 64 + 12u * n + 12u * n + 12u * m + n);

  c.send(poke_line(0.02) + "\nsolve");
  EXPECT_EQ(c.read().first, "ok\n");
  const std::string reply = c.read().first;
  ASSERT_EQ(reply.rfind("ok force ", 0), 0u) << reply;
  const auto [frame, frame_text] = c.read();
  ASSERT_FALSE(frame_text);
  ASSERT_EQ(frame.substr(0, 4), "GFVF");
  EXPECT_EQ(at<std::uint16_t>(frame, 4), 1);
  EXPECT_EQ(at<std::uint32_t>(frame, 8), 1u);
  ASSERT_EQ(at<std::uint32_t>(frame, 12), n);
  ASSERT_EQ(frame.size(), 72 + 6u * n);

  // The same lines on a simulator of our own: the reply's force, the frame's force and field.
  Simulator sim(models()[0].op);
  CommandInterpreter in(sim);
  std::string mine;
  in.execute_line(poke_line(0.02), 1, mine);
  in.execute_line("solve", 2, mine);
  EXPECT_EQ(reply.substr(0, reply.find(" us ")), mine.substr(3, mine.find(" us ") - 3));
  for (int k = 0; k < 3; ++k)
    EXPECT_EQ(at<double>(frame, 16 + 8 * static_cast<std::size_t>(k)), sim.constraint_force()[k]);
  EXPECT_EQ(at<std::uint32_t>(frame, 40), static_cast<std::uint32_t>(sim.last_report().contact_vertices));
  EXPECT_GT(at<float>(frame, 52), 0.f);  // the solve's microseconds
  const double scale = at<float>(frame, 64);
  const Eigen::MatrixXd& u = sim.displacements();
  ASSERT_GT(scale, 0);
  for (std::uint32_t v = 0; v < n; ++v)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(at<std::int16_t>(frame, 72 + 2 * (3 * v + static_cast<std::uint32_t>(k))) * scale, u(v, k),
                  0.5 * scale * 1.0001);

  // Solving again without a change: the frame says "unchanged" and carries no displacements.
  c.send("solve");
  c.read();
  const std::string again = c.read().first;
  EXPECT_EQ(at<std::uint32_t>(again, 8), 2u);
  EXPECT_EQ(at<std::uint16_t>(again, 6) & 1, 1);
  EXPECT_EQ(again.size(), 72u);
}

TEST(ViewServer, MalformedLinesAndBinaryMessagesGetErrorRepliesAndTheConnectionStays) {
  Running r;
  Client c(r.port());
  c.read();
  c.send("bogus 1 2");
  EXPECT_EQ(c.read().first, "error 1: unknown command 'bogus' (try 'help')\n");
  c.send("probe tool 0 0 1 0 0 0 0.3 0.01");
  EXPECT_EQ(c.read().first, "error 2: the surface normal is zero\n");
  c.ws.binary(true);
  c.ws.write(asio::buffer(std::string("\x01\x02\x03", 3)));
  EXPECT_NE(c.read().first.find("a binary message is not a command"), std::string::npos);
  c.send("solve");
  EXPECT_EQ(c.read().first.rfind("ok force ", 0), 0u);
}

TEST(ViewServer, AnOversizedMessageClosesOnlyItsConnection) {
  Running r;
  Client big(r.port());
  Client other(r.port());
  big.read();
  other.read();
  big.send("# " + std::string(5000, 'x'));
  beast::flat_buffer b;
  boost::system::error_code ec;
  big.ws.read(b, ec);
  EXPECT_EQ(ec, websocket::error::closed) << ec.message();
  EXPECT_EQ(big.ws.reason().code, websocket::close_code::too_big);
  other.send("solve");
  EXPECT_EQ(other.read().first.rfind("ok force ", 0), 0u);
  EXPECT_TRUE(is_served(r.port()));
  other.ws.close(websocket::close_code::normal);
  // The server counts the drop after it has closed: wait for it.
  for (int i = 0; i < 200 && r.server->counters().dropped < 1; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(r.server->counters().dropped, 1);
}

TEST(ViewServer, AClientThatVanishesMidFrameLeavesTheOthersServed) {
  Running r;
  for (int i = 0; i < 3; ++i) {
    auto c = std::make_unique<Client>(r.port());
    // Ask for a long reply and a frame, then reset the connection without reading any of it.
    c->send(poke_line(0.05) + "\nsolve\ndisplacements\nsolve\ndisplacements\nsolve");
    c->ws.next_layer().set_option(asio::socket_base::linger(true, 0));
    c->ws.next_layer().close();
  }
  // Raw garbage instead of a WebSocket frame, and a handshake to a path that is not the socket.
  {
    asio::io_context ioc;
    tcp::socket s(ioc);
    s.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), r.port()));
    asio::write(s, asio::buffer(std::string("GARBAGE\r\n\r\n")));
  }
  EXPECT_THROW(Client(r.port(), "/elsewhere"), boost::system::system_error);
  EXPECT_THROW(Client(r.port(), "/ws?model=7"), boost::system::system_error);
  EXPECT_TRUE(is_served(r.port()));
}

TEST(ViewServer, ClientsOverTheLimitAreRefusedAndTheOthersServed) {
  ViewServerOptions o;
  o.max_clients = 1;
  Running r(o);
  Client first(r.port());
  first.read();
  EXPECT_THROW(Client(r.port()), boost::system::system_error);  // HTTP 503 instead of the upgrade
  // The refused connection's server thread may still be closing and would count as one of the four
  // below (then an idle one is refused and the extra one held): let it finish first.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  first.send("solve");
  EXPECT_EQ(first.read().first.rfind("ok force ", 0), 0u);
  EXPECT_EQ(first.read().first.substr(0, 4), "GFVF");
  // Idle TCP connections up to four times the limit are held; the next one is closed at once.
  asio::io_context ioc;
  std::vector<tcp::socket> idle;
  for (int i = 0; i < 3; ++i) {
    idle.emplace_back(ioc);
    idle.back().connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), r.port()));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the server has accepted them
  tcp::socket extra(ioc);
  extra.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), r.port()));
  const timeval deadline{10, 0};  // a held connection fails the test instead of hanging it
  setsockopt(extra.native_handle(), SOL_SOCKET, SO_RCVTIMEO, &deadline, sizeof deadline);
  char byte = 0;
  boost::system::error_code ec;
  extra.read_some(asio::buffer(&byte, 1), ec);
  EXPECT_EQ(ec, asio::error::eof) << ec.message();
  first.send("solve");
  EXPECT_EQ(first.read().first.rfind("ok force ", 0), 0u);
}

TEST(ViewServer, EachConnectionHasItsOwnSimulator) {
  Running r;
  Client a(r.port()), b(r.port());
  a.read();
  b.read();
  a.send(poke_line(0.05) + "\nsolve");
  a.read();
  const std::string pressed = a.read().first;
  b.send("solve");
  EXPECT_EQ(b.read().first.rfind("ok force 0 0 0 constraints 0", 0), 0u);  // b's model is untouched
  EXPECT_NE(pressed.rfind("ok force 0 0 0", 0), 0u);
}

TEST(ViewServer, APortInUseIsAClearError) {
  Running r;
  ViewServerOptions o;
  o.port = r.port();
  try {
    ViewServer second(models(), o);
    FAIL() << "a second server on the same port";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(fmt::format("cannot listen on 127.0.0.1:{}: the port is in use", r.port())),
              std::string::npos)
        << e.what();
  }
  // The tool: a message and exit 1.
  const auto t =
      test::run(test::tool("gf-view") + " " + test::sphere_greens_file(2) + " --port " + std::to_string(r.port()));
  EXPECT_EQ(t.exit_code, 1);
  EXPECT_NE(t.err.find("the port is in use"), std::string::npos) << t.err;
  EXPECT_TRUE(is_served(r.port()));
}

TEST(ViewServer, AFileThatIsNotAModelIsAClearErrorNamingIt) {
  const std::string text = test::scratch("not-a-model.txt");
  std::ofstream(text) << "v 0 0 0\n";
  try {
    load_view_models({text});
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(text + ": ", 0), 0u) << e.what();
  }
  const auto t = test::run(test::tool("gf-view") + " " + text + " --port 0");
  EXPECT_EQ(t.exit_code, 1);
  EXPECT_NE(t.err.find(text), std::string::npos) << t.err;
  const auto mesh = test::run(test::tool("gf-view") + " " + test::sphere_mesh_file(2) + " --port 0");
  EXPECT_EQ(mesh.exit_code, 1);
  EXPECT_NE(mesh.err.find("is not a model"), std::string::npos) << mesh.err;
  const auto host = test::run(test::tool("gf-view") + " " + test::sphere_greens_file(2) + " --host nowhere --port 0");
  EXPECT_EQ(host.exit_code, 1);
  EXPECT_NE(host.err.find("not an IP address"), std::string::npos) << host.err;
}
