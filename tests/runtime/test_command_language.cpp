// The command language's probe tool (formats/stream.md): `probe tool` places a sphere on a surface
// point's normal at a depth, `probe press` finds the depth for a target normal force; both parse
// strictly, and the force mode agrees with the depth mode it inverts.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/runtime/command_language.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"
#include "sphere_models.h"

using namespace gf;

namespace {

Command parsed(const std::string& line) {
  Command c;
  EXPECT_TRUE(parse_command(line, c)) << line;
  return c;
}

std::string parse_error(const std::string& line) {
  Command c;
  try {
    parse_command(line, c);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}

// The top vertex of the sphere model and its outward normal.
struct Top {
  std::int32_t vertex = -1;
  Eigen::Vector3d point, normal;
};

Top top_of(Simulator& sim) {
  Top t;
  const MultiresMesh& m = sim.model().mesh();
  for (std::int64_t v = 0; v < m.num_vertices(); ++v)
    if (t.vertex < 0 || m.V(v, 2) > m.V(t.vertex, 2)) t.vertex = static_cast<std::int32_t>(v);
  t.point = m.V.row(t.vertex).transpose();
  t.normal = sim.vertex_normals().row(t.vertex).transpose();
  return t;
}

}  // namespace

TEST(CommandLanguage, ProbeToolParsesPointNormalRadiusAndDepth) {
  const Command c = parsed("probe tool 0 0 0.7 0 0 2 0.25 -0.01");
  EXPECT_EQ(c.kind, Command::Kind::probe_tool);
  EXPECT_EQ(c.a, Eigen::Vector3d(0, 0, 0.7));
  EXPECT_EQ(c.b, Eigen::Vector3d(0, 0, 2));
  EXPECT_EQ(c.radius, 0.25);
  EXPECT_EQ(c.scalar, -0.01);  // above the surface is allowed
  const Command p = parsed("probe press 0 0 0.7 0 0 1 0.25 0.5");
  EXPECT_EQ(p.kind, Command::Kind::probe_press);
  EXPECT_EQ(p.scalar, 0.5);
}

TEST(CommandLanguage, ProbeToolRefusesMalformedArguments) {
  EXPECT_NE(parse_error("probe tool 0 0 0.7 0 0 1 0.25").find("takes 8 numbers"), std::string::npos);
  EXPECT_NE(parse_error("probe tool 0 0 0.7 0 0 0 0.25 0.01").find("normal is zero"), std::string::npos);
  EXPECT_NE(parse_error("probe tool 0 0 0.7 0 0 1 0 0.01").find("radius must be > 0"), std::string::npos);
  EXPECT_NE(parse_error("probe tool 0 0 0.7 0 0 1 0.2 nan").find("not finite"), std::string::npos);
  EXPECT_NE(parse_error("probe press 0 0 0.7 0 0 1 0.2 0").find("target force must be > 0"), std::string::npos);
  EXPECT_NE(parse_error("probe press 0 0 0.7 0 0 1 0.2 x").find("'x' is not a number"), std::string::npos);
  EXPECT_NE(parse_error("probe wand 0").find("tool, press or off"), std::string::npos);
}

TEST(CommandLanguage, ToolCentreSitsOnTheUnitNormalAtRadiusMinusDepth) {
  const Eigen::Vector3d c = tool_centre({1, 2, 3}, {0, 0, 5}, 0.5, 0.1);
  EXPECT_DOUBLE_EQ(c.x(), 1);
  EXPECT_DOUBLE_EQ(c.y(), 2);
  EXPECT_DOUBLE_EQ(c.z(), 3.4);
}

TEST(CommandLanguage, ProbeToolLineEqualsTheSphereItDescribes) {
  auto model = std::make_shared<DenseGreensOperator>(test::sphere_model(2).greens);
  Simulator a(model), b(model);
  const Top t = top_of(a);
  const double r = 0.3, depth = 0.02;
  CommandInterpreter ia(a), ib(b);
  std::string ra, rb;
  ia.execute_line(fmt::format("probe tool {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {} {}", t.point.x(),
                              t.point.y(), t.point.z(), t.normal.x(), t.normal.y(), t.normal.z(), r, depth),
                  1, ra);
  ia.execute_line("solve", 2, ra);
  const Eigen::Vector3d c = t.point + t.normal.normalized() * (r - depth);
  ib.execute_line(fmt::format("probe sphere {:.17g} {:.17g} {:.17g} {}", c.x(), c.y(), c.z(), r), 1, rb);
  ib.execute_line("solve", 2, rb);
  EXPECT_EQ(ra.substr(0, ra.find(" us ")), rb.substr(0, rb.find(" us ")));  // all but the time
  EXPECT_EQ(a.last_report().force, b.last_report().force);
  EXPECT_GT(a.last_report().contact_vertices, 0);
}

TEST(CommandLanguage, ProbePressFindsTheDepthWhoseForceIsTheTarget) {
  auto model = std::make_shared<DenseGreensOperator>(test::sphere_model(2).greens);
  Simulator sim(model);
  const Top t = top_of(sim);
  const Eigen::Vector3d n = t.normal.normalized();
  // The force of a known depth is the target; the press must come back to about that depth.
  const double r = 0.3, depth = 0.03;
  Obstacle o;
  o.kind = Obstacle::Kind::sphere;
  o.center = tool_centre(t.point, n, r, depth);
  o.radius = r;
  sim.set_obstacle(o);
  const double target = -sim.solve().force.dot(n);
  ASSERT_GT(target, 0);
  sim.set_obstacle(Obstacle{});
  sim.solve();
  const PressResult p = press_tool(sim, t.point, t.normal, r, target);
  EXPECT_NEAR(-p.report.force.dot(n), target, 1e-8 * target);
  EXPECT_NEAR(p.depth, depth, 1e-6);
  EXPECT_LE(p.solves, 100);
  EXPECT_EQ(sim.obstacle().kind, Obstacle::Kind::sphere);
  EXPECT_EQ(sim.last_report().force, p.report.force);
  // Through the language: one reply with the depth, the force and the solves.
  CommandInterpreter in(sim);
  std::string reply;
  in.execute_line(fmt::format("probe press {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {} {:.17g}", t.point.x(),
                              t.point.y(), t.point.z(), n.x(), n.y(), n.z(), r, target),
                  1, reply);
  EXPECT_EQ(reply.rfind("ok depth ", 0), 0u) << reply;
  EXPECT_NE(reply.find(" force "), std::string::npos);
}

TEST(CommandLanguage, ProbePressThatCannotReachItsForceSaysSoAndKeepsTheObstacle) {
  auto model = std::make_shared<DenseGreensOperator>(test::sphere_model(2).greens);
  Simulator sim(model);
  const Top t = top_of(sim);
  CommandInterpreter in(sim);
  std::string reply;
  in.execute_line(fmt::format("probe press {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} 0.3 1e12", t.point.x(),
                              t.point.y(), t.point.z(), t.normal.x(), t.normal.y(), t.normal.z()),
                  7, reply);
  EXPECT_EQ(reply.rfind("error 7: probe press: the force", 0), 0u) << reply;
  EXPECT_EQ(sim.obstacle().kind, Obstacle::Kind::none);
}
