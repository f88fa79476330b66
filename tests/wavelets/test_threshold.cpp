// Block thresholding, sparse block storage, error measures and quantization (docs/algorithms.md §7).
//
// The columns are a smooth, singular-ish kernel like a Kelvin solution (1/r decay, 3x3 blocks
// with off-diagonal coupling, regularised at r = 0), so thresholding behaves as on real GFs.
// Tolerances: stored blocks are float32 (unit round-off 6e-8) and the inverse transforms have
// modest norms (L <= 3 levels), so ε = 0 reconstructs to well under 1e-6; comparisons with a
// direct computation of the same float32 data in float64 are round-off, 1e-12 relative.
// GCC 12 reports false "may be used uninitialized" warnings inside Eigen's AVX-512 reductions.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/wavelets/wavelet_threshold.h"

using namespace gf;

namespace {

const WaveletScheme all_schemes[] = {WaveletScheme::linear, WaveletScheme::lifted_linear, WaveletScheme::butterfly,
                                     WaveletScheme::lifted_butterfly};

struct Case {
  const char* name;
  MultiresMesh mm;
  std::vector<std::int32_t> free;  // the transformed domain
};

const std::vector<Case>& cases() {
  static const std::vector<Case> c = [] {
    set_verbosity(Verbosity::quiet);
    std::vector<Case> v;
    for (auto [name, base, L] :
         {std::tuple{"icosahedron L3", make_icosahedron(), 3}, std::tuple{"double torus L2", make_double_torus(), 2}}) {
      MultiresMesh mm = loop_subdivide(base, L);
      const Support s = select_support(mm, {"lowest:0.25"}, name);
      v.push_back({name, std::move(mm), s.free_domain()});
    }
    return v;
  }();
  return c;
}

// 3|D| x 3c: block (i, j) = K(x_i - x_j) for the c column vertices (every `step`-th domain vertex).
Eigen::MatrixXd kelvin_like(const MultiresMesh& mm, const std::vector<std::int32_t>& dom, int step) {
  std::vector<std::int32_t> cols;
  for (std::size_t j = 0; j < dom.size(); j += static_cast<std::size_t>(step)) cols.push_back(dom[j]);
  Eigen::MatrixXd X(3 * static_cast<Eigen::Index>(dom.size()), 3 * static_cast<Eigen::Index>(cols.size()));
  const double h2 = 0.05 * 0.05;
  for (std::size_t j = 0; j < cols.size(); ++j)
    for (std::size_t i = 0; i < dom.size(); ++i) {
      const Eigen::Vector3d d = mm.V.row(dom[i]) - mm.V.row(cols[j]);
      const double r2 = d.squaredNorm() + h2;
      X.block<3, 3>(3 * i, 3 * j) = (3.0 * Eigen::Matrix3d::Identity() + d * d.transpose() / r2) / std::sqrt(r2);
    }
  return X;
}

// The thresholded reconstruction computed directly from the definition (eq. 31-33, 70-71).
struct Direct {
  Eigen::MatrixXd Xhat;
  std::int64_t kept = 0;
  std::vector<std::int64_t> kept_per_level;
};
Direct direct(const SurfaceWaveletTransform& W, const Eigen::MatrixXd& X, double eps) {
  Direct d;
  d.Xhat = X;
  d.kept_per_level.assign(static_cast<std::size_t>(W.levels()) + 1, 0);
  const int L = W.levels();
  for (Eigen::Index j = 0; j < X.cols(); j += 3) {
    double ref = 0;  // max over the untransformed column's blocks
    for (Eigen::Index i = 0; i < X.rows(); i += 3) ref = std::max(ref, X.block<3, 3>(i, j).norm());
    Eigen::MatrixXd col = X.middleCols<3>(j);
    W.forward(col);
    for (std::int64_t i = 0; i < W.size(); ++i) {
      const int l = W.level(i);
      auto b = col.middleRows<3>(3 * i);
      if (l > 0 && b.norm() < std::pow(2.0, l - L) * eps * ref) {
        b.setZero();
      } else {
        b = b.cast<float>().cast<double>().eval();
        ++d.kept;
        ++d.kept_per_level[l];
      }
    }
    W.inverse(col);
    d.Xhat.middleCols<3>(j) = col;
  }
  return d;
}

double direct_max_error(const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y) {
  double worst = 0;
  for (Eigen::Index j = 0; j < X.cols(); j += 3) {
    double num = 0, den = 0;
    for (Eigen::Index i = 0; i < X.rows(); i += 3) {
      den = std::max(den, X.block<3, 3>(i, j).norm());
      num = std::max(num, (X.block<3, 3>(i, j) - Y.block<3, 3>(i, j)).norm());
    }
    worst = std::max(worst, num / den);
  }
  return worst;
}

}  // namespace

