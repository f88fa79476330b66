#include "gf/models/compressed_models.h"

#include <cmath>
#include <utility>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/wavelets/coefficient_selection.h"
#include "gf/wavelets/near_field.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf {

formats::WaveletGreensFile wavelet_transform_model(formats::GreensFile dense, const WaveletModelOptions& options) {
  if (!dense.mesh.support) throw Error("a wavelet GF file needs the mesh's support");
  formats::WaveletGreensFile w;
  w.scheme = options.scheme;
  w.integrals = LiftingIntegrals::refinable;
  const DomainWavelets W(dense.mesh.mesh, *dense.mesh.support, options.scheme, w.integrals);
  // §7 thresholds against the largest physical response of each column: taken before W acts.
  w.reference_max = domain_reference_maxima(dense.xi, dense.num_free);
  if (dense.xi.size() > 0) W.forward(dense.xi);
  if (dense.body_force.size() > 0) W.forward(dense.body_force);
  if (dense.responses.size() > 0) W.forward(dense.responses);
  dense.float32 = options.float32;
  w.greens = std::move(dense);
  return w;
}

namespace {
void check_sparse_options(const SparseModelOptions& options) {
  const int bits = options.quantize_bits;
  if (bits != 0 && bits != 8 && bits != 16) throw UsageError(fmt::format("--quantize must be 8 or 16, not {}", bits));
  if (options.near_field_rings < 0)
    throw UsageError(fmt::format("--near-field must be >= 0 rings, not {}", options.near_field_rings));
}
}  // namespace

formats::SparseGreensFile threshold_wavelet_model(const formats::WaveletGreensFile& wavelet,
                                                  const SparseModelOptions& options) {
  const int bits = options.quantize_bits;
  check_sparse_options(options);
  formats::SparseGreensFile s;
  s.scheme = wavelet.scheme;
  s.integrals = wavelet.integrals;
  const DomainWavelets W = formats::domain_wavelets(wavelet);
  s.sparse = options.selection == Selection::budget
                 ? select_budget(W, wavelet.greens.xi, wavelet.reference_max,
                                 free_columns(wavelet.greens.column_vertices, *wavelet.greens.mesh.support),
                                 BudgetOptions{.rms_target = options.rms_target})
                 : threshold_greens(W, wavelet.greens.xi, wavelet.reference_max, options.epsilon);
  const std::int64_t near_blocks = keep_near_field(W, wavelet.greens.xi, wavelet.greens.mesh.mesh,
                                                   wavelet.greens.column_vertices, options.near_field_rings, s.sparse);
  s.quantize_bits = bits;
  if (bits) {
    s.quantized = quantize_greens(s.sparse, bits);
    // The simulator runs on what the file holds: the dequantized values, not the float32 blocks.
    dequantize_greens(s.quantized, s.sparse);
  }
  const std::vector<bool> free_column = free_columns(wavelet.greens.column_vertices, *wavelet.greens.mesh.support);
  s.error_model = threshold_error_model(W, wavelet.greens.xi, s.sparse, free_column);
  s.error_model.near_field_rings = options.near_field_rings;
  s.error_model.near_field_blocks = near_blocks;
  s.greens = wavelet.greens;
  s.greens.xi.resize(0, 0);
  s.greens.responses.resize(0, 0);
  s.greens.float32 = false;
  s.counts = count_figures(W, s.sparse, free_column);
  return s;
}

namespace {
void append_columns(SparseBlockColumns& to, const SparseBlockColumns& from) {
  const std::int64_t base = to.nnz();
  for (std::int64_t j = 1; j <= from.block_cols(); ++j) to.col_ptr.push_back(base + from.col_ptr[j]);
  to.row.insert(to.row.end(), from.row.begin(), from.row.end());
  to.blocks.insert(to.blocks.end(), from.blocks.begin(), from.blocks.end());
}
void append_columns(QuantizedBlockColumns& to, const QuantizedBlockColumns& from) {
  to.bits = from.bits;
  to.block_rows = from.block_rows;
  const std::int64_t base = to.nnz();
  for (std::int64_t j = 1; j <= from.block_cols(); ++j) to.col_ptr.push_back(base + from.col_ptr[j]);
  to.row.insert(to.row.end(), from.row.begin(), from.row.end());
  to.values.insert(to.values.end(), from.values.begin(), from.values.end());
  to.scale.insert(to.scale.end(), from.scale.begin(), from.scale.end());
}
void add_stats(ThresholdStats& to, const ThresholdStats& from) {
  for (std::size_t l = 0; l < to.kept.size() && l < from.kept.size(); ++l) {
    to.kept[l] += from.kept[l];
    to.total[l] += from.total[l];
  }
}
// Block columns [first, first + count) of S, with zero statistics.
SparseBlockColumns column_range(const SparseBlockColumns& S, std::int64_t first, std::int64_t count) {
  SparseBlockColumns out;
  out.block_rows = S.block_rows;
  const std::int64_t k0 = S.col_ptr[first], k1 = S.col_ptr[first + count];
  for (std::int64_t j = first + 1; j <= first + count; ++j) out.col_ptr.push_back(S.col_ptr[j] - k0);
  out.row.assign(S.row.begin() + k0, S.row.begin() + k1);
  out.blocks.assign(S.blocks.begin() + 9 * k0, S.blocks.begin() + 9 * k1);
  return out;
}
}  // namespace

