// The BEM one batch of GF columns at a time (gf/bem/bem_greens_functions.h StreamedGreensFunctions,
// gf/bem/bem_assembly.h assemble_r_columns): the same bits as the whole-matrix path, whatever the
// batches, so that the streamed compression can promise the pipeline's file.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <vector>

#include "bem_fixtures.h"
#include "gf/bem/bem_assembly.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/core/support_sensitivity.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"

using namespace gf;
using namespace gf::test_bem;

namespace {

const Material material{1.0, 0.3};

TriMesh sphere162() { return loop_subdivide(make_icosahedron(), 2).finest_mesh(); }

bool same_bits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && (a.array() == b.array()).all();
}

}  // namespace

TEST(BemColumns, AreRsColumnsBitForBitForFreeAndFixedNodesInAnyOrder) {
  const TriMesh mesh = sphere162();
  const std::vector<std::uint8_t> fixed = fix_below(mesh, -0.5);
  // Free and fixed nodes, out of order, a fixed one whose own row needs H_ii.
  std::vector<std::int32_t> nodes;
  for (int v = 0; v < mesh.num_vertices(); v += 7) nodes.push_back(v);
  int fixed_node = -1;
  for (int v = mesh.num_vertices() - 1; v >= 0 && fixed_node < 0; --v)
    if (fixed[static_cast<std::size_t>(v)] && v % 7 != 0) fixed_node = v;
  ASSERT_GE(fixed_node, 0);
  nodes.insert(nodes.begin() + 2, fixed_node);
  RbvpRequest request;
  request.r_column_nodes = nodes;
  const RbvpSystem sys = assemble_rbvp(mesh, fixed, material.poisson_ratio, request);
  const Eigen::MatrixXd columns = assemble_r_columns(mesh, fixed, material.poisson_ratio, nodes);
  EXPECT_TRUE(same_bits(columns, sys.r_columns));
  // One thread or several: rows are independent.
  BemAssemblyOptions one;
  one.threads = 1;
  EXPECT_TRUE(same_bits(assemble_r_columns(mesh, fixed, material.poisson_ratio, nodes, one), sys.r_columns));
}

TEST(BemColumns, RefuseANodeOutOfRangeOrTwice) {
  const TriMesh mesh = sphere162();
  const std::vector<std::uint8_t> fixed = fix_below(mesh, -0.5);
  EXPECT_THROW(assemble_r_columns(mesh, fixed, 0.3, {0, 162}), Error);
  EXPECT_THROW(assemble_r_columns(mesh, fixed, 0.3, {3, 3}), Error);
  EXPECT_THROW(assemble_r_columns(mesh, std::vector<std::uint8_t>(5, 1), 0.3, {0}), Error);
}

TEST(DenseLU, AColumnsSolutionHasTheSameBitsInEveryBatch) {
  // OpenBLAS solves the last k mod 4 columns by other kernels; DenseLU solves full groups only.
  const Eigen::Index n = 300, k = 61;
  Eigen::MatrixXd a = Eigen::MatrixXd::Random(n, n);
  a.diagonal().array() += 20.0;
  const Eigen::MatrixXd b = Eigen::MatrixXd::Random(n, k);
  const DenseLU lu(a);
  const Eigen::MatrixXd all = lu.solve(b);
  for (Eigen::Index width : {1, 2, 3, 5, 7, 16, 21, 33}) {
    for (Eigen::Index first = 0; first < k; first += width) {
      const Eigen::Index w = std::min(width, k - first);
      EXPECT_TRUE(same_bits(lu.solve(b.middleCols(first, w)), all.middleCols(first, w)))
          << "width " << width << " first " << first;
    }
  }
  EXPECT_LT((a * all - b).norm(), 1e-12 * b.norm());
}

