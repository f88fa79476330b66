// The conditioning check of the reference problem (gf/core/support_sensitivity.h): the support's
// rim, the change of the GFs when it is freed (against a solve with the rim freed), and the warnings.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "bem_fixtures.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/error.h"
#include "gf/core/support_sensitivity.h"
#include "gf/mesh/shapes.h"

using namespace gf;
using namespace gf::test_bem;

namespace {

const Material unit_material{1.0, 0.3};

GreensFunctions free_columns(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed) {
  GreensRequest request;
  request.body_force = false;
  return compute_greens_functions(mesh, fixed, unit_material, request);
}

// The fixed vertices within `radius` of the lowest vertex (a small patch at the bottom).
std::vector<std::uint8_t> fix_patch(const TriMesh& mesh, double radius) {
  Eigen::Index lowest = 0;
  mesh.V.col(2).minCoeff(&lowest);
  std::vector<std::uint8_t> fixed(static_cast<std::size_t>(mesh.num_vertices()), 0);
  for (int v = 0; v < mesh.num_vertices(); ++v)
    fixed[static_cast<std::size_t>(v)] = (mesh.V.row(v) - mesh.V.row(lowest)).norm() <= radius;
  return fixed;
}

}  // namespace

TEST(SupportRim, IsTheFixedVerticesWithAFreeNeighbour) {
  const TriMesh mesh = make_icosphere(2);
  const std::vector<std::uint8_t> fixed = fix_below(mesh, -0.7);
  const std::vector<std::int32_t> rim = support_rim(mesh, fixed);
  std::vector<std::uint8_t> has_free_neighbour(fixed.size(), 0);
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        if (!fixed[static_cast<std::size_t>(mesh.F(f, b))])
          has_free_neighbour[static_cast<std::size_t>(mesh.F(f, a))] = 1;
  std::vector<std::int32_t> expected;
  for (std::size_t v = 0; v < fixed.size(); ++v)
    if (fixed[v] && has_free_neighbour[v]) expected.push_back(static_cast<std::int32_t>(v));
  EXPECT_EQ(rim, expected);
  EXPECT_GT(rim.size(), 0u);
  EXPECT_LT(rim.size(), static_cast<std::size_t>(std::count(fixed.begin(), fixed.end(), 1)));
}

// The rank-3|R| update from the existing factor is the exact algebra of the problem with the rim
// freed: it equals a second BEM solve with that support to rounding (cond_1 ~ 1e3, so 1e-9).
TEST(RimRelease, EqualsASolveWithTheRimFreed) {
  const TriMesh mesh = make_icosphere(2);
  const std::vector<std::uint8_t> fixed = fix_below(mesh, -0.7);
  const GreensFunctions g = free_columns(mesh, fixed);
  std::vector<std::uint8_t> inner = fixed;
  for (std::int32_t v : support_rim(mesh, fixed)) inner[static_cast<std::size_t>(v)] = 0;
  const GreensFunctions h = free_columns(mesh, inner);
  // Columns and rows of the originally free vertices, in both.
  double change = 0, base = 0;
  std::size_t ch = 0;
  for (std::size_t cg = 0; cg < g.column_nodes.size(); ++cg) {
    while (h.column_nodes[ch] != g.column_nodes[cg]) ++ch;
    for (std::size_t v = 0; v < fixed.size(); ++v) {
      if (fixed[v]) continue;
      const auto row = 3 * static_cast<Eigen::Index>(v);
      const Eigen::Matrix3d a = g.xi.block<3, 3>(row, 3 * static_cast<Eigen::Index>(cg));
      const Eigen::Matrix3d b = h.xi.block<3, 3>(row, 3 * static_cast<Eigen::Index>(ch));
      change += (b - a).squaredNorm();
      base += a.squaredNorm();
    }
  }
  const double expected = std::sqrt(change / base);
  EXPECT_GT(expected, 0.1);  // the rim of this support matters: the check is not vacuous
  EXPECT_NEAR(g.rim_change, expected, 1e-9 * expected);
  EXPECT_EQ(g.rim_vertices, static_cast<std::int64_t>(support_rim(mesh, fixed).size()));
  EXPECT_EQ(g.xi.cols(), 3 * static_cast<Eigen::Index>(g.column_nodes.size()));  // rim columns dropped
}

