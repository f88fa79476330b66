// Dense LU factorisation with partial pivoting, LAPACK dgetrf / dgetrs (OpenBLAS, threaded):
// factor once, then solve any number of right-hand-side blocks (docs/algorithms.md §4: one LU of A
// serves every Green's function column).
#pragma once
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace gf {

class DenseLU {
 public:
  DenseLU() = default;
  // Factors `a` in place (pass an rvalue to avoid a copy). Throws gf::Error if it is not square,
  // too large for 32-bit LAPACK indices, has non-finite entries, or is exactly singular.
  explicit DenseLU(Eigen::MatrixXd a) { factor(std::move(a)); }
  void factor(Eigen::MatrixXd a);

  bool factored() const { return !ipiv_.empty(); }
  Eigen::Index size() const { return lu_.rows(); }

  // Overwrites rhs (size() x k, any k) with A^-1 rhs. Each column's result has the same bits
  // whatever k and whatever columns it is solved with (solved in full groups of 16, see the source).
  void solve_in_place(Eigen::MatrixXd& rhs) const;
  Eigen::MatrixXd solve(Eigen::MatrixXd rhs) const {
    solve_in_place(rhs);
    return rhs;
  }

  double norm_1() const { return norm_1_; }  // ||A||_1 before factoring
  double rcond_1() const;                    // LAPACK dgecon estimate of 1 / cond_1(A)

  // Flop counts (a multiply-add counts 2, docs/algorithms.md §0).
  static double factor_flops(double n) { return 2.0 / 3.0 * n * n * n; }
  static double solve_flops(double n, double k) { return 2.0 * n * n * k; }
  // Bytes held by a factorisation of an n x n matrix (the matrix and its pivots).
  static std::int64_t bytes(std::int64_t n) { return n * n * 8 + n * 4; }

 private:
  Eigen::MatrixXd lu_;
  std::vector<int> ipiv_;
  double norm_1_ = 0;
};

// The inverse of `a` in place (n x n, any outer stride) by LAPACK dgetrf and dgetri: 2 n^3 flops,
// a third fewer than solving against the identity (8/3 n^3). `ipiv` and `work` are the caller's and
// grow to n and inverse_work_size(n) when smaller, so that nothing is allocated here once they are
// that big (OpenBLAS keeps its own buffers from its first call on): the real-time capacitance
// matrix's refactoring.
// Throws gf::Error for a non-finite entry or an exactly singular matrix (a zero pivot); `a` is
// then overwritten.
void invert_in_place(Eigen::Ref<Eigen::MatrixXd> a, std::vector<int>& ipiv, std::vector<double>& work);
int inverse_work_size(Eigen::Index n);  // dgetri's optimal workspace for n x n, in doubles

// The BLAS/LAPACK thread count (OpenBLAS); 0 leaves the library's default (all cores, or
// OPENBLAS_NUM_THREADS).
void set_blas_threads(int threads);
int blas_threads();

}  // namespace gf