StreamedSparseModel::StreamedSparseModel(const MultiresMesh& mesh, const Support& support,
                                         std::vector<std::int32_t> column_vertices, const StreamedModelOptions& options,
                                         ColumnRange range)
    : mesh_(mesh),
      column_vertices_(std::move(column_vertices)),
      free_column_(free_columns(column_vertices_, support)),
      options_(options),
      W_(mesh, support, options.scheme, LiftingIntegrals::refinable) {
  check_sparse_options(options.sparse);
  if (options.sparse.selection == Selection::budget)
    check_rms_target(options.sparse.rms_target);
  else if (!(options.sparse.epsilon >= 0) || !std::isfinite(options.sparse.epsilon))
    throw UsageError(fmt::format("--epsilon must be a finite number >= 0, not {}", options.sparse.epsilon));
  const auto c = static_cast<Eigen::Index>(column_vertices_.size());
  if (range.first < 0 || range.first > c || range.first + std::max<Eigen::Index>(range.count, 0) > c)
    throw Error(fmt::format("streamed model: block columns [{}, {}) of {}", range.first,
                            range.first + std::max<Eigen::Index>(range.count, 0), c));
  first_ = added_ = range.first;
  end_ = range.count < 0 ? c : range.first + range.count;
  if ((first_ > 0 || end_ < c) && options.sparse.selection == Selection::budget)
    throw UsageError(
        "the budget selection needs every column at once (its cut is global): a part of the columns can only be "
        "thresholded by the paper's rule (--epsilon)");
  if (first_ > 0 || end_ < c) error_sums_.record_terms();
  reference_max_.resize(c, 2);
  column_error_.resize(c);
  S_.scheme = W_.scheme();
  S_.selection = options.sparse.selection;
  S_.epsilon = options.sparse.epsilon;
  S_.free.block_rows = W_.num_free();
  S_.fixed.block_rows = W_.num_fixed();
  S_.free_stats.resize(W_.levels());
  S_.fixed_stats.resize(W_.levels());
  if (options.sparse.selection == Selection::budget)
    scratch_ = std::make_unique<ScratchBlockColumns>(options.scratch_directory, W_.rows(), c, options.read_batch);
}

StreamedSparseModel::~StreamedSparseModel() = default;

void StreamedSparseModel::add(Eigen::Index first, Eigen::MatrixXd& columns) {
  if (first != added_ || columns.rows() != W_.rows() || columns.cols() % 3 != 0 || first + columns.cols() / 3 > end_)
    throw Error(fmt::format(
        "streamed model: a {} x {} batch at block column {}, expected {} rows from column {} to at most column {}",
        columns.rows(), columns.cols(), first, W_.rows(), added_, end_));
  const Eigen::Index k = columns.cols() / 3;
  // §7's references are the largest physical responses: taken before W acts (wavelet_transform_model).
  reference_max_.middleRows(first, k) = domain_reference_maxima(columns, W_.num_free());
  W_.forward(columns);
  added_ += k;
  if (scratch_) {
    scratch_->append(columns);
    return;
  }
  SparseGreens batch = threshold_greens(W_, columns, reference_max_.middleRows(first, k), options_.sparse.epsilon);
  add_stats(S_.free_stats, batch.free_stats);  // the selection's kept and examined blocks
  add_stats(S_.fixed_stats, batch.fixed_stats);
  finish_batch(first, columns, std::move(batch));
}

void StreamedSparseModel::finish_batch(Eigen::Index first, const Eigen::Ref<const Eigen::MatrixXd>& wxi,
                                       SparseGreens batch) {
  // threshold_wavelet_model's steps after the selection, on this batch's columns.
  const Eigen::Index k = wxi.cols() / 3;
  const auto begin = static_cast<std::ptrdiff_t>(first);
  const std::vector<std::int32_t> vertices(column_vertices_.begin() + begin, column_vertices_.begin() + begin + k);
  const std::vector<bool> free_column(free_column_.begin() + begin, free_column_.begin() + begin + k);
  batch.free_stats.resize(W_.levels());  // what the near field adds (the selection's counts are S_'s already)
  near_field_blocks_ += keep_near_field(W_, wxi, mesh_, vertices, options_.sparse.near_field_rings, batch);
  add_stats(S_.free_stats, batch.free_stats);
  if (const int bits = options_.sparse.quantize_bits) {
    const QuantizedGreens q = quantize_greens(batch, bits);
    dequantize_greens(q, batch);
    append_columns(Q_.free, q.free);
    append_columns(Q_.fixed, q.fixed);
  }
  if (options_.error_model)
    add_threshold_errors(W_, wxi, batch, free_column, error_sums_, column_error_.segment(first, k));
  append_columns(S_.free, batch.free);
  append_columns(S_.fixed, batch.fixed);
}

