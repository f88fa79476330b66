// Block thresholding of wavelet Green's function columns, their sparse storage, error measures and
// quantized storage (docs/algorithms.md §7, paper eq. 31-33, 70-72, §4.6).
//
// A GF block column j restricted to the rows of domain D is a 3|D| x 3 matrix ξ_·j (rows in the
// transform's local order, 3 per vertex); its wavelet transform ξ~_·j = W ξ_·j (eq. 28-29). Block i
// (rows 3i..3i+2) is kept if level(i) = 0 or
//     ||ξ~_ij||_F >= ε_level(i) * max_{k in D} ||ξ_kj||_F,   ε_l = 2^(l-L) ε.
// The reference max is over the UNtransformed column ξ (§7 writes ξ, not ξ~): it is the column's
// largest physical response, so ε is an error budget relative to it, independent of how the
// wavelet basis happens to scale the coarse coefficients. With ε = 0 every block is kept.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gf/wavelets/surface_wavelets.h"

namespace gf {

// Which rule chooses the kept blocks (docs/algorithms.md §7): `paper`, the per-column, per-level ε of
// eq. 31-33 below (level 0 always kept); `budget`, the RMS error budget of
// gf/wavelets/coefficient_selection.h (synthesis-weighted, every level, its cut found by reconstruction).
enum class Selection { paper, budget };
const char* to_string(Selection s);                     // "paper" | "budget"
Selection selection_from_string(const std::string& s);  // throws UsageError naming the choices

// CSC-like sparse matrix of 3x3 float32 blocks, as stored in files: column j's blocks are
// k = col_ptr[j] .. col_ptr[j+1]-1, at block row row[k] (ascending within a column), entries
// blocks[9k + 3r + c] = block(r, c) (row-major, HDF5 shape (nnz, 3, 3)).
struct SparseBlockColumns {
  std::int64_t block_rows = 0;           // |D|
  std::vector<std::int64_t> col_ptr{0};  // block_cols() + 1
  std::vector<std::int32_t> row;         // nnz
  std::vector<float> blocks;             // 9 nnz

  std::int64_t block_cols() const { return static_cast<std::int64_t>(col_ptr.size()) - 1; }
  std::int64_t nnz() const { return col_ptr.back(); }
  Eigen::Matrix3d block(std::int64_t k) const;
  // Dense 3 block_rows x 3 block_cols, in the wavelet domain (zeros where dropped).
  Eigen::MatrixXd to_dense() const;
  // Dense 3 block_rows x 3 of one column.
  Eigen::MatrixXd column_dense(std::int64_t j) const;
};

// Per-level counts of kept and examined blocks (index l = 0..L), summed over the columns.
struct ThresholdStats {
  std::vector<std::int64_t> kept, total;
  void resize(int levels);
};

// ε_l = 2^(l-L) ε for l = 0..L (level 0 is never dropped whatever its ε_0).
std::vector<double> level_epsilons(int levels, double eps);
// max_i ||block_i||_F over the 3x3 blocks of a 3|D| x 3 column.
double block_norm_max(const Eigen::Ref<const Eigen::MatrixXd>& column);

// Appends one thresholded column: `wavelet_column` = ξ~_·j (3|D| x 3), `reference_max` =
// max_k ||ξ_kj||_F of the untransformed column. Returns the number of blocks kept.
std::int64_t threshold_append(const SurfaceWaveletTransform& W, const Eigen::Ref<const Eigen::MatrixXd>& wavelet_column,
                              double reference_max, double eps, SparseBlockColumns& out,
                              ThresholdStats* stats = nullptr);
// Transforms and thresholds every block column of Xi (3|D| x 3c, untransformed, domain rows).
SparseBlockColumns threshold_columns(const SurfaceWaveletTransform& W, const Eigen::Ref<const Eigen::MatrixXd>& Xi,
                                     double eps, ThresholdStats* stats = nullptr);
// Ξ^ = W^-1 (thresholded Ξ~): dense 3|D| x 3c in the physical domain.
Eigen::MatrixXd reconstruct(const SurfaceWaveletTransform& W, const SparseBlockColumns& S);

// Error measures against the dense Ξ_DD (same shape as Ξ^, 3|D| x 3c).
double rms_error(const Eigen::Ref<const Eigen::MatrixXd>& Xi,
                 const Eigen::Ref<const Eigen::MatrixXd>& Xi_hat);  // eq. 70
double max_error(const Eigen::Ref<const Eigen::MatrixXd>& Xi,
                 const Eigen::Ref<const Eigen::MatrixXd>& Xi_hat);  // eq. 71
// Dense blocks / kept blocks: |D|^2 / nnz when all |D| columns are stored (eq. 72).
double compression(const SparseBlockColumns& S);

// Quantized storage (paper §4.6): each column's kept entries as signed integers of `bits` (8 or
// 16) with a per-column scale: value = q * scale[j] / qmax, qmax = 2^(bits-1) - 1, scale[j] =
// max |entry| of the column, so |value - dequantized| <= scale[j] / (2 qmax).
struct QuantizedBlockColumns {
  int bits = 16;
  std::int64_t block_rows = 0;
  std::vector<std::int64_t> col_ptr{0};
  std::vector<std::int32_t> row;
  std::vector<std::int16_t> values;  // 9 nnz, same layout as SparseBlockColumns::blocks; |q| <= qmax
  std::vector<float> scale;          // per column

  std::int64_t block_cols() const { return static_cast<std::int64_t>(col_ptr.size()) - 1; }
  std::int64_t nnz() const { return col_ptr.back(); }
  int qmax() const { return (1 << (bits - 1)) - 1; }
};
QuantizedBlockColumns quantize(const SparseBlockColumns& S, int bits);  // throws UsageError unless bits is 8 or 16
SparseBlockColumns dequantize(const QuantizedBlockColumns& Q);

// The errors of a reconstruction (eq. 70-71), e.g. to report what quantization adds:
// error_of(Xi, reconstruct(W, dequantize(quantize(S, 8)))) vs error_of(Xi, reconstruct(W, S)).
struct ReconstructionError {
  double rms = 0, max = 0;
};
ReconstructionError error_of(const Eigen::Ref<const Eigen::MatrixXd>& Xi,
                             const Eigen::Ref<const Eigen::MatrixXd>& Xi_hat);

}  // namespace gf
