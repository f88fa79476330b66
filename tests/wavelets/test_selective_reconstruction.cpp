// Selective reconstruction (docs/algorithms.md §9) against the full inverse transform, at every vertex,
// for every scheme and the domains of test_wavelets.cpp, dense and sparse (thresholded) input.
//
// Tolerance: the selective path sums the same terms as the inverse in a different order (per
// vertex, recursively) — round-off differences of a few ulps per level; 1e-12 relative to the
// largest value leaves a wide margin, as in test_wavelets.cpp.
// GCC 12 reports false "may be used uninitialized" warnings inside Eigen's AVX-512 reductions.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/wavelets/selective_reconstruction.h"
#include "wavelet_fixtures.h"

using namespace gf;
using namespace gf::test;

namespace {

std::vector<std::int32_t> shuffled(std::int64_t n, unsigned seed) {
  std::vector<std::int32_t> v(static_cast<std::size_t>(n));
  std::iota(v.begin(), v.end(), 0);
  std::mt19937 rng(seed);
  std::shuffle(v.begin(), v.end(), rng);
  return v;
}

}  // namespace

TEST(SelectiveReconstruction, EqualsTheFullInverseAtEveryVertex) {
  for (const NamedMesh& m : meshes())
    for (const Domain& d : domains(m.mm))
      for (WaveletScheme s : all_schemes) {
        const SurfaceWaveletTransform W(m.mm, d.v, s);
        const Eigen::MatrixXd X = random_matrix(W.rows(), 3, 21);
        Eigen::MatrixXd full = X;
        W.inverse(full);
        const double tol = 1e-12 * full.cwiseAbs().maxCoeff();
        const std::string what = m.name + ", " + d.name + ", " + to_string(s);
        // Random order, fresh memo per query, and coarse-to-fine / fine-to-coarse sweeps.
        SelectiveReconstruction R(W);
        R.set_coefficients(X);
        double worst = 0;
        for (std::int32_t j : shuffled(W.size(), 3))
          worst = std::max(worst, (R.block(j) - full.middleRows<3>(3 * j)).cwiseAbs().maxCoeff());
        EXPECT_LE(worst, tol) << what << ", random order";
        worst = 0;
        for (std::int64_t j = W.size() - 1; j >= 0; --j) {
          R.set_coefficients(X);  // forget
          worst = std::max(worst, (R.block(j) - full.middleRows<3>(3 * j)).cwiseAbs().maxCoeff());
        }
        EXPECT_LE(worst, tol) << what << ", cold queries";
        SelectiveReconstruction F(W);
        F.set_coefficients(X);
        std::vector<std::int32_t> order(static_cast<std::size_t>(W.size()));
        std::iota(order.begin(), order.end(), 0);
        EXPECT_LE((F.values(order) - full).cwiseAbs().maxCoeff(), tol) << what << ", coarse to fine";
        // One block vector (1 column), raw view with a stride.
        std::vector<double> raw(static_cast<std::size_t>(W.rows() + 7), 0.0);
        for (Eigen::Index r = 0; r < W.rows(); ++r) raw[r] = X(r, 1);
        F.set_coefficients(raw.data(), 1);
        ASSERT_EQ(F.columns(), 1);
        worst = 0;
        for (std::int32_t j : shuffled(W.size(), 4))
          worst = std::max(worst, (F.value(j) - full.block<3, 1>(3 * j, 1)).cwiseAbs().maxCoeff());
        EXPECT_LE(worst, tol) << what << ", one column";
        // Two columns of a matrix through the stride form.
        F.set_coefficients(X.data() + W.rows(), 2, W.rows());
        worst = 0;
        for (std::int32_t j : shuffled(W.size(), 5))
          worst = std::max(worst, (F.value(j) - full.block(3 * j, 1, 3, 2)).cwiseAbs().maxCoeff());
        EXPECT_LE(worst, tol) << what << ", strided columns";
      }
}

