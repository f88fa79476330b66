#include "gf/core/support_sensitivity.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/core.h>

#include "gf/core/dense_lu.h"
#include "gf/core/error.h"

namespace gf {

std::vector<std::int32_t> support_rim(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed) {
  std::vector<std::uint8_t> on_rim(fixed.size(), 0);
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::size_t>(mesh.F(f, k)), b = static_cast<std::size_t>(mesh.F(f, (k + 1) % 3));
      if (fixed[a] && !fixed[b]) on_rim[a] = 1;
      if (fixed[b] && !fixed[a]) on_rim[b] = 1;
    }
  std::vector<std::int32_t> rim;
  for (std::size_t v = 0; v < on_rim.size(); ++v)
    if (on_rim[v]) rim.push_back(static_cast<std::int32_t>(v));
  return rim;
}

double rim_release_change(const Eigen::MatrixXd& columns, const std::vector<Eigen::Index>& load_blocks,
                          const std::vector<Eigen::Index>& rim_blocks, const std::vector<std::int32_t>& rim,
                          const std::vector<std::uint8_t>& fixed) {
  const Eigen::Index m = 3 * static_cast<Eigen::Index>(fixed.size());
  if (columns.rows() != m || rim_blocks.size() != rim.size())
    throw Error(fmt::format("rim release: {} rows and {} rim blocks, expected {} rows and {} rim blocks",
                            columns.rows(), rim_blocks.size(), m, rim.size()));
  const Eigen::Index blocks = columns.cols() / 3;
  for (Eigen::Index b : rim_blocks)
    if (b < 0 || b >= blocks) throw Error(fmt::format("rim release: block column {} of {}", b, blocks));
  Eigen::MatrixXd x(m, 3 * static_cast<Eigen::Index>(rim.size()));
  for (std::size_t b = 0; b < rim_blocks.size(); ++b)
    x.middleCols(3 * static_cast<Eigen::Index>(b), 3) = columns.middleCols(3 * rim_blocks[b], 3);
  RimReleaseChange change(std::move(x), rim, fixed);
  change.add(columns, load_blocks);
  return change.value();
}

RimReleaseChange::RimReleaseChange(Eigen::MatrixXd rim_responses, std::vector<std::int32_t> rim,
                                   std::vector<std::uint8_t> fixed)
    : x_(std::move(rim_responses)), rim_(std::move(rim)), fixed_(std::move(fixed)) {
  const Eigen::Index m = 3 * static_cast<Eigen::Index>(fixed_.size());
  const Eigen::Index r = 3 * static_cast<Eigen::Index>(rim_.size());
  if (x_.rows() != m || x_.cols() != r)
    throw Error(fmt::format("rim release: {} x {} rim responses, expected {} x {}", x_.rows(), x_.cols(), m, r));
  for (std::int32_t v : rim_)
    if (v < 0 || static_cast<std::size_t>(v) >= fixed_.size() || !fixed_[static_cast<std::size_t>(v)])
      throw Error(fmt::format("rim release: rim vertex {} is not a fixed vertex", v));
  if (r == 0) return;
  std::size_t num_fixed = 0;
  for (std::uint8_t f : fixed_) num_fixed += f ? 1 : 0;
  if (rim_.size() == num_fixed) {
    infinite_ = true;
    return;
  }
  // X_RR: the traction at R per unit displacement at R.
  Eigen::MatrixXd x_rr(r, r);
  for (Eigen::Index a = 0; a < r; ++a) x_rr.row(a) = x_.row(3 * rim_[static_cast<std::size_t>(a / 3)] + a % 3);
  try {
    x_rr_.factor(std::move(x_rr));
  } catch (const Error&) {  // exactly singular
    infinite_ = true;
    return;
  }
  if (!(x_rr_.rcond_1() >= 1e-13)) infinite_ = true;
}