TEST(Threshold, ZeroEpsilonKeepsEverything) {
  for (const Case& c : cases())
    for (WaveletScheme s : all_schemes) {
      const SurfaceWaveletTransform W(c.mm, c.free, s);
      const Eigen::MatrixXd X = kelvin_like(c.mm, c.free, 9);
      ThresholdStats st;
      const SparseBlockColumns S = threshold_columns(W, X, 0.0, &st);
      const std::int64_t ncols = X.cols() / 3;
      ASSERT_EQ(S.block_cols(), ncols);
      EXPECT_EQ(S.block_rows, W.size());
      EXPECT_EQ(S.nnz(), W.size() * ncols);
      EXPECT_DOUBLE_EQ(compression(S), 1.0);
      for (int l = 0; l <= W.levels(); ++l) {
        EXPECT_EQ(st.kept[l], W.new_at_level(l) * ncols);
        EXPECT_EQ(st.total[l], W.new_at_level(l) * ncols);
      }
      // CSC structure: sorted rows, consistent sizes.
      ASSERT_EQ(S.row.size(), static_cast<std::size_t>(S.nnz()));
      ASSERT_EQ(S.blocks.size(), static_cast<std::size_t>(9 * S.nnz()));
      for (std::int64_t j = 0; j < S.block_cols(); ++j)
        for (std::int64_t k = S.col_ptr[j] + 1; k < S.col_ptr[j + 1]; ++k) ASSERT_LT(S.row[k - 1], S.row[k]);
      const Eigen::MatrixXd Y = reconstruct(W, S);
      EXPECT_LT(rms_error(X, Y), 1e-6) << c.name << ", " << to_string(s) << ": float32 storage only";
      EXPECT_LT(max_error(X, Y), 1e-6) << c.name << ", " << to_string(s);
      // Exactly the float64 inverse of the float32-rounded coefficients.
      const Direct d = direct(W, X, 0.0);
      EXPECT_LT((Y - d.Xhat).norm(), 1e-14 * X.norm());
    }
}

TEST(Threshold, MatchesTheDefinitionAndIsMonotoneInEpsilon) {
  for (const Case& c : cases())
    for (WaveletScheme s : all_schemes) {
      const SurfaceWaveletTransform W(c.mm, c.free, s);
      const Eigen::MatrixXd X = kelvin_like(c.mm, c.free, 7);
      const std::int64_t ncols = X.cols() / 3;
      std::int64_t last = W.size() * ncols + 1;
      double last_rms = -1;
      for (double eps : {0.0, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 1.0, 10.0, 1e6}) {
        ThresholdStats st;
        const SparseBlockColumns S = threshold_columns(W, X, eps, &st);
        const Direct d = direct(W, X, eps);
        EXPECT_EQ(S.nnz(), d.kept) << c.name << ", " << to_string(s) << ", eps " << eps;
        EXPECT_EQ(st.kept, d.kept_per_level) << c.name << ", " << to_string(s) << ", eps " << eps;
        EXPECT_LE(S.nnz(), last) << "monotone in eps";
        EXPECT_EQ(st.kept[0], W.new_at_level(0) * ncols) << "level 0 is never dropped";
        last = S.nnz();
        const Eigen::MatrixXd Y = reconstruct(W, S);
        EXPECT_LT((Y - d.Xhat).norm(), 1e-12 * X.norm());
        // Error measures against a direct computation.
        const double rms = (X - d.Xhat).norm() / X.norm();
        EXPECT_NEAR(rms_error(X, Y), rms, 1e-12 * (1 + rms));
        EXPECT_NEAR(max_error(X, Y), direct_max_error(X, d.Xhat), 1e-12);
        const ReconstructionError e = error_of(X, Y);
        EXPECT_EQ(e.rms, rms_error(X, Y));
        EXPECT_EQ(e.max, max_error(X, Y));
        EXPECT_NEAR(compression(S), static_cast<double>(W.size() * ncols) / static_cast<double>(S.nnz()), 1e-12);
        if (eps >= 1e-3 && eps <= 0.1) {
          EXPECT_GT(compression(S), 1.0) << c.name << ", " << to_string(s) << ", eps " << eps;
        }
        EXPECT_GE(rms_error(X, Y), last_rms - 1e-12) << "fewer blocks, no smaller error (here)";
        last_rms = rms_error(X, Y);
      }
      EXPECT_EQ(last, W.level_counts()[0] * ncols) << "a huge eps leaves only level 0";
    }
}

