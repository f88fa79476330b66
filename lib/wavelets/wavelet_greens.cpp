#include "gf/wavelets/wavelet_greens.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

DomainWavelets::DomainWavelets(const MultiresMesh& mesh, const Support& support, WaveletScheme scheme,
                               LiftingIntegrals integrals)
    : free_(mesh, support.free_domain(), scheme, integrals), fixed_(mesh, support.fixed_domain(), scheme, integrals) {}

namespace {
void require_rows(const DomainWavelets& W, Eigen::Index rows) {
  if (rows != W.rows())
    throw Error(
        fmt::format("wavelet transform: {} rows, but the domains have {} vertices (3 rows each)", rows, W.rows() / 3));
}
}  // namespace

void DomainWavelets::forward(Eigen::Ref<Eigen::MatrixXd> X) const {
  require_rows(*this, X.rows());
  free_.forward(X.topRows(3 * num_free()));
  fixed_.forward(X.bottomRows(3 * num_fixed()));
}

void DomainWavelets::inverse(Eigen::Ref<Eigen::MatrixXd> X) const {
  require_rows(*this, X.rows());
  free_.inverse(X.topRows(3 * num_free()));
  fixed_.inverse(X.bottomRows(3 * num_fixed()));
}

Eigen::MatrixXd domain_reference_maxima(const Eigen::Ref<const Eigen::MatrixXd>& xi, std::int64_t num_free) {
  if (xi.rows() % 3 != 0 || xi.cols() % 3 != 0 || num_free < 0 || 3 * num_free > xi.rows())
    throw Error(fmt::format("reference maxima: a {} x {} matrix with {} free vertices is not a GF in domain order",
                            xi.rows(), xi.cols(), num_free));
  const Eigen::Index c = xi.cols() / 3, nf = 3 * num_free, nx = xi.rows() - nf;
  Eigen::MatrixXd m(c, 2);
  for (Eigen::Index j = 0; j < c; ++j) {
    m(j, 0) = nf ? block_norm_max(xi.block(0, 3 * j, nf, 3)) : 0.0;
    m(j, 1) = nx ? block_norm_max(xi.block(nf, 3 * j, nx, 3)) : 0.0;
  }
  return m;
}

SparseGreens threshold_greens(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wxi,
                              const Eigen::Ref<const Eigen::MatrixXd>& reference_max, double epsilon) {
  if (!(epsilon >= 0) || !std::isfinite(epsilon))
    throw UsageError(fmt::format("--epsilon must be a finite number >= 0, not {}", epsilon));
  require_rows(W, wxi.rows());
  const Eigen::Index c = wxi.cols() / 3;
  if (wxi.cols() % 3 != 0 || reference_max.rows() != c || reference_max.cols() != 2)
    throw Error(fmt::format("threshold: {} GF columns with {} x {} reference maxima", wxi.cols(), reference_max.rows(),
                            reference_max.cols()));
  SparseGreens S;
  S.scheme = W.scheme();
  S.epsilon = epsilon;
  S.free.block_rows = W.num_free();
  S.fixed.block_rows = W.num_fixed();
  S.free_stats.resize(W.levels());
  S.fixed_stats.resize(W.levels());
  const Eigen::Index nf = 3 * W.num_free(), nx = 3 * W.num_fixed();
  for (Eigen::Index j = 0; j < c; ++j) {
    threshold_append(W.free(), wxi.block(0, 3 * j, nf, 3), reference_max(j, 0), epsilon, S.free, &S.free_stats);
    threshold_append(W.fixed(), wxi.block(nf, 3 * j, nx, 3), reference_max(j, 1), epsilon, S.fixed, &S.fixed_stats);
  }
  return S;
}

namespace {
template <class T>
void merge_values(const std::vector<T>& a, const std::vector<T>& b, const std::vector<std::int64_t>& pa,
                  const std::vector<std::int64_t>& pb, std::vector<T>& out) {
  out.clear();
  out.reserve(a.size() + b.size());
  for (std::size_t j = 0; j + 1 < pa.size(); ++j) {
    out.insert(out.end(), a.begin() + 9 * pa[j], a.begin() + 9 * pa[j + 1]);
    out.insert(out.end(), b.begin() + 9 * pb[j], b.begin() + 9 * pb[j + 1]);
  }
}
}  // namespace

