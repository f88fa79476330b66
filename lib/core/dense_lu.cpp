#include "gf/core/dense_lu.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/core.h>

#include "gf/core/error.h"

// LAPACK (Fortran interface, LP64 as in Debian's OpenBLAS). The trailing size_t arguments are the
// hidden lengths of CHARACTER arguments that gfortran-compiled LAPACK expects.
extern "C" {
void dgetrf_(const int* m, const int* n, double* a, const int* lda, int* ipiv, int* info);
void dgetrs_(const char* trans, const int* n, const int* nrhs, const double* a, const int* lda, const int* ipiv,
             double* b, const int* ldb, int* info, std::size_t trans_len);
void dgetri_(const int* n, double* a, const int* lda, const int* ipiv, double* work, const int* lwork, int* info);
void dgecon_(const char* norm, const int* n, const double* a, const int* lda, const double* anorm, double* rcond,
             double* work, int* iwork, int* info, std::size_t norm_len);
// OpenBLAS extensions; weak so that another LAPACK still links (then thread control is a no-op).
void openblas_set_num_threads(int) __attribute__((weak));
int openblas_get_num_threads() __attribute__((weak));
}

namespace gf {

namespace {
int lapack_int(Eigen::Index v, const char* what) {
  if (v > std::numeric_limits<int>::max())
    throw Error(fmt::format("dense LU: {} = {} exceeds LAPACK's 32-bit index range", what, v));
  return static_cast<int>(v);
}
}  // namespace

void DenseLU::factor(Eigen::MatrixXd a) {
  ipiv_.clear();
  if (a.rows() != a.cols()) throw Error(fmt::format("dense LU: matrix is {} x {}, not square", a.rows(), a.cols()));
  if (a.rows() == 0) throw Error("dense LU: empty matrix");
  if (!a.allFinite()) throw Error("dense LU: the matrix has non-finite entries");
  const int n = lapack_int(a.rows(), "matrix size");
  norm_1_ = a.cwiseAbs().colwise().sum().maxCoeff();
  lu_ = std::move(a);
  std::vector<int> ipiv(static_cast<std::size_t>(n));
  int info = 0;
  dgetrf_(&n, &n, lu_.data(), &n, ipiv.data(), &info);
  if (info < 0) throw Error(fmt::format("dense LU: dgetrf rejected argument {}", -info));
  if (info > 0)
    throw Error(fmt::format("dense LU: the {} x {} matrix is singular (zero pivot in column {})", n, n, info));
  ipiv_ = std::move(ipiv);
}

void DenseLU::solve_in_place(Eigen::MatrixXd& rhs) const {
  if (!factored()) throw Error("dense LU: solve before factor");
  if (rhs.rows() != lu_.rows())
    throw Error(fmt::format("dense LU: right-hand side has {} rows, the matrix {}", rhs.rows(), lu_.rows()));
  if (rhs.cols() == 0) return;
  const int n = static_cast<int>(lu_.rows());
  lapack_int(rhs.cols(), "right-hand sides");
  const char trans = 'N';
  auto getrs = [&](double* b, Eigen::Index cols) {
    const int k = static_cast<int>(cols);
    int info = 0;
    dgetrs_(&trans, &n, &k, lu_.data(), &n, ipiv_.data(), b, &n, &info, 1);
    if (info != 0) throw Error(fmt::format("dense LU: dgetrs failed (info {})", info));
  };
  // OpenBLAS's triangular solves take the right-hand sides in groups of its unroll width (4 columns
  // here; at most 16 on any of its kernels) and solve the columns of a last, partial group by other
  // code, which rounds differently. So that a column's solution has the same bits whatever batch it
  // comes in (the streamed compression equals the dense path bit for bit), the columns are solved as
  // full groups of 16: the last k mod 16 padded with zero columns.
  constexpr Eigen::Index group = 16;
  const Eigen::Index body = rhs.cols() / group * group;
  if (body > 0) getrs(rhs.data(), body);
  if (const Eigen::Index tail = rhs.cols() - body) {
    Eigen::MatrixXd last = Eigen::MatrixXd::Zero(rhs.rows(), group);
    last.leftCols(tail) = rhs.rightCols(tail);
    getrs(last.data(), group);
    rhs.rightCols(tail) = last.leftCols(tail);
  }
}

double DenseLU::rcond_1() const {
  if (!factored()) throw Error("dense LU: rcond before factor");
  const int n = static_cast<int>(lu_.rows());
  std::vector<double> work(4 * static_cast<std::size_t>(n));
  std::vector<int> iwork(static_cast<std::size_t>(n));
  double rcond = 0;
  int info = 0;
  const char norm = '1';
  dgecon_(&norm, &n, lu_.data(), &n, &norm_1_, &rcond, work.data(), iwork.data(), &info, 1);
  if (info != 0) throw Error(fmt::format("dense LU: dgecon failed (info {})", info));
  return rcond;
}

int inverse_work_size(Eigen::Index n) {
  const int size = lapack_int(std::max<Eigen::Index>(n, 1), "matrix size");
  int lwork = -1, info = 0;
  double query = 0;
  dgetri_(&size, nullptr, &size, nullptr, &query, &lwork, &info);
  return std::max(size, static_cast<int>(query));
}

void invert_in_place(Eigen::Ref<Eigen::MatrixXd> a, std::vector<int>& ipiv, std::vector<double>& work) {
  if (a.rows() != a.cols())
    throw Error(fmt::format("dense inverse: matrix is {} x {}, not square", a.rows(), a.cols()));
  if (a.rows() == 0) return;
  if (!a.allFinite()) throw Error("dense inverse: the matrix has non-finite entries");
  const int n = lapack_int(a.rows(), "matrix size"), lda = lapack_int(a.outerStride(), "leading dimension");
  if (ipiv.size() < static_cast<std::size_t>(n)) ipiv.resize(static_cast<std::size_t>(n));
  // dgetri's blocked optimum (reserved by real-time callers, so that this allocates nothing there).
  const std::size_t best = static_cast<std::size_t>(inverse_work_size(n));
  if (work.size() < best) work.resize(best);
  const int lwork = lapack_int(static_cast<Eigen::Index>(work.size()), "workspace");
  int info = 0;
  dgetrf_(&n, &n, a.data(), &lda, ipiv.data(), &info);
  if (info < 0) throw Error(fmt::format("dense inverse: dgetrf rejected argument {}", -info));
  if (info > 0)
    throw Error(fmt::format("dense inverse: the {} x {} matrix is singular (zero pivot in column {})", n, n, info));
  dgetri_(&n, a.data(), &lda, ipiv.data(), work.data(), &lwork, &info);
  if (info != 0) throw Error(fmt::format("dense inverse: dgetri failed (info {})", info));
}

void set_blas_threads(int threads) {
  if (threads > 0 && openblas_set_num_threads) openblas_set_num_threads(threads);
}

int blas_threads() { return openblas_get_num_threads ? openblas_get_num_threads() : 1; }

}  // namespace gf