TEST(StreamedGreensFunctions, EqualTheWholeComputationBitForBitInAnyBatches) {
  const TriMesh mesh = sphere162();
  const std::vector<std::uint8_t> fixed = fix_below(mesh, -0.5);
  GreensRequest request;
  request.specified = Eigen::MatrixXd::Random(3 * mesh.num_vertices(), 2);
  const GreensFunctions whole = compute_greens_functions(mesh, fixed, material, request);
  for (Eigen::Index batch : {1, 4, 1000}) {
    StreamedGreensFunctions streamed(mesh, fixed, material, request);
    ASSERT_EQ(streamed.column_nodes(), whole.column_nodes);
    Eigen::MatrixXd xi(whole.xi.rows(), whole.xi.cols());
    for (Eigen::Index first = 0; first < streamed.block_columns(); first += batch) {
      const Eigen::Index k = std::min(batch, streamed.block_columns() - first);
      xi.middleCols(3 * first, 3 * k) = streamed.solve(first, k);
    }
    const GreensFunctions rest = streamed.finish();
    EXPECT_TRUE(same_bits(xi, whole.xi)) << "batch " << batch;
    EXPECT_TRUE(same_bits(rest.body_force, whole.body_force));
    EXPECT_TRUE(same_bits(rest.responses, whole.responses));
    EXPECT_EQ(rest.xi.size(), 0);
    // dgecon's estimate (OpenBLAS) can differ in its last bits between calls in one process, the
    // same factor notwithstanding; each tool run makes one.
    EXPECT_NEAR(rest.rcond_1, whole.rcond_1, 1e-12 * whole.rcond_1);
    EXPECT_EQ(rest.rim_vertices, whole.rim_vertices);
    // The rim change sums the same terms batch by batch: round-off apart.
    EXPECT_NEAR(rest.rim_change, whole.rim_change, 1e-12 * whole.rim_change) << "batch " << batch;
  }
}

TEST(StreamedGreensFunctions, LeaveTheRimChangeUnknownUntilEveryColumnIsSolved) {
  const TriMesh mesh = sphere162();
  StreamedGreensFunctions streamed(mesh, fix_below(mesh, -0.5), material, GreensRequest{});
  streamed.solve(0, 3);
  EXPECT_THROW(streamed.solve(streamed.block_columns() - 1, 2), Error);
  EXPECT_TRUE(std::isnan(streamed.finish().rim_change));
}

TEST(RimReleaseChange, SummedOverBatchesEqualsTheOneShotFigure) {
  const TriMesh mesh = sphere162();
  const std::vector<std::uint8_t> fixed = fix_below(mesh, -0.5);
  const std::vector<std::int32_t> rim = support_rim(mesh, fixed);
  std::vector<std::int32_t> nodes;
  std::vector<Eigen::Index> loads, rim_blocks;
  for (int v = 0; v < mesh.num_vertices(); ++v)
    if (!fixed[static_cast<std::size_t>(v)]) {
      loads.push_back(static_cast<Eigen::Index>(nodes.size()));
      nodes.push_back(v);
    }
  for (std::int32_t v : rim) {
    rim_blocks.push_back(static_cast<Eigen::Index>(nodes.size()));
    nodes.push_back(v);
  }
  RbvpRequest request;
  request.r_column_nodes = nodes;
  RbvpSystem sys = assemble_rbvp(mesh, fixed, 0.3, request);
  DenseLU(std::move(sys.A)).solve_in_place(sys.r_columns);
  const double once = rim_release_change(sys.r_columns, loads, rim_blocks, rim, fixed);
  ASSERT_TRUE(std::isfinite(once));
  ASSERT_GT(once, 0);
  RimReleaseChange batched(sys.r_columns.rightCols(3 * static_cast<Eigen::Index>(rim.size())), rim, fixed);
  for (std::size_t first = 0; first < loads.size(); first += 10) {
    std::vector<Eigen::Index> part(loads.begin() + static_cast<std::ptrdiff_t>(first),
                                   loads.begin() + static_cast<std::ptrdiff_t>(std::min(first + 10, loads.size())));
    batched.add(sys.r_columns, part);
  }
  EXPECT_NEAR(batched.value(), once, 1e-13 * once);
  EXPECT_EQ(RimReleaseChange(Eigen::MatrixXd(3 * mesh.num_vertices(), 0), {}, fixed).value(), 0.0);
}
