// The discretisation-error estimate (gf/precompute/error_estimate.h): its pieces on known data, and
// the estimate of level 2 against the true error of level 2, measured against the Richardson limit
// of levels 3 and 4 of the same surface, on the sphere family and on a thin plate.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "formats/mesh_file.h"
#include "gf/core/error.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/precompute/error_estimate.h"
#include "gf/precompute/precompute.h"

using namespace gf;

namespace {

formats::MeshFile model(const TriMesh& base, int levels, const std::string& fix) {
  formats::MeshFile m;
  m.topology = check_closed_manifold(base, "base");
  m.mesh = loop_subdivide(base, levels);
  m.support = select_support(m.mesh, {fix}, "base");
  return m;
}

// The estimate of level 2 (from levels 0..2, or 1..2 where level 0 fixes fewer than 3 vertices)
// and its true error, against the Richardson limit
// of levels 3 and 4 (check_error_estimates()).
ErrorEstimateCheck check_level_2(const formats::MeshFile& m, const PrecomputeOptions& options) {
  const std::vector<ErrorEstimateCheck> checks = check_error_estimates(m, options);
  EXPECT_FALSE(checks.empty());
  EXPECT_EQ(checks.back().estimate.level, 2);
  return checks.back();
}

PrecomputeOptions one_thread() {
  PrecomputeOptions o;
  o.threads = 1;
  return o;
}

// Both figures of the level-2 estimate of `m` lie within a factor 2 of their true errors.
void expect_level_2_within_a_factor_2(const char* label, const formats::MeshFile& m) {
  const ErrorEstimateCheck c = check_level_2(m, one_thread());
  std::printf("%s: estimate %g %g (order %s) true %g %g\n", label, c.estimate.free_free, c.estimate.support,
              c.estimate.order_observed ? "observed" : "assumed", c.true_free_free, c.true_support);
  EXPECT_GE(c.estimate.free_free / c.true_free_free, 0.5);
  EXPECT_LE(c.estimate.free_free / c.true_free_free, 2.0);
  EXPECT_GE(c.estimate.support / c.true_support, 0.5);
  EXPECT_LE(c.estimate.support / c.true_support, 2.0);
}

}  // namespace

TEST(ErrorEstimate, LoadsAreUnitTractionsAndPressureOnTheFreeVerticesOnly) {
  const formats::MeshFile m = model(make_icosahedron(), 1, "lowest:0.2");
  const Eigen::MatrixXd f = error_estimate_loads(m.mesh, *m.support, 1);
  ASSERT_EQ(f.rows(), 3 * 42);
  ASSERT_EQ(f.cols(), error_estimate_num_loads);
  for (Eigen::Index v = 0; v < 42; ++v) {
    const Eigen::MatrixXd block = f.middleRows(3 * v, 3);
    if (m.support->fixed[static_cast<std::size_t>(v)]) {
      EXPECT_EQ(block.norm(), 0.0) << "zero displacement on the support";
    } else {
      EXPECT_EQ(block.leftCols(3), Eigen::Matrix3d::Identity());
      EXPECT_NEAR(block.col(3).norm(), 1.0, 1e-12);
      // The sphere's outward normal is along the position: the pressure pushes inwards.
      EXPECT_LT(block.col(3).dot(m.mesh.V.row(v).transpose().normalized()), -0.95);
    }
  }
}