void RimReleaseChange::add(const Eigen::Ref<const Eigen::MatrixXd>& columns,
                           const std::vector<Eigen::Index>& load_blocks) {
  if (columns.rows() != x_.rows())
    throw Error(fmt::format("rim release: {} rows, expected {}", columns.rows(), x_.rows()));
  const Eigen::Index blocks = columns.cols() / 3;
  for (Eigen::Index b : load_blocks)
    if (b < 0 || b >= blocks) throw Error(fmt::format("rim release: block column {} of {}", b, blocks));
  if (load_blocks.empty()) return;
  any_load_ = true;
  if (infinite_ || rim_.empty()) return;
  const Eigen::Index r = x_.cols();
  const auto k = 3 * static_cast<Eigen::Index>(load_blocks.size());
  // P_R: the loads' tractions at R; d = X_RR^-1 P_R, the rim's displacements (negated) per load.
  Eigen::MatrixXd p_r(r, k);
  for (Eigen::Index a = 0; a < r; ++a) {
    const Eigen::Index row = 3 * rim_[static_cast<std::size_t>(a / 3)] + a % 3;
    for (std::size_t b = 0; b < load_blocks.size(); ++b)
      p_r.block<1, 3>(a, 3 * static_cast<Eigen::Index>(b)) = columns.block<1, 3>(row, 3 * load_blocks[b]);
  }
  const Eigen::MatrixXd d = x_rr_.solve(std::move(p_r));
  // The change X d on the free rows, a chunk of loads at a time: one GEMM per chunk (a product per
  // free vertex repacked d for each, and took minutes on Dragon 3), memory 3n x chunk.
  constexpr Eigen::Index chunk = 96;
  Eigen::MatrixXd change;
  for (Eigen::Index c = 0; c < k; c += chunk) {
    const Eigen::Index w = std::min(chunk, k - c);
    change.noalias() = x_ * d.middleCols(c, w);
    for (std::size_t v = 0; v < fixed_.size(); ++v)
      if (!fixed_[v]) change_ += change.middleRows(3 * static_cast<Eigen::Index>(v), 3).squaredNorm();
  }
  for (std::size_t v = 0; v < fixed_.size(); ++v) {
    if (fixed_[v]) continue;
    const auto row = 3 * static_cast<Eigen::Index>(v);
    for (Eigen::Index b : load_blocks) base_ += columns.block<3, 3>(row, 3 * b).squaredNorm();
  }
}

void RimReleaseChange::merge(const Sums& other) {
  change_ += other.change;
  base_ += other.base;
  any_load_ = any_load_ || other.any_load;
}

double RimReleaseChange::value() const {
  if (rim_.empty() || !any_load_) return 0.0;
  if (infinite_) return std::numeric_limits<double>::infinity();
  return base_ > 0 ? std::sqrt(change_ / base_) : 0.0;
}

std::vector<std::string> support_warnings(const SupportConditioning& c, const std::string& name) {
  std::vector<std::string> out;
  const double rounding =
      c.rcond_1 > 0 ? std::numeric_limits<double>::epsilon() / c.rcond_1 : std::numeric_limits<double>::infinity();
  // NaN: not estimated (the hierarchical-matrix solver checks its residuals instead).
  if (!std::isnan(c.rcond_1) && !(rounding <= SupportConditioning::max_rounding_bound))
    out.push_back(fmt::format(
        "{}: warning: the reference problem is nearly singular: cond_1 x eps = {:.3g} (rounding-error bound of the "
        "GFs) exceeds {:.0e}; fix more vertices",
        name, rounding, SupportConditioning::max_rounding_bound));
  if (c.rim_change > SupportConditioning::max_rim_change)
    out.push_back(fmt::format(
        "{}: warning: the support is too small for the GFs to mean much: freeing its rim ({} fixed vertices next to "
        "free ones) changes the free-free GFs by {} (relative, Frobenius norm), above {:g}, so they depend on how "
        "the support is discretised; fix more vertices (a larger support), or refine (more levels)",
        name, c.rim_vertices,
        std::isinf(c.rim_change) ? std::string("everything (the support is all rim)")
                                 : fmt::format("{:.3g}", c.rim_change),
        SupportConditioning::max_rim_change));
  return out;
}

}  // namespace gf
