#include "gf/core/norm1_estimate.h"

#include <limits>
#include <vector>

#include <fmt/core.h>

#include "gf/core/error.h"

// LAPACK's reverse-communication 1-norm estimator (Fortran interface, LP64; no CHARACTER arguments).
extern "C" void dlacn2_(const int* n, double* v, double* x, int* isgn, double* est, int* kase, int* isave);

namespace gf {

Norm1Estimate estimate_norm1(Eigen::Index n, const std::function<void(Eigen::VectorXd& x, bool transpose)>& apply) {
  Norm1Estimate out;
  if (n == 0) return out;
  if (n > std::numeric_limits<int>::max())
    throw Error(fmt::format("1-norm estimate: size {} exceeds LAPACK's 32-bit index range", n));
  const int ni = static_cast<int>(n);
  Eigen::VectorXd v(n), x = Eigen::VectorXd::Zero(n);
  std::vector<int> isgn(static_cast<std::size_t>(n));
  int kase = 0, isave[3] = {0, 0, 0};
  double est = 0;
  while (true) {
    dlacn2_(&ni, v.data(), x.data(), isgn.data(), &est, &kase, isave);
    if (kase == 0) break;
    apply(x, kase == 2);  // kase 1: x <- M x; kase 2: x <- Mᵀ x
    ++out.products;
  }
  out.norm = est;
  return out;
}

}  // namespace gf