SparseBlockColumns merge_domains(const SparseBlockColumns& free, const SparseBlockColumns& fixed) {
  if (free.block_cols() != fixed.block_cols())
    throw Error(fmt::format("merge: {} free and {} fixed block columns", free.block_cols(), fixed.block_cols()));
  SparseBlockColumns all;
  all.block_rows = free.block_rows + fixed.block_rows;
  all.col_ptr.assign(1, 0);
  all.row.reserve(free.row.size() + fixed.row.size());
  for (std::int64_t j = 0; j < free.block_cols(); ++j) {
    for (std::int64_t k = free.col_ptr[j]; k < free.col_ptr[j + 1]; ++k) all.row.push_back(free.row[k]);
    for (std::int64_t k = fixed.col_ptr[j]; k < fixed.col_ptr[j + 1]; ++k)
      all.row.push_back(static_cast<std::int32_t>(fixed.row[k] + free.block_rows));
    all.col_ptr.push_back(static_cast<std::int64_t>(all.row.size()));
  }
  merge_values(free.blocks, fixed.blocks, free.col_ptr, fixed.col_ptr, all.blocks);
  return all;
}

void split_domains(const SparseBlockColumns& all, std::int64_t num_free, SparseBlockColumns& free,
                   SparseBlockColumns& fixed) {
  free = SparseBlockColumns{};
  fixed = SparseBlockColumns{};
  free.block_rows = num_free;
  fixed.block_rows = all.block_rows - num_free;
  for (std::int64_t j = 0; j < all.block_cols(); ++j) {
    for (std::int64_t k = all.col_ptr[j]; k < all.col_ptr[j + 1]; ++k) {
      const bool is_free = all.row[k] < num_free;
      SparseBlockColumns& d = is_free ? free : fixed;
      d.row.push_back(static_cast<std::int32_t>(is_free ? all.row[k] : all.row[k] - num_free));
      d.blocks.insert(d.blocks.end(), all.blocks.begin() + 9 * k, all.blocks.begin() + 9 * (k + 1));
    }
    free.col_ptr.push_back(static_cast<std::int64_t>(free.row.size()));
    fixed.col_ptr.push_back(static_cast<std::int64_t>(fixed.row.size()));
  }
}

QuantizedGreens quantize_greens(const SparseGreens& S, int bits) {
  return QuantizedGreens{quantize(S.free, bits), quantize(S.fixed, bits)};
}

void dequantize_greens(const QuantizedGreens& Q, SparseGreens& S) {
  S.free = dequantize(Q.free);
  S.fixed = dequantize(Q.fixed);
}

double BlockFigures::compression() const {
  if (dense_blocks == 0) return std::numeric_limits<double>::quiet_NaN();  // no such block
  return kept_blocks ? static_cast<double>(dense_blocks) / static_cast<double>(kept_blocks)
                     : std::numeric_limits<double>::infinity();
}

std::vector<bool> free_columns(const std::vector<std::int32_t>& column_vertices, const Support& support) {
  std::vector<bool> f(column_vertices.size());
  for (std::size_t j = 0; j < f.size(); ++j) f[j] = support.fixed.at(static_cast<std::size_t>(column_vertices[j])) == 0;
  return f;
}

