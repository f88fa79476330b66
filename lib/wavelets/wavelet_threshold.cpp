#include "gf/wavelets/wavelet_threshold.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

namespace {
void require_block_shape(const char* what, Eigen::Index rows, Eigen::Index cols, std::int64_t block_rows) {
  if (rows != 3 * block_rows || cols % 3 != 0)
    throw Error(fmt::format("{}: a {} x {} matrix is not {} block rows of 3x3 blocks", what, rows, cols, block_rows));
}
}  // namespace

Eigen::Matrix3d SparseBlockColumns::block(std::int64_t k) const {
  Eigen::Matrix3d b;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) b(r, c) = blocks[static_cast<std::size_t>(9 * k + 3 * r + c)];
  return b;
}

Eigen::MatrixXd SparseBlockColumns::column_dense(std::int64_t j) const {
  Eigen::MatrixXd X = Eigen::MatrixXd::Zero(3 * block_rows, 3);
  for (std::int64_t k = col_ptr[j]; k < col_ptr[j + 1]; ++k)
    X.middleRows<3>(3 * static_cast<Eigen::Index>(row[k])) = block(k);
  return X;
}

Eigen::MatrixXd SparseBlockColumns::to_dense() const {
  Eigen::MatrixXd X = Eigen::MatrixXd::Zero(3 * block_rows, 3 * block_cols());
  for (std::int64_t j = 0; j < block_cols(); ++j)
    for (std::int64_t k = col_ptr[j]; k < col_ptr[j + 1]; ++k)
      X.block<3, 3>(3 * static_cast<Eigen::Index>(row[k]), 3 * j) = block(k);
  return X;
}

void ThresholdStats::resize(int levels) {
  kept.assign(static_cast<std::size_t>(levels) + 1, 0);
  total.assign(static_cast<std::size_t>(levels) + 1, 0);
}

std::vector<double> level_epsilons(int levels, double eps) {
  std::vector<double> e(static_cast<std::size_t>(levels) + 1);
  for (int l = 0; l <= levels; ++l) e[l] = std::ldexp(eps, l - levels);
  return e;
}

double block_norm_max(const Eigen::Ref<const Eigen::MatrixXd>& column) {
  if (column.rows() % 3 != 0 || column.cols() != 3)
    throw Error(fmt::format("block_norm_max: a {} x {} matrix is not a block column", column.rows(), column.cols()));
  double m = 0;
  for (Eigen::Index i = 0; i < column.rows(); i += 3) m = std::max(m, column.middleRows<3>(i).norm());
  return m;
}

std::int64_t threshold_append(const SurfaceWaveletTransform& W, const Eigen::Ref<const Eigen::MatrixXd>& Xt,
                              double reference_max, double eps, SparseBlockColumns& out, ThresholdStats* stats) {
  if (Xt.cols() != 3) throw Error(fmt::format("threshold: a block column has 3 columns, not {}", Xt.cols()));
  require_block_shape("threshold", Xt.rows(), Xt.cols(), W.size());
  if (out.col_ptr.empty()) out.col_ptr.push_back(0);
  if (out.block_cols() == 0) out.block_rows = W.size();
  if (out.block_rows != W.size())
    throw Error(fmt::format("threshold: appending a {}-row column to {} block rows", W.size(), out.block_rows));
  if (!(eps >= 0)) throw UsageError(fmt::format("threshold: epsilon must be >= 0, not {}", eps));
  const int L = W.levels();
  if (stats && static_cast<int>(stats->kept.size()) != L + 1) stats->resize(L);
  const std::vector<double> el = level_epsilons(L, eps);
  std::vector<double> cut(el.size());
  for (std::size_t l = 0; l < el.size(); ++l) cut[l] = el[l] * reference_max;
  std::int64_t kept = 0;
  for (std::int64_t i = 0; i < W.size(); ++i) {
    const int l = W.level(i);
    const auto b = Xt.middleRows<3>(3 * i);
    const bool keep = l == 0 || b.norm() >= cut[l];
    if (stats) {
      ++stats->total[l];
      if (keep) ++stats->kept[l];
    }
    if (!keep) continue;
    out.row.push_back(static_cast<std::int32_t>(i));
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) out.blocks.push_back(static_cast<float>(b(r, c)));
    ++kept;
  }
  out.col_ptr.push_back(out.col_ptr.back() + kept);
  return kept;
}

SparseBlockColumns threshold_columns(const SurfaceWaveletTransform& W, const Eigen::Ref<const Eigen::MatrixXd>& Xi,
                                     double eps, ThresholdStats* stats) {
  require_block_shape("threshold", Xi.rows(), Xi.cols(), W.size());
  SparseBlockColumns S;
  S.block_rows = W.size();
  if (stats) stats->resize(W.levels());
  Eigen::MatrixXd Xt(Xi.rows(), 3);
  for (Eigen::Index j = 0; j < Xi.cols() / 3; ++j) {
    Xt = Xi.middleCols<3>(3 * j);
    const double ref = block_norm_max(Xt);
    W.forward(Xt);
    threshold_append(W, Xt, ref, eps, S, stats);
  }
  return S;
}

Eigen::MatrixXd reconstruct(const SurfaceWaveletTransform& W, const SparseBlockColumns& S) {
  if (S.block_rows != W.size())
    throw Error(fmt::format("reconstruct: {} block rows for a domain of {} vertices", S.block_rows, W.size()));
  Eigen::MatrixXd X = S.to_dense();
  W.inverse(X);
  return X;
}