StreamedModelPart StreamedSparseModel::take_part() {
  if (added_ != end_)
    throw Error(fmt::format("streamed model: the part of block columns [{}, {}) has {} of them", first_, end_,
                            added_ - first_));
  StreamedModelPart p;
  p.first = first_;
  p.count = end_ - first_;
  p.sparse = std::move(S_);
  p.quantized = std::move(Q_);
  p.error_terms = error_sums_.terms();
  p.column_error = column_error_.segment(first_, p.count);
  p.near_field_blocks = near_field_blocks_;
  S_ = SparseGreens{};
  Q_ = QuantizedGreens{};
  error_sums_ = ColumnErrorSums{};
  near_field_blocks_ = 0;
  return p;
}

void StreamedSparseModel::absorb(StreamedModelPart part) {
  const Eigen::Index c = reference_max_.rows();
  if (part.first != added_ || part.count < 0 || part.first + part.count > c ||
      part.sparse.free.block_cols() != part.count || part.column_error.size() != part.count)
    throw Error(fmt::format("streamed model: a part of {} block columns at column {}, expected one at column {} of {}",
                            part.count, part.first, added_, c));
  if (part.quantized.free.block_cols() != (options_.sparse.quantize_bits ? part.count : 0))
    throw Error(fmt::format("streamed model: the part at block column {} is not quantized as this model ({} bits)",
                            part.first, options_.sparse.quantize_bits));
  add_stats(S_.free_stats, part.sparse.free_stats);
  add_stats(S_.fixed_stats, part.sparse.fixed_stats);
  append_columns(S_.free, part.sparse.free);
  append_columns(S_.fixed, part.sparse.fixed);
  if (options_.sparse.quantize_bits) {
    append_columns(Q_.free, part.quantized.free);
    append_columns(Q_.fixed, part.quantized.fixed);
  }
  for (const ColumnErrorSums::Term& t : part.error_terms) error_sums_.add(t);
  column_error_.segment(part.first, part.count) = part.column_error;
  near_field_blocks_ += part.near_field_blocks;
  added_ += part.count;
  end_ = std::max(end_, added_);
}

formats::SparseGreensFile StreamedSparseModel::finish(formats::GreensFile greens) {
  const Eigen::Index c = reference_max_.rows();
  if (first_ != 0) throw Error(fmt::format("streamed model: the part from block column {} is not a model", first_));
  if (added_ != c) throw Error(fmt::format("streamed model: {} of {} block columns were added", added_, c));
  if (scratch_) {
    BudgetSearch search;
    const SparseGreens all = select_budget(W_, *scratch_, reference_max_, free_column_,
                                           BudgetOptions{.rms_target = options_.sparse.rms_target}, &search);
    S_.epsilon = all.epsilon;
    S_.rms_target = all.rms_target;
    S_.free_stats = all.free_stats;
    S_.fixed_stats = all.fixed_stats;
    scratch_->for_each([&](Eigen::Index j0, const Eigen::Ref<const Eigen::MatrixXd>& X) {
      const Eigen::Index k = X.cols() / 3;
      SparseGreens batch;
      batch.free = column_range(all.free, j0, k);
      batch.fixed = column_range(all.fixed, j0, k);
      finish_batch(j0, X, std::move(batch));
    });
    scratch_.reset();  // the scratch file's space goes back now
  }
  formats::SparseGreensFile s;
  s.scheme = W_.scheme();
  s.integrals = W_.integrals();
  s.quantize_bits = options_.sparse.quantize_bits;
  s.sparse = std::move(S_);
  s.quantized = std::move(Q_);
  if (options_.error_model) {
    s.error_model.column_error = column_error_;
    s.error_model.rms_error = error_sums_.rms();
    s.error_model.max_error = error_sums_.max();
  }
  s.error_model.near_field_rings = options_.sparse.near_field_rings;
  s.error_model.near_field_blocks = near_field_blocks_;
  if (greens.body_force.size() > 0) W_.forward(greens.body_force);
  greens.xi.resize(0, 0);
  greens.responses.resize(0, 0);
  greens.float32 = false;
  s.greens = std::move(greens);
  s.counts = count_figures(W_, s.sparse, free_column_);
  return s;
}

formats::GreensFile read_dense_greens(const h5::Reader& reader, const std::string& consumer) {
  const std::string kind = reader.format();
  if (kind == formats::greens_format) {
    reader.require_format(kind, formats::greens_format_version);
    return formats::read_greens_groups(reader, true, true);
  }
  if (kind != formats::wavelet_greens_format)
    throw Error(fmt::format("{}: is a '{}' file; {} needs dense Green's functions ('{}' from gf-precompute, or '{}')",
                            reader.name(), kind, consumer, formats::greens_format, formats::wavelet_greens_format));
  formats::WaveletGreensFile w = formats::read_wavelet_greens(reader, true);
  const DomainWavelets W = formats::domain_wavelets(w);
  if (w.greens.xi.size() > 0) W.inverse(w.greens.xi);
  if (w.greens.body_force.size() > 0) W.inverse(w.greens.body_force);
  if (w.greens.responses.size() > 0) W.inverse(w.greens.responses);
  return std::move(w.greens);
}

}  // namespace gf
