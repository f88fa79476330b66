#include "gf/fem/fem_cholesky.h"

#include <cmath>
#include <cstring>

#include <cholmod.h>
#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/core/norm1_estimate.h"

namespace gf {

struct SparseCholesky::Impl {
  cholmod_common common;
  cholmod_factor* factor = nullptr;
  Impl() {
    cholmod_l_start(&common);
    common.print = 0;  // CHOLMOD prints to stdout otherwise (the tools' data channel)
    common.error_handler = nullptr;
    common.supernodal = CHOLMOD_SUPERNODAL;
  }
  ~Impl() {
    if (factor) cholmod_l_free_factor(&factor, &common);
    cholmod_l_finish(&common);
  }
};

namespace {
const char* ordering_name(int o) {
  switch (o) {
    case CHOLMOD_NATURAL:
      return "natural";
    case CHOLMOD_GIVEN:
      return "given";
    case CHOLMOD_AMD:
      return "AMD";
    case CHOLMOD_METIS:
      return "METIS";
    case CHOLMOD_NESDIS:
      return "NESDIS";
    case CHOLMOD_COLAMD:
      return "COLAMD";
    case CHOLMOD_POSTORDERED:
      return "postordered";
    default:
      return "unknown";
  }
}
}  // namespace

SparseCholesky::SparseCholesky(const Eigen::SparseMatrix<double>& A, const char* what)
    : impl_(std::make_unique<Impl>()) {
  if (A.rows() != A.cols()) throw Error(fmt::format("{}: {} x {} is not square", what, A.rows(), A.cols()));
  n_ = A.rows();
  if (n_ == 0) return;
  cholmod_common* c = &impl_->common;
  std::int64_t nnz = 0;
  // ||A||_1 of the symmetric A from its lower triangle: each off-diagonal entry counts in two columns.
  Eigen::VectorXd column_sums = Eigen::VectorXd::Zero(n_);
  for (Eigen::Index j = 0; j < A.outerSize(); ++j)
    for (Eigen::SparseMatrix<double>::InnerIterator it(A, j); it; ++it)
      if (it.row() >= j) {
        ++nnz;
        column_sums[j] += std::abs(it.value());
        if (it.row() > j) column_sums[it.row()] += std::abs(it.value());
      }
  cholmod_sparse* a = cholmod_l_allocate_sparse(static_cast<std::size_t>(n_), static_cast<std::size_t>(n_),
                                                static_cast<std::size_t>(nnz), 1, 1, -1, CHOLMOD_REAL, c);
  if (!a) throw Error(fmt::format("{}: CHOLMOD could not allocate the matrix (status {})", what, c->status));
  auto* p = static_cast<SuiteSparse_long*>(a->p);
  auto* ii = static_cast<SuiteSparse_long*>(a->i);
  auto* x = static_cast<double*>(a->x);
  std::int64_t k = 0;
  for (Eigen::Index j = 0; j < A.outerSize(); ++j) {
    p[j] = k;
    // Eigen's compressed columns are sorted by row.
    for (Eigen::SparseMatrix<double>::InnerIterator it(A, j); it; ++it)
      if (it.row() >= j) {
        if (!std::isfinite(it.value())) {
          cholmod_l_free_sparse(&a, c);
          throw Error(fmt::format("{}: entry ({}, {}) is not finite", what, it.row(), j));
        }
        ii[k] = it.row();
        x[k] = it.value();
        ++k;
      }
  }
  p[n_] = k;
  impl_->factor = cholmod_l_analyze(a, c);
  if (!impl_->factor) {
    cholmod_l_free_sparse(&a, c);
    throw Error(fmt::format("{}: CHOLMOD's analysis failed (status {}; out of memory?)", what, c->status));
  }
  const int ok = cholmod_l_factorize(a, impl_->factor, c);
  cholmod_l_free_sparse(&a, c);
  if (!ok || c->status == CHOLMOD_OUT_OF_MEMORY)
    throw Error(fmt::format("{}: CHOLMOD's factorisation failed (status {}; out of memory?)", what, c->status));
  if (c->status == CHOLMOD_NOT_POSDEF || impl_->factor->minor < static_cast<std::size_t>(n_))
    throw Error(
        fmt::format("{}: not positive definite (CHOLMOD stopped at column {} of {})", what, impl_->factor->minor, n_));
  factor_nnz_ = static_cast<std::int64_t>(c->lnz);
  flops_ = c->fl;
  peak_bytes_ = static_cast<std::int64_t>(c->memory_usage);
  // 1 / cond_1(A): ||A^-1||_1 by Hager/Higham's estimator with solves (A symmetric: Aᵀ = A).
  const Norm1Estimate inverse = estimate_norm1(n_, [&](Eigen::VectorXd& v, bool) {
    Eigen::MatrixXd b = v;
    solve_in_place(b);
    v = b.col(0);
  });
  const double norm = column_sums.maxCoeff();
  rcond_ = norm > 0 && inverse.norm > 0 ? 1.0 / (norm * inverse.norm) : 0.0;
  rcond_solves_ = inverse.products;
  ordering_ = ordering_name(impl_->factor->ordering);
}

SparseCholesky::~SparseCholesky() = default;

void SparseCholesky::solve_in_place(Eigen::MatrixXd& rhs) const {
  if (rhs.rows() != n_) throw Error(fmt::format("sparse Cholesky solve: {} rows, expected {}", rhs.rows(), n_));
  if (n_ == 0 || rhs.cols() == 0) return;
  // A fresh cholmod_common per call: the factor is only read, so concurrent solves are safe.
  cholmod_common c;
  cholmod_l_start(&c);
  c.print = 0;
  c.error_handler = nullptr;
  cholmod_dense b;
  std::memset(&b, 0, sizeof b);
  b.nrow = static_cast<std::size_t>(rhs.rows());
  b.ncol = static_cast<std::size_t>(rhs.cols());
  b.nzmax = b.nrow * b.ncol;
  b.d = b.nrow;
  b.x = rhs.data();
  b.xtype = CHOLMOD_REAL;
  b.dtype = CHOLMOD_DOUBLE;
  cholmod_dense* x = cholmod_l_solve(CHOLMOD_A, impl_->factor, &b, &c);
  if (!x) {
    const int status = c.status;
    cholmod_l_finish(&c);
    throw Error(fmt::format("sparse Cholesky solve failed (CHOLMOD status {}; out of memory?)", status));
  }
  for (Eigen::Index j = 0; j < rhs.cols(); ++j)
    std::memcpy(rhs.col(j).data(), static_cast<const double*>(x->x) + j * static_cast<Eigen::Index>(x->d),
                sizeof(double) * static_cast<std::size_t>(n_));
  cholmod_l_free_dense(&x, &c);
  cholmod_l_finish(&c);
}

}  // namespace gf
