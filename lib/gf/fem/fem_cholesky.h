// Sparse Cholesky factorisation of a symmetric positive definite matrix by CHOLMOD (SuiteSparse;
// supernodal LLᵀ with a fill-reducing ordering, BLAS-3 in the factorisation and in multi-right-
// hand-side solves): factor once, then solve any number of right-hand-side blocks (the FEM
// Green's function columns, docs/algorithms.md §4 last paragraph).
#pragma once
#include <cstdint>
#include <memory>

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace gf {

class SparseCholesky {
 public:
  // Factors A (square; only its lower triangle is read). Throws gf::Error naming `what` when A is
  // not positive definite (with the failing column), or on CHOLMOD errors (out of memory, ...).
  explicit SparseCholesky(const Eigen::SparseMatrix<double>& A, const char* what = "matrix");
  ~SparseCholesky();
  SparseCholesky(const SparseCholesky&) = delete;
  SparseCholesky& operator=(const SparseCholesky&) = delete;

  Eigen::Index size() const { return n_; }
  // Overwrites rhs (size() x k) with A^-1 rhs. Thread-safe (concurrent solves share the factor).
  void solve_in_place(Eigen::MatrixXd& rhs) const;

  std::int64_t factor_nonzeros() const { return factor_nnz_; }  // nnz(L) (supernodal storage)
  double factor_flops() const { return flops_; }                // CHOLMOD's count for LLᵀ
  std::int64_t peak_bytes() const { return peak_bytes_; }       // CHOLMOD's peak memory use
  // 1 / cond_1(A) = 1 / (||A||_1 ||A^-1||_1), ||A^-1||_1 by Hager/Higham's estimator (LAPACK dlacn2,
  // gf/core/norm1_estimate.h) with rcond_solves() single-vector solves (typically 4-5) after the
  // factorisation: a lower bound of ||A^-1||_1, in practice within a factor 3.
  double rcond() const { return rcond_; }
  int rcond_solves() const { return rcond_solves_; }
  const char* ordering() const { return ordering_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  Eigen::Index n_ = 0;
  std::int64_t factor_nnz_ = 0, peak_bytes_ = 0;
  double flops_ = 0, rcond_ = 0;
  int rcond_solves_ = 0;
  const char* ordering_ = "";
};

}  // namespace gf