TEST(SelectiveReconstruction, SparseThresholdedColumns) {
  for (const NamedMesh& m : meshes())
    for (const Domain& d : domains(m.mm))
      for (WaveletScheme s : all_schemes) {
        const SurfaceWaveletTransform W(m.mm, d.v, s);
        // Smooth columns so that thresholding drops many blocks.
        const std::int64_t ncols = std::min<std::int64_t>(4, W.size());
        Eigen::MatrixXd X(W.rows(), 3 * ncols);
        for (std::int64_t j = 0; j < ncols; ++j) {
          const Eigen::Vector3d c =
              m.mm.V.row(d.v[static_cast<std::size_t>(j * (W.size() - 1) / std::max<std::int64_t>(1, ncols - 1))]);
          for (std::int64_t i = 0; i < W.size(); ++i) {
            const Eigen::Vector3d r = m.mm.V.row(d.v[static_cast<std::size_t>(i)]).transpose() - c;
            const double q = r.squaredNorm() + 0.01;
            X.block<3, 3>(3 * i, 3 * j) = (Eigen::Matrix3d::Identity() + r * r.transpose() / q) / std::sqrt(q);
          }
        }
        const SparseBlockColumns S = threshold_columns(W, X, 0.02);
        if (d.name == "all") {
          EXPECT_LT(S.nnz(), W.size() * ncols) << "something was dropped";
        }
        const Eigen::MatrixXd full = reconstruct(W, S);
        SelectiveReconstruction R(W);
        for (std::int64_t j = 0; j < ncols; ++j) {
          R.set_column(S, j);
          const auto col = full.middleCols<3>(3 * j);
          const double tol = 1e-12 * std::max(1.0, col.cwiseAbs().maxCoeff());
          double worst = 0;
          for (std::int32_t i : shuffled(W.size(), static_cast<unsigned>(j)))
            worst = std::max(worst, (R.block(i) - col.middleRows<3>(3 * i)).cwiseAbs().maxCoeff());
          EXPECT_LE(worst, tol) << m.name << ", " << d.name << ", " << to_string(s) << ", column " << j;
        }
      }
}

TEST(SelectiveReconstruction, CostPerQueryGrowsWithTheLevelsNotTheSize) {
  // Cold queries (memo forgotten) of finest vertices: the number of (vertex, level) states is
  // bounded by a local cone of ancestors, independent of n; recursion without the memo would
  // grow like 8^L for Butterfly.
  std::vector<double> worst_per_level;
  for (int L = 2; L <= 5; ++L) {
    const MultiresMesh mm = loop_subdivide(make_icosahedron(), L);
    std::vector<std::int32_t> all(static_cast<std::size_t>(mm.num_vertices()));
    std::iota(all.begin(), all.end(), 0);
    const SurfaceWaveletTransform W(mm, all, WaveletScheme::lifted_butterfly);
    const Eigen::MatrixXd X = random_matrix(W.rows(), 3, 1);
    SelectiveReconstruction R(W);
    std::int64_t worst = 0;
    for (std::int32_t j : shuffled(W.size(), 2)) {
      if (W.level(j) != L) continue;
      R.set_coefficients(X);
      R.block(j);
      worst = std::max(worst, R.states_evaluated());
      if (worst > 100000) break;
    }
    worst_per_level.push_back(static_cast<double>(worst));
    RecordProperty("lifted-butterfly cold states, L=" + std::to_string(L), std::to_string(worst));
  }
  // Per added level: a bounded number of new states (the cone widens by a constant per level).
  for (std::size_t i = 1; i < worst_per_level.size(); ++i)
    EXPECT_LT(worst_per_level[i] - worst_per_level[i - 1], 3 * worst_per_level[0]) << "L=" << i + 2;
}

TEST(SelectiveReconstruction, Misuse) {
  const MultiresMesh& mm = meshes()[0].mm;
  std::vector<std::int32_t> all(static_cast<std::size_t>(mm.num_vertices()));
  std::iota(all.begin(), all.end(), 0);
  const SurfaceWaveletTransform W(mm, all, WaveletScheme::lifted_linear);
  SelectiveReconstruction R(W);
  EXPECT_THROW(R.block(0), Error);  // no coefficients yet
  const Eigen::MatrixXd X = random_matrix(W.rows(), 1, 1);
  R.set_coefficients(X);
  EXPECT_THROW(R.block(0), Error);  // one column, not a 3x3 block
  EXPECT_THROW(R.value(W.size()), Error);
  EXPECT_THROW(R.set_coefficients(Eigen::MatrixXd(4, 3)), Error);
  SparseBlockColumns S;
  S.block_rows = 3;
  S.col_ptr = {0, 0};
  EXPECT_THROW(R.set_column(S, 0), Error);
}
