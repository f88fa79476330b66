// The errors of a compressed model (eq. 70-71, free-free block) measured exactly on a random sample
// of its free GF block columns: the error statistics of a model whose dense GFs are never held or
// never written (gf-stats --sample against a dense file, gf-precompute --sample-errors from the
// columns it solves). Both draw the same columns for the same model and seed, and measure them alike,
// so the two give the same figures for the same model.
#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "formats/sparse_greens_file.h"

namespace gf {

struct SampledErrors {
  std::int64_t columns = 0;     // K free block columns drawn at random, without replacement
  std::int64_t population = 0;  // C: the model's free block columns
  std::uint64_t seed = 0;
  double rms_error = 0;              // the ratio estimate of eq. 70: sqrt(Σ_s e_j² / Σ_s ||ξ_j||²)
  double rms_low = 0, rms_high = 0;  // its 95% confidence interval
  double max_error = 0;              // the largest column term of eq. 71 in the sample: eq. 71 is >= it
  double max_quantile = 0;           // q = 0.05^(1/K): the sample's max is, with 95% confidence, at
                                     // least the q-quantile of the column terms
};

// The draw: min(k, C) of the free block columns (free_column[j], C of them) at random, by a partial
// Fisher-Yates shuffle of their indices with the standard's mt19937_64 seeded with `seed` (its output
// is specified, so the same columns on every machine), returned in ascending order. Throws
// gf::UsageError for k < 1.
std::vector<std::int64_t> draw_free_columns(const std::vector<bool>& free_column, std::int64_t k, std::uint64_t seed);

// The exact column j of the model's GFs: 3n x 3, rows in domain order (free vertices first),
// untransformed, E-scaled (a gf-greens file's column, or a streamed solve's).
using ExactColumn = std::function<Eigen::MatrixXd(std::int64_t j)>;

// The sampled errors of `model` on `chosen` (draw_free_columns of its free columns with `seed`):
// each column reconstructed from its kept blocks (W^-1, float64) against exact(j).
// RMS: the ratio estimator of Σ e_j² / Σ ||ξ_j||² with the delta method's variance and the
// finite-population correction (1 - K/C), normal 95% interval (its square roots, clipped at 0); with
// K = C it is the exact figure and the interval has width 0. MAX: the sample's largest column term, a
// lower bound of eq. 71. Throws gf::Error when exact(j) has another shape.
SampledErrors sampled_errors(const formats::SparseGreensFile& model, const std::vector<std::int64_t>& chosen,
                             std::uint64_t seed, const ExactColumn& exact);

}  // namespace gf
