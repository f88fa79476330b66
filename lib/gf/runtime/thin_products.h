// The products of a low-rank update of a dense matrix, each in one pass over it: the kernels of
// the capacitance matrix's bordering and downdating (docs/algorithms.md §5, "updating").
//
// A rank-k change of C^-1 (m x m, k = 1 to a few dozen) costs O(m^2 k) flops, but for small k its
// time is the time to stream C^-1 through the cache: at m = 300 the matrix is 0.7 MB, an L2
// resident, and each pass over it costs about what one matrix-vector product does. General GEMM
// (Eigen's or OpenBLAS's) packs its operands for large k and takes 2-4 passes' time at k = 3; these
// kernels read the big matrix once for both products of a bordering and read-modify-write it
// once for the update, with the thin factors held in L1.
//
// Sizes: P r x c (any outer stride, inner stride 1), k any; the results are those of the
// expressions in the comments to round-off (the summation order differs from Eigen's).
// Errors: none; the sizes must agree (checked by eigen_assert only).
#pragma once
#include <Eigen/Core>

namespace gf {

// U = P B and W = Ct^T P in one pass over P per three columns of B and Ct.
//   P  r x c;  B  c x k;  Ct  r x k (the transpose of the k x r row block C);  U  r x k;  W  k x c.
void thin_products(const Eigen::Ref<const Eigen::MatrixXd>& P, const Eigen::Ref<const Eigen::MatrixXd>& B,
                   const Eigen::Ref<const Eigen::MatrixXd>& Ct, Eigen::Ref<Eigen::MatrixXd> U,
                   Eigen::Ref<Eigen::MatrixXd> W);

// P += U W in one pass over P per eight columns of U.
//   P  r x c;  U  r x k;  W  k x c.
void thin_update(Eigen::Ref<Eigen::MatrixXd> P, const Eigen::Ref<const Eigen::MatrixXd>& U,
                 const Eigen::Ref<const Eigen::MatrixXd>& W);

}  // namespace gf