namespace {
void check_columns(const SparseGreens& S, const std::vector<bool>& free_column) {
  if (S.free.block_cols() != static_cast<std::int64_t>(free_column.size()) ||
      S.fixed.block_cols() != S.free.block_cols())
    throw Error(fmt::format("figures: {} / {} sparse block columns for {} GF block columns", S.free.block_cols(),
                            S.fixed.block_cols(), free_column.size()));
}

void count_block(const SurfaceWaveletTransform& W, const SparseBlockColumns& S, const std::vector<bool>& free_column,
                 BlockFigures& f) {
  if (S.block_rows != W.size())
    throw Error(fmt::format("figures: {} sparse block rows for a domain of {} vertices", S.block_rows, W.size()));
  const int L = W.levels();
  f.kept_per_level.assign(static_cast<std::size_t>(L) + 1, 0);
  f.total_per_level.assign(static_cast<std::size_t>(L) + 1, 0);
  std::int64_t columns = 0;
  for (std::int64_t j = 0; j < S.block_cols(); ++j) {
    if (!free_column[static_cast<std::size_t>(j)]) continue;
    ++columns;
    for (std::int64_t k = S.col_ptr[j]; k < S.col_ptr[j + 1]; ++k)
      ++f.kept_per_level[static_cast<std::size_t>(W.level(S.row[k]))];
  }
  f.kept_blocks = 0;
  for (int l = 0; l <= L; ++l) {
    f.total_per_level[l] = W.new_at_level(l) * columns;
    f.kept_blocks += f.kept_per_level[l];
  }
  f.dense_blocks = W.size() * columns;
}

// Errors of one domain's rows (eq. 70-71), accumulated in the order of rms_error / max_error on
// the dense submatrix of the free columns, so both give the same bits.
void block_errors(const SurfaceWaveletTransform& W, const SparseBlockColumns& S,
                  const Eigen::Ref<const Eigen::MatrixXd>& xi_rows, const std::vector<bool>& free_column,
                  BlockFigures& f) {
  ColumnErrorSums sums;
  Eigen::MatrixXd col;
  for (std::int64_t j = 0; j < S.block_cols(); ++j) {
    if (!free_column[static_cast<std::size_t>(j)]) continue;
    col = S.column_dense(j);
    W.inverse(col);
    sums.add(xi_rows.middleCols<3>(3 * j), col);
  }
  f.rms_error = sums.rms();
  f.max_error = sums.max();
}
}  // namespace

double ColumnErrorSums::add(const Eigen::Ref<const Eigen::MatrixXd>& x,
                            const Eigen::Ref<const Eigen::MatrixXd>& x_hat) {
  if (x.rows() != x_hat.rows() || x.cols() != 3 || x_hat.cols() != 3 || x.rows() % 3 != 0)
    throw Error(fmt::format("column errors: a {} x {} column against a {} x {} one", x.rows(), x.cols(), x_hat.rows(),
                            x_hat.cols()));
  Term t;
  for (Eigen::Index c = 0; c < 3; ++c)
    for (Eigen::Index r = 0; r < x.rows(); ++r) {
      const double a = x(r, c), d = a - x_hat(r, c);
      t.den += a * a;
      t.num += d * d;
    }
  double bn = 0, bd = 0;
  for (Eigen::Index i = 0; i < x.rows(); i += 3) {
    bd = std::max(bd, x.block<3, 3>(i, 0).norm());
    bn = std::max(bn, (x.block<3, 3>(i, 0) - x_hat.block<3, 3>(i, 0)).norm());
  }
  t.worst = bd == 0 ? (bn > 0 ? std::numeric_limits<double>::infinity() : 0.0) : bn / bd;
  add(t);
  return t.num;
}

void ColumnErrorSums::add(const Term& t) {
  num_ += t.num;
  den_ += t.den;
  worst_ = std::max(worst_, t.worst);
  if (recording_) terms_.push_back(t);
}

double ColumnErrorSums::rms() const {
  const double den = std::sqrt(den_), num = std::sqrt(num_);
  return den == 0 ? (num == 0 ? 0.0 : std::numeric_limits<double>::infinity()) : num / den;
}

GreensFigures count_figures(const DomainWavelets& W, const SparseGreens& S, const std::vector<bool>& free_column) {
  check_columns(S, free_column);
  GreensFigures g;
  count_block(W.free(), S.free, free_column, g.free_free);
  count_block(W.fixed(), S.fixed, free_column, g.fixed_rows);
  return g;
}

GreensFigures compare_with_dense(const DomainWavelets& W, const SparseGreens& S,
                                 const Eigen::Ref<const Eigen::MatrixXd>& xi, const std::vector<bool>& free_column) {
  GreensFigures g = count_figures(W, S, free_column);
  require_rows(W, xi.rows());
  if (xi.cols() != 3 * S.free.block_cols())
    throw Error(
        fmt::format("figures: the dense GF has {} columns, the sparse one {}", xi.cols(), 3 * S.free.block_cols()));
  const Eigen::Index nf = 3 * W.num_free();
  block_errors(W.free(), S.free, xi.topRows(nf), free_column, g.free_free);
  block_errors(W.fixed(), S.fixed, xi.bottomRows(xi.rows() - nf), free_column, g.fixed_rows);
  g.has_errors = true;
  return g;
}

}  // namespace gf
