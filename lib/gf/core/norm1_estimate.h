// The 1-norm of a matrix known only through its products with vectors: Hager's method with
// Higham's refinements (LAPACK dlacn2, reverse communication; Higham, "FORTRAN codes for estimating
// the one-norm of a real or complex matrix", ACM TOMS 14, 1988). Typically 4-5 products; the
// estimate is a lower bound of ||M||_1 and, in practice, within a factor 3 of it. The condition
// number of a factored matrix: ||A||_1 ||A^-1||_1 with M = A^-1 applied by solves.
#pragma once
#include <functional>

#include <Eigen/Core>

namespace gf {

struct Norm1Estimate {
  double norm = 0;   // the estimate of ||M||_1 (a lower bound)
  int products = 0;  // products with M or Mᵀ that it took
};

// Estimates ||M||_1 of an n x n matrix M. `apply(x, transpose)` overwrites the n-vector x with
// M x (transpose false) or Mᵀ x (true). n = 0 gives 0. Throws gf::Error for n above LAPACK's 32-bit
// range; exceptions from `apply` pass through.
Norm1Estimate estimate_norm1(Eigen::Index n, const std::function<void(Eigen::VectorXd& x, bool transpose)>& apply);

}  // namespace gf