double rms_error(const Eigen::Ref<const Eigen::MatrixXd>& Xi, const Eigen::Ref<const Eigen::MatrixXd>& Xi_hat) {
  if (Xi.rows() != Xi_hat.rows() || Xi.cols() != Xi_hat.cols())
    throw Error(fmt::format("rms_error: {} x {} against {} x {}", Xi.rows(), Xi.cols(), Xi_hat.rows(), Xi_hat.cols()));
  // Plain loops: column sums, no temporary of Xi - Xi_hat. Each block column (3 scalar columns) is
  // summed on its own and its sums then added to the totals, as ColumnErrorSums does, so that a
  // model made of parts (one per MPI rank) has the same bits as the whole.
  double den = 0, num = 0;
  for (Eigen::Index j = 0; j < Xi.cols(); j += 3) {
    double column_den = 0, column_num = 0;
    for (Eigen::Index c = j; c < std::min<Eigen::Index>(j + 3, Xi.cols()); ++c)
      for (Eigen::Index r = 0; r < Xi.rows(); ++r) {
        const double a = Xi(r, c), d = a - Xi_hat(r, c);
        column_den += a * a;
        column_num += d * d;
      }
    den += column_den;
    num += column_num;
  }
  den = std::sqrt(den);
  num = std::sqrt(num);
  if (den == 0) return num == 0 ? 0.0 : std::numeric_limits<double>::infinity();
  return num / den;
}

double max_error(const Eigen::Ref<const Eigen::MatrixXd>& Xi, const Eigen::Ref<const Eigen::MatrixXd>& Xi_hat) {
  if (Xi.rows() != Xi_hat.rows() || Xi.cols() != Xi_hat.cols())
    throw Error(fmt::format("max_error: {} x {} against {} x {}", Xi.rows(), Xi.cols(), Xi_hat.rows(), Xi_hat.cols()));
  require_block_shape("max_error", Xi.rows(), Xi.cols(), Xi.rows() / 3);
  double worst = 0;
  for (Eigen::Index j = 0; j < Xi.cols(); j += 3) {
    double num = 0, den = 0;
    for (Eigen::Index i = 0; i < Xi.rows(); i += 3) {
      den = std::max(den, Xi.block<3, 3>(i, j).norm());
      num = std::max(num, (Xi.block<3, 3>(i, j) - Xi_hat.block<3, 3>(i, j)).norm());
    }
    if (den == 0) {
      if (num > 0) return std::numeric_limits<double>::infinity();
      continue;
    }
    worst = std::max(worst, num / den);
  }
  return worst;
}

double compression(const SparseBlockColumns& S) {
  const double dense = static_cast<double>(S.block_rows) * static_cast<double>(S.block_cols());
  return S.nnz() ? dense / static_cast<double>(S.nnz()) : std::numeric_limits<double>::infinity();
}

QuantizedBlockColumns quantize(const SparseBlockColumns& S, int bits) {
  if (bits != 8 && bits != 16) throw UsageError(fmt::format("quantization: {} bits (8 or 16)", bits));
  QuantizedBlockColumns Q;
  Q.bits = bits;
  Q.block_rows = S.block_rows;
  Q.col_ptr = S.col_ptr;
  Q.row = S.row;
  Q.values.resize(S.blocks.size());
  Q.scale.resize(static_cast<std::size_t>(S.block_cols()));
  const int qmax = Q.qmax();
  for (std::int64_t j = 0; j < S.block_cols(); ++j) {
    const std::size_t b = static_cast<std::size_t>(9 * S.col_ptr[j]),
                      e = static_cast<std::size_t>(9 * S.col_ptr[j + 1]);
    float s = 0;  // the largest |entry|: a float, so the stored scale is exact
    for (std::size_t k = b; k < e; ++k) s = std::max(s, std::abs(S.blocks[k]));
    Q.scale[j] = s;
    const double f = s > 0 ? qmax / static_cast<double>(s) : 0.0;
    for (std::size_t k = b; k < e; ++k) {
      const long q = std::lround(S.blocks[k] * f);
      Q.values[k] = static_cast<std::int16_t>(std::clamp<long>(q, -qmax, qmax));
    }
  }
  return Q;
}

SparseBlockColumns dequantize(const QuantizedBlockColumns& Q) {
  SparseBlockColumns S;
  S.block_rows = Q.block_rows;
  S.col_ptr = Q.col_ptr;
  S.row = Q.row;
  S.blocks.resize(Q.values.size());
  const int qmax = Q.qmax();
  for (std::int64_t j = 0; j < Q.block_cols(); ++j) {
    const double step = static_cast<double>(Q.scale[j]) / qmax;
    for (std::size_t k = static_cast<std::size_t>(9 * Q.col_ptr[j]); k < static_cast<std::size_t>(9 * Q.col_ptr[j + 1]);
         ++k)
      S.blocks[k] = static_cast<float>(Q.values[k] * step);
  }
  return S;
}

ReconstructionError error_of(const Eigen::Ref<const Eigen::MatrixXd>& Xi,
                             const Eigen::Ref<const Eigen::MatrixXd>& Xi_hat) {
  return {rms_error(Xi, Xi_hat), max_error(Xi, Xi_hat)};
}

}  // namespace gf
