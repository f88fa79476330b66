#include "gf/models/sampled_errors.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf {

std::vector<std::int64_t> draw_free_columns(const std::vector<bool>& free_column, std::int64_t k, std::uint64_t seed) {
  if (k < 1) throw UsageError(fmt::format("a sample must hold at least 1 column, not {}", k));
  std::vector<std::int64_t> pool;
  for (std::size_t j = 0; j < free_column.size(); ++j)
    if (free_column[j]) pool.push_back(static_cast<std::int64_t>(j));
  const auto population = static_cast<std::int64_t>(pool.size());
  k = std::min(k, population);
  // The modulo's bias is below 2^-40 for any population a model has.
  std::mt19937_64 rng(seed);
  for (std::int64_t i = 0; i < k; ++i) {
    const auto range = static_cast<std::uint64_t>(population - i);
    std::swap(pool[static_cast<std::size_t>(i)],
              pool[static_cast<std::size_t>(i + static_cast<std::int64_t>(rng() % range))]);
  }
  std::vector<std::int64_t> chosen(pool.begin(), pool.begin() + k);
  std::sort(chosen.begin(), chosen.end());  // a file is then read in order
  return chosen;
}

SampledErrors sampled_errors(const formats::SparseGreensFile& model, const std::vector<std::int64_t>& chosen,
                             std::uint64_t seed, const ExactColumn& exact) {
  const formats::GreensFile& g = model.greens;
  const std::vector<bool> fc = free_columns(g.column_vertices, *g.mesh.support);
  SampledErrors out;
  out.population = std::count(fc.begin(), fc.end(), true);
  out.seed = seed;
  const auto k = static_cast<std::int64_t>(chosen.size());
  out.columns = k;
  if (k == 0) return out;
  const DomainWavelets W = formats::domain_wavelets(model);
  const auto rows = static_cast<Eigen::Index>(3 * g.row_vertices.size());
  const Eigen::Index nf = 3 * g.num_free;
  ColumnErrorSums sums;
  std::vector<double> e2, x2;
  Eigen::MatrixXd x_hat;
  for (std::int64_t j : chosen) {
    const Eigen::MatrixXd x = exact(j);
    if (x.rows() != rows || x.cols() != 3)
      throw Error(fmt::format("sampled errors: column {} is {} x {}, not {} x 3", j, x.rows(), x.cols(), rows));
    x_hat = model.sparse.free.column_dense(j);
    W.free().inverse(x_hat);
    e2.push_back(sums.add(x.topRows(nf), x_hat));
    x2.push_back(x.topRows(nf).squaredNorm());
  }
  double se = 0, sx = 0;
  for (std::size_t q = 0; q < e2.size(); ++q) {
    se += e2[q];
    sx += x2[q];
  }
  const double r2 = sx > 0 ? se / sx : 0.0;
  // The delta method for the ratio estimator: Var(R^2) ~ (1 - K/C) s_d^2 / (K xbar^2), d_j = e_j^2 - R^2 x_j^2.
  double sd2 = 0;
  for (std::size_t q = 0; q < e2.size(); ++q) sd2 += std::pow(e2[q] - r2 * x2[q], 2);
  sd2 = k > 1 ? sd2 / static_cast<double>(k - 1) : 0.0;
  const double kd = static_cast<double>(k), xbar = sx / kd;
  const double fpc = 1.0 - kd / static_cast<double>(out.population);
  const double half = xbar > 0 ? 1.96 * std::sqrt(fpc * sd2 / kd) / xbar : 0.0;
  out.rms_error = std::sqrt(r2);
  out.rms_low = std::sqrt(std::max(0.0, r2 - half));
  out.rms_high = std::sqrt(r2 + half);
  out.max_error = sums.max();
  out.max_quantile = std::pow(0.05, 1.0 / kd);
  return out;
}

}  // namespace gf