// The same figure whether the rim's columns come with the request (all columns) or are added.
TEST(RimRelease, IsTheSameWithAllColumns) {
  const TriMesh mesh = make_icosphere(2);
  const std::vector<std::uint8_t> fixed = fix_below(mesh, -0.7);
  GreensRequest request;
  request.body_force = false;
  request.columns = GreensColumns::all_nodes;
  const GreensFunctions all = compute_greens_functions(mesh, fixed, unit_material, request);
  const GreensFunctions free = free_columns(mesh, fixed);
  EXPECT_NEAR(all.rim_change, free.rim_change, 1e-12 * free.rim_change);
  EXPECT_EQ(all.xi.cols(), 3 * mesh.num_vertices());
}

TEST(SupportConditioning, WarnsOnAPatchOfAFewVerticesAndIsQuietOnTheUsualCap) {
  const TriMesh mesh = make_icosphere(2);
  // The lowest vertex and its ring: one vertex inside the rim.
  const std::vector<std::uint8_t> patch = fix_patch(mesh, 0.35);
  ASSERT_EQ(std::count(patch.begin(), patch.end(), 1), 7);
  const GreensFunctions tiny = free_columns(mesh, patch);
  EXPECT_GT(tiny.rim_change, SupportConditioning::max_rim_change);
  const std::vector<std::string> w =
      support_warnings(SupportConditioning{tiny.rcond_1, tiny.rim_change, tiny.rim_vertices}, "tiny.h5");
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("tiny.h5: warning: the support is too small"), std::string::npos) << w[0];
  EXPECT_NE(w[0].find("fix more vertices"), std::string::npos);
  EXPECT_NE(w[0].find("refine (more levels)"), std::string::npos);

  const GreensFunctions cap = free_columns(mesh, fix_below(mesh, -0.7));
  EXPECT_LT(cap.rim_change, SupportConditioning::max_rim_change);
  EXPECT_TRUE(support_warnings(SupportConditioning{cap.rcond_1, cap.rim_change, cap.rim_vertices}, "cap.h5").empty());
}

TEST(SupportConditioning, ASupportThatIsAllRimChangesEverything) {
  const TriMesh mesh = make_icosphere(1);
  const std::vector<std::uint8_t> one = fix_patch(mesh, 1e-6);
  ASSERT_EQ(std::count(one.begin(), one.end(), 1), 1);
  const GreensFunctions g = free_columns(mesh, one);
  EXPECT_TRUE(std::isinf(g.rim_change));
  const std::vector<std::string> w =
      support_warnings(SupportConditioning{g.rcond_1, g.rim_change, g.rim_vertices}, "one.h5");
  ASSERT_FALSE(w.empty());
  EXPECT_NE(w.back().find("all rim"), std::string::npos) << w.back();
}

TEST(SupportConditioning, WarnsWhenTheRoundingBoundIsLarge) {
  SupportConditioning c;
  c.rcond_1 = 1e-12;                                               // cond_1 x eps = 2.2e-4
  const std::vector<std::string> w = support_warnings(c, "m.h5");  // rim_change NaN: not computed, no warning
  ASSERT_EQ(w.size(), 1u);
  EXPECT_NE(w[0].find("cond_1 x eps = 0.000222"), std::string::npos) << w[0];
  c.rcond_1 = 1e-3;
  EXPECT_TRUE(support_warnings(c, "m.h5").empty());
}

TEST(RimRelease, RefusesMismatchedSizes) {
  const std::vector<std::uint8_t> fixed{1, 0, 0};
  EXPECT_THROW(rim_release_change(Eigen::MatrixXd::Zero(6, 3), {0}, {0}, {0}, fixed), Error);  // 6 rows, not 9
  EXPECT_THROW(rim_release_change(Eigen::MatrixXd::Zero(9, 3), {0}, {1}, {0}, fixed), Error);  // block 1 of 1
  EXPECT_THROW(rim_release_change(Eigen::MatrixXd::Zero(9, 6), {0}, {1}, {1}, fixed), Error);  // vertex 1 is free
}
