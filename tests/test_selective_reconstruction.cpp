// Selective reconstruction (algorithms.md §9) against the full inverse transform, at every vertex,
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

#include "gf/error.h"
#include "gf/log.h"
#include "gf/loop_subdivide.h"
#include "gf/selective_reconstruction.h"
#include "gf/shapes.h"
#include "gf/support.h"

using namespace gf;

namespace {

const WaveletScheme all_schemes[] = {WaveletScheme::linear, WaveletScheme::lifted_linear, WaveletScheme::butterfly,
                                     WaveletScheme::lifted_butterfly};

struct NamedMesh {
  std::string name;
  MultiresMesh mm;
};

const std::vector<NamedMesh>& meshes() {
  static const std::vector<NamedMesh> m = [] {
    std::vector<NamedMesh> v;
    v.push_back({"icosahedron L3", loop_subdivide(make_icosahedron(), 3)});
    v.push_back({"torus L2", loop_subdivide(make_torus(2.0, 0.7, 12, 8), 2)});
    v.push_back({"double torus L2", loop_subdivide(make_double_torus(), 2)});
    return v;
  }();
  return m;
}

struct Domain {
  std::string name;
  std::vector<std::int32_t> v;
};

std::vector<std::int32_t> balls(const MultiresMesh& mm, const std::vector<Eigen::Vector3d>& centres, double r, bool inside) {
  std::vector<std::int32_t> d;
  for (std::int32_t i = 0; i < mm.num_vertices(); ++i) {
    bool in = false;
    for (const Eigen::Vector3d& c : centres) in = in || (mm.V.row(i).transpose() - c).norm() < r;
    if (in == inside) d.push_back(i);
  }
  return d;
}

// As in test_wavelets.cpp (each test program stands alone).
std::vector<Domain> domains(const MultiresMesh& mm) {
  std::vector<Domain> out;
  const std::int32_t n = static_cast<std::int32_t>(mm.num_vertices());
  std::vector<std::int32_t> all(static_cast<std::size_t>(n));
  std::iota(all.begin(), all.end(), 0);
  out.push_back({"all", all});
  set_verbosity(Verbosity::quiet);
  const Support sup = select_support(mm, {"lowest:0.25"}, "test");
  out.push_back({"free", sup.free_domain()});
  out.push_back({"fixed", sup.fixed_domain()});
  const Eigen::Vector3d lo = mm.V.colwise().minCoeff(), hi = mm.V.colwise().maxCoeff();
  out.push_back({"holes", balls(mm, {mm.V.row(0), mm.V.row(n / 2), mm.V.row(n - 1)}, 0.12 * (hi - lo).norm(), false)});
  double nearest = 1e300;
  for (std::int32_t i = 1; i < mm.num_base_vertices(); ++i) nearest = std::min(nearest, (mm.V.row(i) - mm.V.row(0)).norm());
  out.push_back({"single base vertex", balls(mm, {mm.V.row(0)}, 0.7 * nearest, true)});
  const Eigen::Vector3d c = mm.V.row(n - 1);
  double to_base = 1e300;
  for (std::int32_t i = 0; i < mm.num_base_vertices(); ++i) to_base = std::min(to_base, (mm.V.row(i).transpose() - c).norm());
  out.push_back({"no base vertex", balls(mm, {c}, 0.95 * to_base, true)});
  std::mt19937 rng(7);
  std::vector<std::int32_t> random;
  for (std::int32_t i = 0; i < n; ++i)
    if (std::uniform_real_distribution<double>(0, 1)(rng) < 0.6) random.push_back(i);
  out.push_back({"random 60%", random});
  return out;
}

Eigen::MatrixXd random_matrix(Eigen::Index rows, Eigen::Index cols, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  Eigen::MatrixXd X(rows, cols);
  for (Eigen::Index c = 0; c < cols; ++c)
    for (Eigen::Index r = 0; r < rows; ++r) X(r, c) = g(rng);
  return X;
}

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
        for (std::int32_t j : shuffled(W.size(), 3)) worst = std::max(worst, (R.block(j) - full.middleRows<3>(3 * j)).cwiseAbs().maxCoeff());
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
        for (std::int32_t j : shuffled(W.size(), 4)) worst = std::max(worst, (F.value(j) - full.block<3, 1>(3 * j, 1)).cwiseAbs().maxCoeff());
        EXPECT_LE(worst, tol) << what << ", one column";
        // Two columns of a matrix through the stride form.
        F.set_coefficients(X.data() + W.rows(), 2, W.rows());
        worst = 0;
        for (std::int32_t j : shuffled(W.size(), 5)) worst = std::max(worst, (F.value(j) - full.block(3 * j, 1, 3, 2)).cwiseAbs().maxCoeff());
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
          const Eigen::Vector3d c = m.mm.V.row(d.v[static_cast<std::size_t>(j * (W.size() - 1) / std::max<std::int64_t>(1, ncols - 1))]);
          for (std::int64_t i = 0; i < W.size(); ++i) {
            const Eigen::Vector3d r = m.mm.V.row(d.v[static_cast<std::size_t>(i)]).transpose() - c;
            const double q = r.squaredNorm() + 0.01;
            X.block<3, 3>(3 * i, 3 * j) = (Eigen::Matrix3d::Identity() + r * r.transpose() / q) / std::sqrt(q);
          }
        }
        const SparseBlockColumns S = threshold_columns(W, X, 0.02);
        if (d.name == "all") { EXPECT_LT(S.nnz(), W.size() * ncols) << "something was dropped"; }
        const Eigen::MatrixXd full = reconstruct(W, S);
        SelectiveReconstruction R(W);
        for (std::int64_t j = 0; j < ncols; ++j) {
          R.set_column(S, j);
          const auto col = full.middleCols<3>(3 * j);
          const double tol = 1e-12 * std::max(1.0, col.cwiseAbs().maxCoeff());
          double worst = 0;
          for (std::int32_t i : shuffled(W.size(), static_cast<unsigned>(j))) worst = std::max(worst, (R.block(i) - col.middleRows<3>(3 * i)).cwiseAbs().maxCoeff());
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
