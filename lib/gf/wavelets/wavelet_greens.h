// Wavelet Green's functions of a whole model: the block-diagonal transform W = blockdiag(W_free,
// W_fixed) of GF columns whose rows are in domain order (free vertices, then fixed vertices; see
// formats/gf-greens.md), block thresholding of every column per domain, the error, compression
// and size figures of a thresholded GF against the dense one, and a sweep over ε and schemes
// (docs/algorithms.md §6-7, §8 step 3; paper §4, eq. 28-33, 70-72, Fig. 14-15).
//
// Rows are transformed, columns are not: Ξ~ = W Ξ (each GF column is one block vector per
// domain). The body-force sensitivity is transformed the same way: B~ = W B.
//
// "Free-free block": Ξ_ΛpΛp, the free rows of the columns that belong to free vertices (the block
// the paper compresses and reports, eq. 70-72 with D = Λp). "Fixed rows": the fixed rows of the same
// columns (support tractions, Ξ_ΛuΛp), reported separately with the fixed domain's own measures.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gf/mesh/multires_mesh.h"
#include "gf/mesh/support.h"
#include "gf/wavelets/surface_wavelets.h"
#include "gf/wavelets/wavelet_threshold.h"

namespace gf {

// W = blockdiag(W_free, W_fixed) on block vectors in domain order (3 n rows: 3 n_free free rows
// first). Both domains must be non-empty (a Support guarantees it).
class DomainWavelets {
 public:
  DomainWavelets(const MultiresMesh& mesh, const Support& support, WaveletScheme scheme,
                 LiftingIntegrals integrals = LiftingIntegrals::refinable);

  WaveletScheme scheme() const { return free_.scheme(); }
  LiftingIntegrals integrals() const { return free_.integrals(); }
  int levels() const { return free_.levels(); }
  const SurfaceWaveletTransform& free() const { return free_; }
  const SurfaceWaveletTransform& fixed() const { return fixed_; }
  std::int64_t num_free() const { return free_.size(); }
  std::int64_t num_fixed() const { return fixed_.size(); }
  std::int64_t rows() const { return 3 * (num_free() + num_fixed()); }

  // In place on X (3 n x k, rows in domain order). Throws gf::Error on a row mismatch.
  void forward(Eigen::Ref<Eigen::MatrixXd> X) const;
  void inverse(Eigen::Ref<Eigen::MatrixXd> X) const;

