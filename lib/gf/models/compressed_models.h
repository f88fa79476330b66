// The single-level compressed models, computed from the file structs of formats/ (docs/algorithms.md
// §6-7; paper §4.1-4.6): what gf-wavelet and gf-threshold do between reading and writing.
//
//   gf-greens  --wavelet_transform_model-->  gf-wavelet-greens  --threshold_wavelet_model-->  gf-sparse-greens
//
// and back to dense GFs from either of the first two (read_dense_greens, for gf-hier).
// Rows are in domain order throughout (free vertices, then fixed; formats/gf-greens.md) and
// values E-scaled, as in the files.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/core/block_columns.h"
#include "gf/wavelets/surface_wavelets.h"
#include "gf/wavelets/wavelet_greens.h"
#include "gf/wavelets/wavelet_threshold.h"

namespace gf {

struct WaveletModelOptions {
  WaveletScheme scheme = WaveletScheme::lifted_linear;  // W of the rows (docs/algorithms.md §6)
  bool float32 = false;  // the file then stores the transformed columns in float32 (reconstruction to ~1e-7)
};

// Ξ~ = W Ξ, B~ = W B and the transformed responses, W = blockdiag(W_free, W_fixed) on the rows of
// `dense` (3n x 3c, 3n x 3 and 3n x k; any of them may be empty), eq. 28-29, with the reference
// maxima max_i ||ξ_ij||_F of the UNtransformed columns (c x 2, free / fixed rows) that §7's
// threshold needs. Lifting integrals: refinable. Throws gf::Error when `dense` has no support.
formats::WaveletGreensFile wavelet_transform_model(formats::GreensFile dense, const WaveletModelOptions& options);

struct SparseModelOptions {
  // paper: the per-level ε rule of eq. 31-33 at `epsilon`; budget: the RMS budget at `rms_target`
  // (gf/wavelets/coefficient_selection.h), `epsilon` unused.
  Selection selection = Selection::paper;
  double epsilon = 0;     // paper: ε >= 0 of the finest level; row level l uses 2^(l-L) ε (docs/algorithms.md §7)
  double rms_target = 0;  // budget: R in [0, 1), the free-free RMS error of eq. 70
  int quantize_bits = 0;  // 0: float32 blocks; 8 or 16: integers with a per-column scale (paper §4.6)
  // Free-row blocks kept whole within this many edge hops of each column's vertex (0: none), so that
  // the capacitance matrices of adjacent constraints stay regular (gf/wavelets/near_field.h).
  int near_field_rings = 4;
};

// The coefficient selection of every column of Ξ~ per domain (threshold_greens, eq. 31-33; or the
// budget, select_budget, which reconstructs the free-free block to check its RMS), the near field
// (keep_near_field) and, with quantize_bits 8 or 16, the quantized kept blocks (the file's `sparse`
// then holds their dequantized values); with the kept / dense block counts of the free columns
// (eq. 72) and the error model of what is stored (threshold_error_model, on the dequantized
// blocks). The result has no xi and no responses; its body force stays B~ = W B, in float64.
// Throws gf::UsageError for quantize_bits not 0, 8 or 16, for ε < 0 or not finite, for R outside
// [0, 1) and for near_field_rings < 0.
formats::SparseGreensFile threshold_wavelet_model(const formats::WaveletGreensFile& wavelet,
                                                  const SparseModelOptions& options);

// threshold_wavelet_model(wavelet_transform_model(dense)) fed one batch of GF columns at a time, so
// that the dense GFs never exist whole (gf-precompute --epsilon / --rms-target, the streamed
// compression):
//   - the paper's rule is per column: each batch is transformed, thresholded, given its near field,
//     quantized and measured as it comes, and then dropped;
//   - the budget needs every column at once (its cut is global): each batch is transformed and put in
//     a scratch file (float64, gf/core/block_columns.h, in `scratch_directory`) and finish() runs the
//     selection over that file, a batch per read.
// The result equals the pipeline's (gf-precompute | gf-wavelet | gf-threshold, float64 files) bit
// for bit: every column sees the same operations in the same order.
struct StreamedModelOptions {
  WaveletScheme scheme = WaveletScheme::lifted_linear;
  SparseModelOptions sparse;
  std::string scratch_directory = ".";  // budget only; the scratch file is unlinked as soon as it is made
  Eigen::Index read_batch = 256;        // block columns per read of the scratch file
  // The measured thresholding error of every column (/threshold_error); off for the levels of a
  // hierarchy, whose file holds none (gf-hier).
  bool error_model = true;
};

// What one part of a model holds once its columns are added (StreamedSparseModel::take_part): its
// block columns' kept blocks, their counts, their error terms and their near field. Parts of
// consecutive column ranges, absorbed in column order into the model of the first range, make the
// whole model, bit for bit (the MPI runs of gf-precompute: one part per rank).
struct StreamedModelPart {
  Eigen::Index first = 0, count = 0;               // block columns [first, first + count) of the file's
  SparseGreens sparse;                             // their kept blocks; free_stats / fixed_stats over them
  QuantizedGreens quantized;                       // with quantize_bits 8 or 16
  std::vector<ColumnErrorSums::Term> error_terms;  // the free columns', in column order
  Eigen::VectorXd column_error;                    // count: every column's own error
  std::int64_t near_field_blocks = 0;
};

// A range of the file's block columns: [first, first + count); count < 0 means all from first on.
struct ColumnRange {
  Eigen::Index first = 0, count = -1;
};

class StreamedSparseModel {
 public:
  // `column_vertices`: the vertex of each GF block column (all of them, in file order); `range`: the
  // columns this model is given by add() (all of them for a model that finish() writes; a part
  // otherwise, whose take_part() goes to the first range's model). Throws gf::UsageError for bad
  // options (as threshold_wavelet_model) or a part of a budget model (the budget's cut is global),
  // gf::Error for a range outside the columns or a scratch file the directory cannot hold.
  StreamedSparseModel(const MultiresMesh& mesh, const Support& support, std::vector<std::int32_t> column_vertices,
                      const StreamedModelOptions& options, ColumnRange range = {});
  ~StreamedSparseModel();
  StreamedSparseModel(const StreamedSparseModel&) = delete;
  StreamedSparseModel& operator=(const StreamedSparseModel&) = delete;

