// The one-pass kernels of the capacitance updates (gf/runtime/thin_products.h) against Eigen's
// products: every width k (in and across the kernels' chunks of 3 and 8), sizes that are and are
// not multiples of the vector width, and operands that are blocks of larger matrices (an outer
// stride, as the capacitance matrix's corners have). The kernels sum in another order than Eigen,
// so they agree to round-off: for sums of c terms of size 1 the difference is at most about
// c * 2^-53 * (the sum of |terms|), far below the 1e-13 relative asserted here.
#include <gtest/gtest.h>

#include <random>

#include <Eigen/Core>

#include "gf/runtime/thin_products.h"

using namespace gf;

namespace {

Eigen::MatrixXd random_matrix(Eigen::Index r, Eigen::Index c, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::MatrixXd a(r, c);
  for (Eigen::Index j = 0; j < c; ++j)
    for (Eigen::Index i = 0; i < r; ++i) a(i, j) = u(rng);
  return a;
}

double relative(const Eigen::Ref<const Eigen::MatrixXd>& a, const Eigen::Ref<const Eigen::MatrixXd>& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

}  // namespace

TEST(ThinProducts, BothProductsEqualEigensForEveryWidthAndSize) {
  std::mt19937 rng(7);
  for (Eigen::Index r : {1, 7, 8, 13, 64, 301})
    for (Eigen::Index c : {1, 2, 9, 300})
      for (Eigen::Index k : {1, 2, 3, 4, 6, 7, 24}) {
        const Eigen::MatrixXd big = random_matrix(r + 5, c + 3, rng);
        const auto P = big.block(2, 1, r, c);
        const Eigen::MatrixXd B = random_matrix(c, k, rng), Ct = random_matrix(r, k, rng);
        Eigen::MatrixXd Ubig = Eigen::MatrixXd::Constant(r + 4, k, 99.0), W(k, c);
        thin_products(P, B, Ct, Ubig.middleRows(1, r), W);
        EXPECT_LT(relative(Ubig.middleRows(1, r), P * B), 1e-13) << r << " x " << c << ", k " << k;
        EXPECT_LT(relative(W, Ct.transpose() * P), 1e-13) << r << " x " << c << ", k " << k;
        EXPECT_EQ(Ubig(0, 0), 99.0);  // nothing outside the block is written
        EXPECT_EQ(Ubig(r + 1, k - 1), 99.0);
      }
}

TEST(ThinProducts, UpdateEqualsEigensRankKUpdateAndTouchesOnlyItsBlock) {
  std::mt19937 rng(11);
  for (Eigen::Index r : {1, 9, 16, 300})
    for (Eigen::Index c : {1, 5, 300})
      for (Eigen::Index k : {1, 3, 5, 8, 9, 17, 24}) {
        Eigen::MatrixXd big = random_matrix(r + 3, c + 2, rng);
        const Eigen::MatrixXd before = big;
        const Eigen::MatrixXd U = random_matrix(r, k, rng), Wbig = random_matrix(k + 2, c, rng);
        thin_update(big.block(1, 1, r, c), U, Wbig.middleRows(1, k));
        Eigen::MatrixXd expected = before;
        expected.block(1, 1, r, c) += U * Wbig.middleRows(1, k);
        EXPECT_LT(relative(big, expected), 1e-14) << r << " x " << c << ", k " << k;
        EXPECT_EQ(big.row(0), before.row(0));
        EXPECT_EQ(big.col(c + 1), before.col(c + 1));
      }
}