TEST(ErrorEstimate, WeakTractionsOfAConstantFieldAreTheSameOnEveryLevel) {
  // Every vertex fixed but one: the traction field is the solved one everywhere but at vertex 0.
  formats::MeshFile m = model(make_icosahedron(), 2, "lowest:0.2");
  std::fill(m.support->fixed.begin(), m.support->fixed.end(), 1);
  const std::int64_t n2 = m.mesh.level_count[2], n1 = m.mesh.level_count[1];
  // The same constant field in each of the responses' columns (one per load).
  Eigen::MatrixXd p2(3 * n2, error_estimate_num_loads), p1(3 * n1, error_estimate_num_loads);
  for (Eigen::Index v = 0; v < n2; ++v) p2.middleRows(3 * v, 3).colwise() = Eigen::Vector3d(1, -2, 0.5);
  p1 = p2.topRows(3 * n1);
  const Eigen::MatrixXd t2 = weak_boundary_tractions(m.mesh, *m.support, 2, 1, p2);
  const Eigen::MatrixXd t1 = weak_boundary_tractions(m.mesh, *m.support, 1, 1, p1);
  // Σ_v ∫ p φ_v = ∫ p: the field times the area of each level's polyhedron, kept by the restriction.
  const double area2 = m.mesh.nodal_areas(2).sum(), area1 = m.mesh.nodal_areas(1).sum();
  for (int k = 0; k < error_estimate_num_loads; ++k) {
    EXPECT_NEAR(t2.col(k).sum(), (1 - 2 + 0.5) * area2, 1e-12 * area2);
    EXPECT_NEAR(t1.col(k).sum(), (1 - 2 + 0.5) * area1, 1e-12 * area1);
  }
  // On level 1's hats the two levels differ only by the geometry (the level-2 triangles bulge out
  // of the flat level-1 ones): vertex by vertex at most the polyhedra's area ratio, ~6% here.
  EXPECT_LT((t2 - t1).cwiseAbs().maxCoeff() / t1.cwiseAbs().maxCoeff(), 2 * (area2 / area1 - 1));
  EXPECT_EQ(level_change(m.mesh, *m.support, 2, 1, p2, p1).free_free, 0.0);
}

TEST(ErrorEstimate, RichardsonIsExactForAGeometricSequenceAndClampsTheOrder) {
  // d_l = C 2^(-p l): e_L = d_L / (2^p - 1) is the exact distance to the limit.
  for (double p : {0.7, 1.0, 1.6}) {
    const LevelChange d2{0.2 * std::exp2(-p), 0.3 * std::exp2(-p)}, d1{0.2, 0.3};
    const formats::GreensErrorEstimate e = richardson_estimate(3, d2, d1);
    EXPECT_TRUE(e.order_observed);
    EXPECT_NEAR(e.order_free_free, p, 1e-12);
    EXPECT_NEAR(e.free_free, 0.2 * std::exp2(-p) / (std::exp2(p) - 1), 1e-12);
    EXPECT_NEAR(e.support, 0.3 * std::exp2(-p) / (std::exp2(p) - 1), 1e-12);
    EXPECT_EQ(e.coarsest_level, 1);
  }
  EXPECT_EQ(richardson_order(0.1, 0.2), error_estimate_assumed_order) << "not converging: the order is assumed";
  EXPECT_EQ(richardson_order(1.0, 0.01), error_estimate_assumed_order) << "faster than p = 2: not asymptotic";
  EXPECT_EQ(richardson_order(1.0, 0.9), error_estimate_assumed_order) << "slower than p = 0.5: not asymptotic";
  const formats::GreensErrorEstimate two = richardson_estimate(1, {0.1, 0.2}, std::nullopt);
  EXPECT_FALSE(two.order_observed);
  EXPECT_EQ(two.free_free, 0.1) << "two levels: p = 1, e = d";
  EXPECT_EQ(two.coarsest_level, 0);
  const formats::GreensErrorEstimate rough = richardson_estimate(2, {0.1, 0.2}, LevelChange{3.0, 0.4});
  EXPECT_FALSE(rough.order_observed) << "a level L - 2 that changes by 300% shows no order";
  EXPECT_EQ(rough.support, 0.2);
}

TEST(ErrorEstimate, SphereFamilyEstimateOfLevel2IsWithinAFactor2OfItsTrueError) {
  expect_level_2_within_a_factor_2("sphere", model(make_icosahedron(), 4, "lowest:0.15"));
}

// A cantilever plate (a 3 x 1 x 0.25 box, Loop-smoothed, clamped at its lowest 20% along x): thin
// and coarse, its levels change by 50-80% (far from the asymptotic range), so the observed orders
// fall outside [0.5, 2] and p = 1 is assumed (docs/validation.md "Error estimate"). Both figures are
// within a factor 2 of the true error.
TEST(ErrorEstimate, ThinPlateEstimateOfLevel2IsWithinAFactor2OfItsTrueError) {
  expect_level_2_within_a_factor_2("plate", model(make_box(3, 1, 0.25), 4, "lowest:0.2,x"));
}