TEST(Threshold, ReferenceIsTheUntransformedColumn) {
  // §7: the max is over ξ, not ξ~. They differ (lifted coarse coefficients are averages, and
  // Butterfly/Linear details are small), so a threshold relative to ξ~ would keep other blocks.
  const Case& c = cases()[0];
  const SurfaceWaveletTransform W(c.mm, c.free, WaveletScheme::lifted_butterfly);
  const Eigen::MatrixXd X = kelvin_like(c.mm, c.free, 50);
  Eigen::MatrixXd col = X.leftCols<3>();
  const double ref = block_norm_max(col);
  W.forward(col);
  const double ref_t = block_norm_max(col);
  EXPECT_GT(std::abs(ref - ref_t), 1e-3 * ref);
  SparseBlockColumns a, b;
  const double eps = 0.02;
  threshold_append(W, col, ref, eps, a);
  threshold_append(W, col, ref_t, eps, b);
  const SparseBlockColumns S = threshold_columns(W, X.leftCols<3>(), eps);
  EXPECT_EQ(S.row, a.row);
  EXPECT_NE(a.nnz(), b.nnz());
}

TEST(Threshold, LevelEpsilonsHalvePerCoarserLevel) {
  const std::vector<double> e = level_epsilons(3, 0.1);
  ASSERT_EQ(e.size(), 4u);
  EXPECT_DOUBLE_EQ(e[3], 0.1);
  EXPECT_DOUBLE_EQ(e[2], 0.05);
  EXPECT_DOUBLE_EQ(e[1], 0.025);
  EXPECT_DOUBLE_EQ(e[0], 0.0125);
}

TEST(Threshold, ErrorMeasuresOnAHandExample) {
  // Two block rows, two block columns.
  Eigen::MatrixXd X = Eigen::MatrixXd::Zero(6, 6), Y;
  X.block<3, 3>(0, 0) = 2 * Eigen::Matrix3d::Identity();  // ||.||_F = 2 sqrt 3
  X.block<3, 3>(3, 3) = Eigen::Matrix3d::Constant(1.0);   // 3
  Y = X;
  Y(0, 0) += 0.3;  // column 0: 0.3 / (2 sqrt 3)
  Y(4, 4) -= 0.6;  // column 1: 0.6 / 3 = 0.2, the worst
  EXPECT_NEAR(rms_error(X, Y), std::sqrt(0.09 + 0.36) / std::sqrt(12.0 + 9.0), 1e-15);
  EXPECT_NEAR(max_error(X, Y), 0.2, 1e-15);
  EXPECT_EQ(rms_error(X, X), 0.0);
  EXPECT_THROW(rms_error(X, Y.leftCols(3)), Error);
  EXPECT_EQ(block_norm_max(X.leftCols(3)), 2 * std::sqrt(3.0));
}