 private:
  SurfaceWaveletTransform free_, fixed_;
};

// max_i ||ξ_ij||_F per block column j (3 GF columns) over the free rows (column 0) and the fixed
// rows (column 1) of the UNtransformed Ξ (3 n x 3 c, domain order): the reference maxima of §7.
Eigen::MatrixXd domain_reference_maxima(const Eigen::Ref<const Eigen::MatrixXd>& xi, std::int64_t num_free);

// Kept blocks of a thresholded GF, one sparse matrix per domain (block rows local to the domain,
// i.e. free row block r is domain row r, fixed row block r is domain row num_free + r).
struct SparseGreens {
  WaveletScheme scheme = WaveletScheme::lifted_linear;
  Selection selection = Selection::paper;
  // paper: ε of eq. 31-33; budget: the weighted cut t the budget found (coefficient_selection.h),
  // dimensionless like ε (a finest-level detail has a synthesis norm near 1).
  double epsilon = 0;
  double rms_target = 0;  // budget: the free-free RMS target R of eq. 70 (0 for paper)
  SparseBlockColumns free, fixed;
  ThresholdStats free_stats, fixed_stats;  // kept / examined per level, over all block columns
};

// Thresholds every block column of Ξ~ = W Ξ (3 n x 3 c, domain order) per domain with §7's rule:
// level-0 blocks always kept, others when ||ξ~_ij||_F >= 2^(l-L) ε · reference_max(j, domain).
// `reference_max`: c x 2 from domain_reference_maxima() of the untransformed Ξ. Throws UsageError for
// ε < 0 or not finite.
SparseGreens threshold_greens(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wavelet_xi,
                              const Eigen::Ref<const Eigen::MatrixXd>& reference_max, double epsilon);

// One sparse matrix over all rows in domain order (fixed rows shifted by free.block_rows), and back.
SparseBlockColumns merge_domains(const SparseBlockColumns& free, const SparseBlockColumns& fixed);
void split_domains(const SparseBlockColumns& all, std::int64_t num_free, SparseBlockColumns& free,
                   SparseBlockColumns& fixed);

// Quantized storage per domain (per column and domain scale), paper §4.6.
struct QuantizedGreens {
  QuantizedBlockColumns free, fixed;
};
QuantizedGreens quantize_greens(const SparseGreens& S, int bits);   // throws UsageError unless 8 or 16
void dequantize_greens(const QuantizedGreens& Q, SparseGreens& S);  // fills S.free, S.fixed

// Figures of one block (free-free or fixed rows) of a thresholded GF.
struct BlockFigures {
  double rms_error = 0;  // eq. 70 (0 when no dense GF was given)
  double max_error = 0;  // eq. 71
  std::int64_t kept_blocks = 0;
  std::int64_t dense_blocks = 0;  // |D| x (free columns)
  double compression() const;     // dense / kept (eq. 72); inf when nothing is kept, NaN for an empty block
  std::vector<std::int64_t> kept_per_level, total_per_level;  // level of the row vertex, l = 0..L
};
struct GreensFigures {
  BlockFigures free_free, fixed_rows;
  bool has_errors = false;  // errors computed against a dense GF
};

// Eq. 70-71 summed one block column at a time: add(x, x_hat) for each column of a block (the exact
// and the reconstructed 3|D| x 3 column), then rms() and max(). Each column's sums are formed on their
// own and then added to the totals, in the order of rms_error / max_error (wavelet_threshold.h) on
// the whole matrix, so the results are the same bits. A part of the columns (one MPI rank's) can
// record its columns' terms, and a later part's terms, added in column order, continue the sums
// as if the columns had been added here (StreamedSparseModel::absorb).
class ColumnErrorSums {
 public:
  struct Term {
    double num = 0;    // ||x - x_hat||_F^2
    double den = 0;    // ||x||_F^2
    double worst = 0;  // max_i ||x_i - x_hat_i||_F / max_i ||x_i||_F (inf for an error on a zero column)
  };
  // Returns the column's squared error ||x - x_hat||_F^2. Throws gf::Error on a shape mismatch.
  double add(const Eigen::Ref<const Eigen::MatrixXd>& x, const Eigen::Ref<const Eigen::MatrixXd>& x_hat);
  void add(const Term& term);            // one column's terms, as add(x, x_hat) forms them
  double rms() const;                    // eq. 70: 0 / 0 is 0, e / 0 is inf
  double max() const { return worst_; }  // eq. 71: inf when a column with no response has an error

  void record_terms() { recording_ = true; }  // from now on, every column's terms are kept (terms())
  const std::vector<Term>& terms() const { return terms_; }

 private:
  double num_ = 0, den_ = 0, worst_ = 0;
  bool recording_ = false;
  std::vector<Term> terms_;
};

// Which block columns belong to free vertices (from the columns' vertices and the support).
std::vector<bool> free_columns(const std::vector<std::int32_t>& column_vertices, const Support& support);
// Counts only (no errors).
GreensFigures count_figures(const DomainWavelets& W, const SparseGreens& S, const std::vector<bool>& free_column);
// Counts and errors against the dense Ξ (3 n x 3 c, domain order, untransformed). Reconstructs one
// block column at a time (W^-1 of the kept blocks), so memory stays at one column; the result equals
// rms_error / max_error (wavelet_threshold.h) of reconstruct() on the same blocks, to the last bit.
GreensFigures compare_with_dense(const DomainWavelets& W, const SparseGreens& S,
                                 const Eigen::Ref<const Eigen::MatrixXd>& xi, const std::vector<bool>& free_column);

// One row of the sweep of Fig. 14-15 and of the selections (sweep_selections, coefficient_selection.h).
struct SweepRow {
  WaveletScheme scheme;
  double epsilon;  // paper: ε; budget: the cut t found for rms_target
  GreensFigures figures;
  std::int64_t stored_bytes_float32 = 0;  // kept blocks as float32 plus int32 rows and int64 column pointers
  Selection selection = Selection::paper;
  double rms_target = 0;  // budget: R; paper: the R its ε was matched to (0: one of the swept ε)
};

}  // namespace gf
