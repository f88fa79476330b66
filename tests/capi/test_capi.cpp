// The C API (gf/gf.h): status codes and messages for bad input, and probes that give what the C++
// Simulator gives for the same sphere.
#include "gf/gf.h"

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "capi_models.h"
#include "capi_probe.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"

namespace gf::test {
namespace {

bool contains(const char* text, const std::string& part) { return std::string(text).find(part) != std::string::npos; }

TEST(CapiStatus, EveryStatusHasAName) {
  for (int s = GF_OK; s <= GF_ERROR_INTERNAL; ++s)
    EXPECT_STRNE(gf_status_string(static_cast<gf_status>(s)), "unknown status") << s;
  EXPECT_STREQ(gf_status_string(GF_OK), "ok");
  volatile int unknown = 99;  // not a constant: a status from a newer library
  EXPECT_STREQ(gf_status_string(static_cast<gf_status>(unknown)), "unknown status");
  EXPECT_GT(std::strlen(gf_version()), 0u);
}

TEST(CapiStatus, AMissingFileIsAnIoErrorNamingTheFile) {
  gf_model* m = reinterpret_cast<gf_model*>(1);
  const std::string path = scratch("no_such_model.greens.h5");
  EXPECT_EQ(gf_model_open(path.c_str(), &m), GF_ERROR_IO);
  EXPECT_EQ(m, nullptr);
  EXPECT_TRUE(contains(gf_last_error(), path)) << gf_last_error();
}

TEST(CapiStatus, AFileThatIsNotAModelIsAFormatErrorNamingTheFile) {
  const std::string path = scratch("not_a_model.h5");
  write_text(path, "this is not HDF5\n");
  gf_model* m = nullptr;
  EXPECT_EQ(gf_model_open(path.c_str(), &m), GF_ERROR_FORMAT);
  EXPECT_EQ(m, nullptr);
  EXPECT_TRUE(contains(gf_last_error(), path)) << gf_last_error();
}

TEST(CapiStatus, NullPointersAreInvalidArguments) {
  gf_model* m = nullptr;
  EXPECT_EQ(gf_model_open(nullptr, &m), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(gf_model_open("x", nullptr), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_TRUE(contains(gf_last_error(), "NULL"));
  gf_simulator* s = nullptr;
  EXPECT_EQ(gf_simulator_create(nullptr, nullptr, &s), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(s, nullptr);
  double tip[3] = {0, 0, 0};
  gf_probe_result r;
  EXPECT_EQ(gf_simulator_probe(nullptr, tip, 0.1, &r), GF_ERROR_INVALID_ARGUMENT);
  double u[3];
  EXPECT_EQ(gf_simulator_displacements(nullptr, u, 1), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(gf_model_rest_positions(nullptr, u, 1), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(gf_model_num_vertices(nullptr), 0u);
  gf_model_release(nullptr);
  gf_simulator_destroy(nullptr);

  ModelHandle model;
  ASSERT_EQ(gf_model_open(capi_sphere_files(2).dense.c_str(), &model.p), GF_OK) << gf_last_error();
  SimulatorHandle sim;
  ASSERT_EQ(gf_simulator_create(model.p, nullptr, &sim.p), GF_OK) << gf_last_error();
  EXPECT_EQ(gf_simulator_create(model.p, nullptr, nullptr), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(gf_simulator_probe(sim.p, nullptr, 0.1, &r), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(gf_simulator_probe(sim.p, tip, 0.1, nullptr), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_TRUE(contains(gf_simulator_last_error(sim.p), "NULL")) << gf_simulator_last_error(sim.p);
  EXPECT_EQ(gf_simulator_displacements(sim.p, nullptr, gf_model_num_vertices(model.p)), GF_ERROR_INVALID_ARGUMENT);
}

TEST(CapiStatus, BadValuesAreInvalidArgumentsAndTheSimulatorStaysUsable) {
  ModelHandle model;
  ASSERT_EQ(gf_model_open(capi_sphere_files(2).dense.c_str(), &model.p), GF_OK) << gf_last_error();
  gf_simulator_options o;
  gf_simulator_options_init(&o);
  o.struct_size = 4;
  gf_simulator* s = nullptr;
  EXPECT_EQ(gf_simulator_create(model.p, &o, &s), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_TRUE(contains(gf_last_error(), "struct_size")) << gf_last_error();
  gf_simulator_options_init(&o);
  o.max_contact_vertices = o.max_constraints + 1;
  EXPECT_EQ(gf_simulator_create(model.p, &o, &s), GF_ERROR_INVALID_ARGUMENT);

  SimulatorHandle sim;
  ASSERT_EQ(gf_simulator_create(model.p, nullptr, &sim.p), GF_OK);
  const ProbePath path = probe_path(model.p);
  double tip[3];
  path.tip(path.period / 2, tip);  // the deepest point
  gf_probe_result r;
  const double nan_tip[3] = {NAN, 0, 0};
  EXPECT_EQ(gf_simulator_probe(sim.p, nan_tip, path.radius, &r), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(gf_simulator_probe(sim.p, tip, -1.0, &r), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(gf_simulator_probe(sim.p, tip, INFINITY, &r), GF_ERROR_INVALID_ARGUMENT);
  std::vector<double> u(3 * gf_model_num_vertices(model.p));
  EXPECT_EQ(gf_simulator_displacements(sim.p, u.data(), 3), GF_ERROR_INVALID_ARGUMENT);
  EXPECT_TRUE(contains(gf_simulator_last_error(sim.p), "n_vertices"));
  EXPECT_EQ(gf_simulator_probe(sim.p, tip, path.radius, &r), GF_OK) << gf_simulator_last_error(sim.p);
  EXPECT_STREQ(gf_simulator_last_error(sim.p), "");
  EXPECT_GT(r.contact_vertices, 0);
}

TEST(CapiStatus, MoreContactVerticesThanReservedIsACapacityErrorAndThePreviousSolutionStays) {
  ModelHandle model;
  ASSERT_EQ(gf_model_open(capi_sphere_files(2).dense.c_str(), &model.p), GF_OK) << gf_last_error();
  gf_simulator_options o;
  gf_simulator_options_init(&o);
  o.max_constraints = 2;
  o.max_contact_vertices = 2;
  SimulatorHandle sim;
  ASSERT_EQ(gf_simulator_create(model.p, &o, &sim.p), GF_OK) << gf_last_error();
  ProbePath path = probe_path(model.p);
  double tip[3];
  gf_probe_result r;
  path.in = 0.005;  // a light touch: one vertex
  path.tip(path.period / 2, tip);
  ASSERT_EQ(gf_simulator_probe(sim.p, tip, path.radius, &r), GF_OK) << gf_simulator_last_error(sim.p);
  ASSERT_GE(r.contact_vertices, 1);
  ASSERT_LE(r.contact_vertices, 2);
  const gf_probe_result light = r;
  path.in = 0.3;  // a wide tool, deep: 15 vertices on this mesh
  path.radius = 0.6;
  path.tip(path.period / 2, tip);
  EXPECT_EQ(gf_simulator_probe(sim.p, tip, path.radius, &r), GF_ERROR_CAPACITY);
  path.radius = 0.25;
  EXPECT_TRUE(contains(gf_simulator_last_error(sim.p), "max_contact_vertices")) << gf_simulator_last_error(sim.p);
  // The previous solution's displacements stay; a light touch again gives its force.
  path.in = 0.005;
  path.tip(path.period / 2, tip);
  ASSERT_EQ(gf_simulator_probe(sim.p, tip, path.radius, &r), GF_OK) << gf_simulator_last_error(sim.p);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(r.force[a], light.force[a], 1e-9 * std::abs(light.force[2]) + 1e-15);
}

// The C API's probe (contact checked near the tool only, capacities reserved) against the C++
// Simulator with every vertex checked against the whole field, along the in-and-out path.
void expect_probe_matches_simulator(const std::string& file) {
  ModelHandle model;
  ASSERT_EQ(gf_model_open(file.c_str(), &model.p), GF_OK) << gf_last_error();
  SimulatorHandle sim;
  ASSERT_EQ(gf_simulator_create(model.p, nullptr, &sim.p), GF_OK) << gf_last_error();
  Simulator ref(load_greens_operator(file));
  const ProbePath path = probe_path(model.p);
  const std::size_t n = gf_model_num_vertices(model.p);
  std::vector<double> u(3 * n);
  int touching = 0;
  for (long t = 0; t < path.period; t += 7) {
    double tip[3];
    path.tip(t, tip);
    gf_probe_result r;
    ASSERT_EQ(gf_simulator_probe(sim.p, tip, path.radius, &r), GF_OK) << gf_simulator_last_error(sim.p);
    Obstacle sphere;
    sphere.kind = Obstacle::Kind::sphere;
    sphere.center = Eigen::Vector3d(tip[0], tip[1], tip[2]);
    sphere.radius = path.radius;
    ref.set_obstacle(sphere);
    const SolveReport want = ref.solve();
    ASSERT_EQ(r.contact_vertices, want.contact_vertices) << "tick " << t;
    EXPECT_EQ(r.converged, want.contact_converged ? 1 : 0);
    const double scale = want.force.norm() + 1e-300;
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(r.force[a], -want.force[a], 1e-9 * scale) << "tick " << t;
    if (r.contact_vertices == 0) {
      EXPECT_EQ(r.proxy_vertex, -1);
      EXPECT_EQ(r.level, -1);
      continue;
    }
    ++touching;
    EXPECT_GT(r.force[0] * path.normal[0] + r.force[1] * path.normal[1] + r.force[2] * path.normal[2], 0)
        << "the force on the tool points out of the body";
    EXPECT_GE(r.proxy_vertex, 0);
    EXPECT_EQ(r.level, ref.model().top_level());
    EXPECT_LE(r.max_penetration, 1e-6);
    ASSERT_EQ(gf_simulator_displacements(sim.p, u.data(), n), GF_OK);
    const Eigen::MatrixXd& U = ref.displacements();
    double worst = 0;
    for (std::size_t v = 0; v < n; ++v)
      for (int a = 0; a < 3; ++a) worst = std::max(worst, std::abs(u[3 * v + a] - U(v, a)));
    EXPECT_LE(worst, 1e-9 * U.cwiseAbs().maxCoeff()) << "tick " << t;
  }
  EXPECT_GT(touching, 5);
}

TEST(CapiProbe, ForcesAndDisplacementsAreTheSimulatorsOnADenseModel) {
  expect_probe_matches_simulator(capi_sphere_files(2).dense);
}

TEST(CapiProbe, ForcesAndDisplacementsAreTheSimulatorsOnAWaveletModel) {
  expect_probe_matches_simulator(capi_sphere_files(2).sparse);
}

TEST(CapiProbe, LiftingTheToolReleasesTheContact) {
  ModelHandle model;
  ASSERT_EQ(gf_model_open(capi_sphere_files(2).dense.c_str(), &model.p), GF_OK);
  SimulatorHandle sim;
  ASSERT_EQ(gf_simulator_create(model.p, nullptr, &sim.p), GF_OK);
  const ProbePath path = probe_path(model.p);
  double tip[3];
  path.tip(path.period / 2, tip);
  gf_probe_result r;
  ASSERT_EQ(gf_simulator_probe(sim.p, tip, path.radius, &r), GF_OK);
  ASSERT_GT(r.contact_vertices, 0);
  ASSERT_EQ(gf_simulator_release_probe(sim.p), GF_OK);
  const std::size_t n = gf_model_num_vertices(model.p);
  std::vector<double> u(3 * n, 1.0);
  ASSERT_EQ(gf_simulator_displacements(sim.p, u.data(), n), GF_OK);
  for (double x : u) EXPECT_EQ(x, 0.0);
}

}  // namespace
}  // namespace gf::test
