#include "gf/core/support_sensitivity.h"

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
  const Eigen::Index r = 3 * static_cast<Eigen::Index>(rim.size());
  if (columns.rows() != m || rim_blocks.size() != rim.size())
    throw Error(fmt::format("rim release: {} rows and {} rim blocks, expected {} rows and {} rim blocks",
                            columns.rows(), rim_blocks.size(), m, rim.size()));
  const Eigen::Index blocks = columns.cols() / 3;
  for (const auto* list : {&load_blocks, &rim_blocks})
    for (Eigen::Index b : *list)
      if (b < 0 || b >= blocks) throw Error(fmt::format("rim release: block column {} of {}", b, blocks));
  for (std::int32_t v : rim)
    if (v < 0 || static_cast<std::size_t>(v) >= fixed.size() || !fixed[static_cast<std::size_t>(v)])
      throw Error(fmt::format("rim release: rim vertex {} is not a fixed vertex", v));
  if (r == 0 || load_blocks.empty()) return 0.0;
  std::size_t num_fixed = 0;
  for (std::uint8_t f : fixed) num_fixed += f ? 1 : 0;
  if (rim.size() == num_fixed) return std::numeric_limits<double>::infinity();
  const auto k = 3 * static_cast<Eigen::Index>(load_blocks.size());
  // X (the rim responses, 3n x 3|R|), X_RR (traction at R per unit displacement at R) and P_R (the
  // loads' tractions at R).
  Eigen::MatrixXd x(m, r), x_rr(r, r), p_r(r, k);
  for (std::size_t b = 0; b < rim_blocks.size(); ++b)
    x.middleCols(3 * static_cast<Eigen::Index>(b), 3) = columns.middleCols(3 * rim_blocks[b], 3);
  for (Eigen::Index a = 0; a < r; ++a) {
    const Eigen::Index row = 3 * rim[static_cast<std::size_t>(a / 3)] + a % 3;
    x_rr.row(a) = x.row(row);
    for (std::size_t b = 0; b < load_blocks.size(); ++b)
      p_r.block<1, 3>(a, 3 * static_cast<Eigen::Index>(b)) = columns.block<1, 3>(row, 3 * load_blocks[b]);
  }
  DenseLU lu;
  try {
    lu.factor(std::move(x_rr));
  } catch (const Error&) {  // exactly singular
    return std::numeric_limits<double>::infinity();
  }
  if (!(lu.rcond_1() >= 1e-13)) return std::numeric_limits<double>::infinity();
  const Eigen::MatrixXd d = lu.solve(std::move(p_r));  // the rim's displacements, negated, per load
  double change = 0, base = 0;
  for (std::size_t v = 0; v < fixed.size(); ++v) {
    if (fixed[v]) continue;
    const auto row = 3 * static_cast<Eigen::Index>(v);
    change += (x.middleRows(row, 3) * d).squaredNorm();
    for (Eigen::Index b : load_blocks) base += columns.block<3, 3>(row, 3 * b).squaredNorm();
  }
  return base > 0 ? std::sqrt(change / base) : 0.0;
}

std::vector<std::string> support_warnings(const SupportConditioning& c, const std::string& name) {
  std::vector<std::string> out;
  const double rounding =
      c.rcond_1 > 0 ? std::numeric_limits<double>::epsilon() / c.rcond_1 : std::numeric_limits<double>::infinity();
  if (!(rounding <= SupportConditioning::max_rounding_bound))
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