  // The next block columns [first, first + k) of Ξ (3n x 3k, rows in DOMAIN order, untransformed,
  // E-scaled), in ascending order within the range; `columns` is transformed in place (W Ξ) and may
  // be reused. Throws gf::Error for columns out of order, outside the range or of the wrong shape.
  void add(Eigen::Index first, Eigen::MatrixXd& columns);
  Eigen::Index added() const { return added_; }  // the next column add() expects

  // A part's columns once its whole range was added; the model is empty afterwards. Throws gf::Error
  // before that.
  StreamedModelPart take_part();
  // The next part's columns, as if they had been added here: `part.first` must be added(). Throws
  // gf::Error for a part out of order, beyond the columns or of another quantization.
  void absorb(StreamedModelPart part);

  // The file's content once every column was added (or absorbed): `greens` is the model without xi
  // (rows in domain order, make_greens_file's; its body force is transformed here, its responses
  // dropped). Throws gf::Error for a model of a part, or with columns missing.
  formats::SparseGreensFile finish(formats::GreensFile greens);

 private:
  void finish_batch(Eigen::Index first, const Eigen::Ref<const Eigen::MatrixXd>& wavelet_columns, SparseGreens batch);

  MultiresMesh mesh_;  // a copy: the caller moves its own into the file before finish()
  std::vector<std::int32_t> column_vertices_;
  std::vector<bool> free_column_;
  StreamedModelOptions options_;
  DomainWavelets W_;
  Eigen::MatrixXd reference_max_;     // c x 2
  Eigen::Index first_ = 0, end_ = 0;  // the range add() fills
  Eigen::Index added_ = 0;
  std::unique_ptr<ScratchBlockColumns> scratch_;  // budget only
  SparseGreens S_;
  QuantizedGreens Q_;
  ColumnErrorSums error_sums_;
  Eigen::VectorXd column_error_;
  std::int64_t near_field_blocks_ = 0;
};

// The dense GFs of an open gf-greens file, or of a gf-wavelet-greens file transformed back
// (Ξ = W^-1 Ξ~, B = W^-1 B~, responses likewise), columns read. Throws gf::Error for any other
// kind, naming the file and `consumer` (the tool that needs dense GFs), or for a damaged file.
formats::GreensFile read_dense_greens(const h5::Reader& reader, const std::string& consumer);

}  // namespace gf