TEST(Threshold, SparseBlockLayout) {
  const Case& c = cases()[1];
  const SurfaceWaveletTransform W(c.mm, c.free, WaveletScheme::linear);
  const Eigen::MatrixXd X = kelvin_like(c.mm, c.free, 40);
  const SparseBlockColumns S = threshold_columns(W, X, 0.05);
  const Eigen::MatrixXd D = S.to_dense();
  for (std::int64_t j = 0; j < S.block_cols(); ++j) {
    EXPECT_EQ(S.column_dense(j), D.middleCols<3>(3 * j));
    for (std::int64_t k = S.col_ptr[j]; k < S.col_ptr[j + 1]; ++k) {
      // blocks[9k + 3r + c] = block(r, c): row-major, HDF5 (nnz, 3, 3).
      EXPECT_EQ(S.blocks[9 * k + 1], static_cast<float>(D(3 * S.row[k], 3 * j + 1)));
      EXPECT_EQ(S.blocks[9 * k + 3], static_cast<float>(D(3 * S.row[k] + 1, 3 * j)));
    }
  }
  SparseBlockColumns other;
  const SurfaceWaveletTransform W2(c.mm, {0, 1, 2}, WaveletScheme::linear);
  threshold_append(W2, Eigen::MatrixXd::Ones(9, 3), 1.0, 0.0, other);
  EXPECT_THROW(threshold_append(W, X.leftCols<3>(), 1.0, 0.0, other), Error);
  SparseBlockColumns fresh;
  EXPECT_THROW(threshold_append(W, X.leftCols<3>(), 1.0, -1.0, fresh), UsageError);
  EXPECT_THROW(threshold_columns(W, X.leftCols(2), 0.1), Error);
}

TEST(Threshold, QuantizedStorage) {
  for (const Case& c : cases()) {
    const SurfaceWaveletTransform W(c.mm, c.free, WaveletScheme::lifted_butterfly);
    const Eigen::MatrixXd X = kelvin_like(c.mm, c.free, 11);
    const SparseBlockColumns S = threshold_columns(W, X, 0.01);
    const ReconstructionError e0 = error_of(X, reconstruct(W, S));
    double added[2];
    int t = 0;
    for (int bits : {16, 8}) {
      const QuantizedBlockColumns Q = quantize(S, bits);
      EXPECT_EQ(Q.qmax(), bits == 16 ? 32767 : 127);
      EXPECT_EQ(Q.row, S.row);
      EXPECT_EQ(Q.col_ptr, S.col_ptr);
      const SparseBlockColumns R = dequantize(Q);
      for (std::int64_t j = 0; j < S.block_cols(); ++j) {
        float m = 0;
        for (std::int64_t k = 9 * S.col_ptr[j]; k < 9 * S.col_ptr[j + 1]; ++k) m = std::max(m, std::abs(S.blocks[k]));
        EXPECT_EQ(Q.scale[j], m);
        // Half a step, plus float32 rounding of the dequantized value.
        const double bound = 0.5 * m / Q.qmax() + 1e-7 * m;
        for (std::int64_t k = 9 * S.col_ptr[j]; k < 9 * S.col_ptr[j + 1]; ++k) {
          ASSERT_LE(std::abs(Q.values[k]), Q.qmax());
          ASSERT_LE(std::abs(R.blocks[k] - S.blocks[k]), bound) << bits << " bits";
        }
      }
      const ReconstructionError e = error_of(X, reconstruct(W, R));
      added[t++] = e.rms - e0.rms;
      RecordProperty(std::string(c.name) + " rms " + std::to_string(bits) + " bits", std::to_string(e.rms));
      RecordProperty(std::string(c.name) + " max " + std::to_string(bits) + " bits", std::to_string(e.max));
      // 16 bits adds nothing visible at eps = 1e-2; 8 bits (steps of 1/254 of the largest
      // coefficient) stays within a few times the thresholding error itself.
      if (bits == 16) {
        EXPECT_LT(std::abs(e.rms - e0.rms), 1e-3 * e0.rms);
      }
      if (bits == 8) {
        EXPECT_LT(e.rms, 5 * e0.rms + 1e-3);
      }
    }
    EXPECT_LT(std::abs(added[0]), std::abs(added[1]) + 1e-12);
    RecordProperty(std::string(c.name) + " rms float32", std::to_string(e0.rms));
  }
  EXPECT_THROW(quantize(SparseBlockColumns{}, 12), UsageError);
  // An all-zero column quantizes to zeros with scale 0.
  SparseBlockColumns z;
  z.block_rows = 1;
  z.col_ptr = {0, 1};
  z.row = {0};
  z.blocks.assign(9, 0.0f);
  const SparseBlockColumns zr = dequantize(quantize(z, 8));
  EXPECT_EQ(zr.blocks, z.blocks);
}
