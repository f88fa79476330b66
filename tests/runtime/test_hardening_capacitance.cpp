// Hardening (docs/hardening.md): numerical faults of the capacitance matrix algorithm. Singular and
// ill-conditioned constraint sets are refused with a message naming cond_1, never solved into
// garbage, and the simulator (and a --stream session) carries on from the previous state:
//   - near-duplicate constraints: a model whose GF column and row of vertex b copy vertex a's,
//     exactly (singular) or up to a relative 1e-14 (ill-conditioned);
//   - too many constraints for what the model can hold: a thresholded model's dense patch;
//   - the condition estimate of the updates (a lower bound) and of refactoring (exact) agree on
//     what they refuse.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <fmt/core.h>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/error.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/models/compressed_models.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"
#include "sphere_models.h"
#include "test_support.h"

using namespace gf;
using gf::test::run;
using gf::test::scratch;
using gf::test::tool;

namespace {

struct Model {
  formats::MeshFile mesh;
  std::shared_ptr<formats::GreensFile> greens;
  std::vector<std::int32_t> free;  // free vertices, highest first
};

const Model& model() {  // the icosahedron at L = 2: 162 vertices
  static const Model m = [] {
    Model out;
    const test::SphereModel& sphere = test::sphere_model(2, {1.0, 0.3});
    out.mesh = sphere.mesh;
    out.greens = sphere.greens;
    out.free = out.mesh.support->free_domain();
    const auto& V = out.mesh.mesh.V;
    std::sort(out.free.begin(), out.free.end(), [&](int a, int b) { return V(a, 2) > V(b, 2); });
    return out;
  }();
  return m;
}

// A copy of the model in which vertex b's GF column block and row block are vertex a's, times
// (1 + delta * noise): b answers like a, so constraining both is (nearly) one constraint twice.
std::shared_ptr<formats::GreensFile> duplicate_vertex(const formats::GreensFile& g, std::int32_t a, std::int32_t b,
                                                      double delta) {
  auto out = std::make_shared<formats::GreensFile>(g);
  auto column_of = [&](std::int32_t v) {
    return static_cast<Eigen::Index>(std::find(g.column_vertices.begin(), g.column_vertices.end(), v) -
                                     g.column_vertices.begin());
  };
  auto row_of = [&](std::int32_t v) {
    return static_cast<Eigen::Index>(std::find(g.row_vertices.begin(), g.row_vertices.end(), v) -
                                     g.row_vertices.begin());
  };
  const Eigen::Index ca = column_of(a), cb = column_of(b), ra = row_of(a), rb = row_of(b);
  Eigen::MatrixXd& X = out->xi;
  X.middleCols(3 * cb, 3) = X.middleCols(3 * ca, 3);
  X.middleRows(3 * rb, 3) = X.middleRows(3 * ra, 3);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    for (int k = 0; k < 3; ++k) X(i, 3 * cb + k) *= 1 + delta * u(rng);
  return out;
}

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

// Exact duplicates: singular; near duplicates (1e-14): cond_1 ~ 1e14 > 1e12. Both refused with
// cond_1 in the message, through the update path (add) and the refactoring path; the simulator
// keeps its previous solution and solves again once the duplicate is released.
TEST(Hardening, NearDuplicateConstraintsAreRefusedNamingCond1AndTheSimulatorCarriesOn) {
  const Model& m = model();
  const std::int32_t a = m.free[0], b = m.free[1];
  for (double delta : {0.0, 1e-14}) {
    SCOPED_TRACE(delta);
    const auto op = std::make_shared<DenseGreensOperator>(duplicate_vertex(*m.greens, a, b, delta));
    // Both ways of building the set refuse it.
    CapacitanceMatrix by_updates(*op), by_refactoring(*op);
    by_updates.set({Constraint{a}});
    const std::string e1 = error_of([&] { by_updates.add(Constraint{b}); });
    const std::string e2 = error_of([&] { by_refactoring.refactor({Constraint{a}, Constraint{b}}); });
    EXPECT_NE(e1.find("cond_1"), std::string::npos) << e1;
    EXPECT_NE(e2.find("cond_1"), std::string::npos) << e2;
    EXPECT_EQ(by_updates.constraints().size(), 1u);  // unchanged
    EXPECT_EQ(by_refactoring.constraints().size(), 0u);

    Simulator sim(op);
    sim.displace(a, Eigen::Vector3d(0, 0, -0.01));
    sim.solve();
    const Eigen::MatrixXd before = sim.displacements();
    sim.displace(b, Eigen::Vector3d(0, 0, -0.01));
    const std::string e3 = error_of([&] { sim.solve(); });
    EXPECT_NE(e3.find("cond_1"), std::string::npos) << e3;
    EXPECT_TRUE(sim.displacements().allFinite());
    EXPECT_EQ((sim.displacements() - before).norm(), 0.0) << "the previous solution stays";
    sim.release(b);
    sim.solve();
    EXPECT_NEAR(sim.displacement(a).z(), -0.01, 1e-12);
  }
  // Partly duplicated (1e-6): cond_1 ~ 1e6 is within the limit, solved, and the answer is right:
  // the two prescribed displacements are met.
  const auto op = std::make_shared<DenseGreensOperator>(duplicate_vertex(*m.greens, a, b, 1e-6));
  Simulator sim(op);
  sim.displace(a, Eigen::Vector3d(0, 0, -0.01));
  sim.displace(b, Eigen::Vector3d(0, 0, -0.01));
  sim.solve();
  EXPECT_NEAR(sim.displacement(a).z(), -0.01, 1e-9);
}

// A dense patch on a coarsely thresholded model without the near field (gf-threshold
// --near-field 0): the kept blocks no longer make Ξ_SS a valid compliance, and a large enough patch
// is (nearly) singular. Whatever is accepted has cond_1 within the limit and finite answers;
// whatever is refused says cond_1. With the near field (the default) every one of these patches
// is accepted.
TEST(Hardening, ADensePatchOnAThresholdedModelIsRefusedWhenIllConditioned) {
  const Model& m = model();
  const formats::WaveletGreensFile w = wavelet_transform_model(*m.greens, {.scheme = WaveletScheme::lifted_linear});
  int refused = 0, accepted = 0;
  for (double eps : {0.02, 0.5, 2.0}) {
    {
      const auto near = std::make_shared<WaveletGreensOperator>(threshold_wavelet_model(w, {.epsilon = eps}));
      std::vector<Constraint> all;
      for (std::int32_t v : m.free) all.push_back(Constraint{v});
      CapacitanceMatrix cap(*near);
      EXPECT_EQ(error_of([&] { cap.refactor(all); }), "") << "eps " << eps << " with the near field";
    }
    const formats::SparseGreensFile s = threshold_wavelet_model(w, {.epsilon = eps, .near_field_rings = 0});
    const auto op = std::make_shared<WaveletGreensOperator>(s);
    for (std::size_t patch : {std::size_t{20}, std::size_t{60}, m.free.size()}) {
      std::vector<Constraint> set;
      for (std::size_t i = 0; i < patch; ++i) set.push_back(Constraint{m.free[i]});
      CapacitanceMatrix cap(*op);
      const std::string e = error_of([&] { cap.refactor(set); });
      if (e.empty()) {
        ++accepted;
        EXPECT_LE(cap.condition_1(), CapacitanceOptions{}.max_condition);
        EXPECT_TRUE(cap.inverse().allFinite());
      } else {
        ++refused;
        EXPECT_NE(e.find("cond_1"), std::string::npos) << e;
        EXPECT_EQ(cap.constraints().size(), 0u);
      }
      std::printf("[ figures  ] eps %g, patch of %zu vertices: %s\n", eps, patch, e.empty() ? "accepted" : e.c_str());
    }
  }
  EXPECT_GT(refused, 0) << "no thresholded patch was ill-conditioned: the test lost its point";
  EXPECT_GT(accepted, 0);
}

// The same through gf-simulate --stream: the refusal is one `error LINE: ... cond_1 ...` reply and
// the session goes on (release, solve, read back).
TEST(Hardening, AStreamSessionSurvivesASingularConstraintSet) {
  const Model& m = model();
  const std::int32_t a = m.free[0], b = m.free[1];
  const std::string path = scratch("duplicate.greens.h5");
  h5::Provenance prov;
  prov.writer = "test_hardening_capacitance";
  formats::write_greens_file(path, *duplicate_vertex(*m.greens, a, b, 0.0), prov);
  const std::string in = scratch("dup_stream.txt");
  gf::test::write_text(
      in, fmt::format("displace {} 0 0 -0.01\nsolve\ndisplace {} 0 0 -0.01\nsolve\ndisplacement {}\nrelease {}\nsolve\n"
                      "displacement {}\nquit\n",
                      a, b, a, b, a));
  const auto r = run(tool("gf-simulate") + " " + path + " --stream -q < " + in);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::vector<std::string> lines;
  for (std::size_t p = 0, e; (e = r.out.find('\n', p)) != std::string::npos; p = e + 1)
    lines.push_back(r.out.substr(p, e - p));
  ASSERT_EQ(lines.size(), 9u) << r.out;
  EXPECT_EQ(lines[0], "ok");
  EXPECT_EQ(lines[1].rfind("ok force ", 0), 0u);
  EXPECT_EQ(lines[2], "ok");
  EXPECT_EQ(lines[3].rfind("error 4: ", 0), 0u) << lines[3];
  EXPECT_NE(lines[3].find("cond_1"), std::string::npos) << lines[3];
  EXPECT_EQ(lines[4].rfind("ok ", 0), 0u);  // the previous solution
  EXPECT_NE(lines[4].find("-0.01"), std::string::npos) << lines[4];
  EXPECT_EQ(lines[5], "ok");
  EXPECT_EQ(lines[6].rfind("ok force ", 0), 0u) << lines[6];
  EXPECT_NE(lines[7].find("-0.01"), std::string::npos) << lines[7];
  EXPECT_EQ(lines[8], "ok");
}
