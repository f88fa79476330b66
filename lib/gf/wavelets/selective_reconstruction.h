// Selective reconstruction: values of W^-1 x at chosen domain vertices without a full inverse
// transform (docs/algorithms.md §9, paper §5.3). Used to build capacitance entries (the S rows of the
// S columns) and E^T W^-1 g in the fast-summation CMA (§8 steps 2 and 4).
//
// Let u_l(v) be vertex v's scaling coefficient after the inverse steps up to level l (level(v) <=
// l <= L; u_L = W^-1 x). The inverse step l-1 -> l gives
//   u_l(v) = x_v + Σ_p c_vp u_l(p)                         if l = level(v) >= 1 (prediction),
//   u_0(v) = x_v                                           for base vertices,
//   u_l(v) = u_{l-1}(v) - Σ_{m in M(l-1) ∩ D} σ_vm x_m      if l > level(v) (undo the update),
// where the prediction sources p are coarser than v and the update sum runs over the odd vertices
// of level l whose parents include v: those are detail coefficients, read directly. So a value
// needs the prediction sources' values at the level v appears (recursively) and, for lifted
// schemes, the details around v and around each ancestor at every level since it appeared. Values
// are memoised per (vertex, level). The ancestors of v at each coarser level lie in a bounded
// patch, so a cold query costs O(L) = O(log n) states in practice (measured, lifted Butterfly on the
// icosahedron: 38, 66, 101, 139 states for L = 2..5), at most O(L^2) (a bounded number of
// ancestors per level, each with a chain of at most L levels); clustered or repeated queries reuse
// the memo. Unlifted schemes have u_l(v) = u_level(v)(v): one state per ancestor.
#pragma once
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "gf/wavelets/surface_wavelets.h"
#include "gf/wavelets/wavelet_threshold.h"

namespace gf {

class SelectiveReconstruction {
 public:
  // Keeps a reference to W, which must outlive this object.
  explicit SelectiveReconstruction(const SurfaceWaveletTransform& W);

  // The wavelet coefficients to reconstruct from: `columns` block vectors of 3|D| doubles,
  // `stride` doubles apart (0: 3|D|). A view: the data must stay alive and unchanged while
  // queried. Any set_* call forgets the memoised values (O(1)).
  // `vertex_stride`: doubles from one vertex's 3 values to the next's (3, or 4 for padded storage).
  void set_coefficients(const double* x, int columns, std::int64_t stride = 0, int vertex_stride = 3);
  void set_coefficients(const Eigen::MatrixXd& X);  // 3|D| x k view
  // Column j of a sparse block matrix (3 columns): scattered into an internal buffer in O(nnz).
  void set_column(const SparseBlockColumns& S, std::int64_t j);

  int columns() const { return columns_; }
  // (W^-1 x) at local vertex j: 3 x columns(), column-major into out[3 c + r].
  void value(std::int64_t local, double* out);
  Eigen::MatrixXd value(std::int64_t local);  // 3 x columns()
  Eigen::Matrix3d block(std::int64_t local);  // columns() == 3: the 3x3 block
  // Rows of several vertices: 3 |locals| x columns().
  Eigen::MatrixXd values(const std::vector<std::int32_t>& locals);

  // (vertex, level) states computed since the last set_* call (for cost studies).
  std::int64_t states_evaluated() const { return evaluated_; }

 private:
  const double* eval(std::int32_t j, int l);
  double coeff(std::int32_t j, int r, int c) const {
    return data_[vertex_stride_ * static_cast<std::int64_t>(j) + r + c * stride_];
  }
  void forget();

  const SurfaceWaveletTransform& W_;
  bool lifted_;
  int L_;
  std::vector<std::int64_t> slot0_;  // memo slot of (j, level(j)); (j, l) is slot0_[j] + l - level(j)
  // Update children per memo slot (j, l), l > level(j): the odd m of level l with σ_jm (CSR).
  std::vector<std::int64_t> child_ptr_;
  std::vector<std::int32_t> child_idx_;
  std::vector<double> child_w_;
  std::vector<double> memo_;          // 3 columns_ doubles per slot
  std::vector<std::uint32_t> stamp_;  // slot valid iff stamp_ == generation_
  std::uint32_t generation_ = 1;
  const double* data_ = nullptr;
  std::int64_t stride_ = 0;
  std::int64_t vertex_stride_ = 3;
  int columns_ = 0;
  std::int64_t evaluated_ = 0;
  // set_column's buffer (3|D| x 3, column-major) and the rows it holds.
  std::vector<double> buffer_;
  std::vector<std::int32_t> buffer_rows_;
};

}  // namespace gf
