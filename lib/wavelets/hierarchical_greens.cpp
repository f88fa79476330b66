#include "gf/wavelets/hierarchical_greens.h"

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

const char* to_string(HierarchicalFilter f) { return f == HierarchicalFilter::linear ? "linear" : "butterfly"; }

HierarchicalFilter hierarchical_filter_from_string(const std::string& s) {
  if (s == "linear") return HierarchicalFilter::linear;
  if (s == "butterfly") return HierarchicalFilter::butterfly;
  throw UsageError(fmt::format("unknown hierarchical filter '{}' (linear, butterfly)", s));
}

HierarchicalBasis::HierarchicalBasis(const MultiresMesh& mesh, const Support& support, HierarchicalFilter filter)
    : filter_(filter), levels_(mesh.levels), num_vertices_(mesh.num_vertices()) {
  if (static_cast<std::int64_t>(support.fixed.size()) != num_vertices_)
    throw Error(fmt::format("hierarchical basis: a support of {} vertices for a mesh of {}", support.fixed.size(),
                            num_vertices_));
  domain_ = support.free_domain();
  if (domain_.empty()) throw Error("hierarchical basis: the support leaves no free vertex");
  // The domain transform's own prediction stencils (unlifted: the prediction is all we use).
  const SurfaceWaveletTransform W(
      mesh, domain_, filter == HierarchicalFilter::linear ? WaveletScheme::linear : WaveletScheme::butterfly);
  count_ = W.level_counts();
  H_.resize(static_cast<std::size_t>(levels_));
  orphans_.assign(static_cast<std::size_t>(levels_) + 1, 0);
  for (int l = 0; l < levels_; ++l) {
    std::vector<Eigen::Triplet<double>> t;
    for (std::int64_t i = 0; i < count_[l]; ++i)
      t.emplace_back(static_cast<int>(i), static_cast<int>(i), 1.0);  // even: copy
    for (std::int64_t j = count_[l]; j < count_[l + 1]; ++j) {
      const StencilRow p = W.prediction(j);  // sources have level <= l
      for (int k = 0; k < p.size; ++k) t.emplace_back(static_cast<int>(j), p.index[k], p.weight[k]);
      if (p.size == 0) ++orphans_[l + 1];
    }
    Eigen::SparseMatrix<double> h(static_cast<Eigen::Index>(count_[l + 1]), static_cast<Eigen::Index>(count_[l]));
    h.setFromTriplets(t.begin(), t.end());
    h.makeCompressed();
    H_[l] = std::move(h);
  }
}

void HierarchicalBasis::check_level(int l, int max, const char* what) const {
  if (l < 0 || l > max) throw Error(fmt::format("{}: level {} is outside 0..{}", what, l, max));
}

std::int64_t HierarchicalBasis::count(int l) const {
  check_level(l, levels_, "hierarchical basis");
  return count_[l];
}

std::vector<std::int32_t> HierarchicalBasis::level_vertices(int l) const {
  return {domain_.begin(), domain_.begin() + count(l)};
}

const Eigen::SparseMatrix<double>& HierarchicalBasis::refinement(int l) const {
  check_level(l, levels_ - 1, "refinement H_l");
  return H_[l];
}

Eigen::SparseMatrix<double> HierarchicalBasis::basis(int l) const {
  check_level(l, levels_, "hierarchical basis");
  Eigen::SparseMatrix<double> B(static_cast<Eigen::Index>(count_[l]), static_cast<Eigen::Index>(count_[l]));
  B.setIdentity();
  for (int m = l; m < levels_; ++m) B = (H_[m] * B).pruned(0.0);
  B.makeCompressed();
  return B;
}

Eigen::VectorXd HierarchicalBasis::integrals(int l, const Eigen::VectorXd& nodal_area) const {
  if (nodal_area.size() != num_vertices_)
    throw Error(
        fmt::format("hierarchical integrals: {} nodal areas for {} vertices", nodal_area.size(), num_vertices_));
  Eigen::VectorXd a(size());
  for (std::int64_t j = 0; j < size(); ++j) a[j] = nodal_area[domain_[static_cast<std::size_t>(j)]];
  // ∫φ[l,k] = Σ_j (H_{l->L})_jk a_j = (H_l^T ... H_{L-1}^T a)_k, computed level by level.
  for (int m = levels_ - 1; m >= l; --m) a = H_[m].transpose() * a;
  return a;
}

Eigen::VectorXd HierarchicalBasis::partition_sum(int l) const {
  check_level(l, levels_, "hierarchical basis");
  Eigen::VectorXd c = Eigen::VectorXd::Ones(count_[l]);
  for (int m = l; m < levels_; ++m) c = H_[m] * c;
  return c;
}

std::int64_t HierarchicalBasis::orphans_above(int l) const {
  check_level(l, levels_, "hierarchical basis");
  std::int64_t s = 0;
  for (int m = l + 1; m <= levels_; ++m) s += orphans_[m];
  return s;
}

Eigen::MatrixXd HierarchicalBasis::coarsen(const Eigen::Ref<const Eigen::MatrixXd>& fine, int l) const {
  check_level(l, levels_ - 1, "hierarchical GFs");
  const Eigen::SparseMatrix<double>& h = H_[l];
  if (fine.cols() != 3 * h.rows())
    throw Error(fmt::format("hierarchical GFs: {} columns at level {}, expected 3 x {} level-{} free vertices",
                            fine.cols(), l + 1, h.rows(), l + 1));
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(fine.rows(), 3 * h.cols());
  for (Eigen::Index k = 0; k < h.outerSize(); ++k)
    for (Eigen::SparseMatrix<double>::InnerIterator it(h, k); it; ++it)
      out.middleCols<3>(3 * k).noalias() += it.value() * fine.middleCols<3>(3 * it.row());
  return out;
}

Eigen::MatrixXd HierarchicalBasis::coarsen(const Eigen::Ref<const Eigen::MatrixXd>& xi, int from, int to) const {
  check_level(from, levels_, "hierarchical GFs");
  check_level(to, from, "hierarchical GFs");
  if (xi.cols() != 3 * count_[from])
    throw Error(fmt::format("hierarchical GFs: {} columns, expected 3 x {} level-{} free vertices", xi.cols(),
                            count_[from], from));
  Eigen::MatrixXd cur = xi;
  for (int l = from - 1; l >= to; --l) cur = coarsen(cur, l);
  return cur;
}

Eigen::MatrixXd HierarchicalBasis::traction_fields(int l) const {
  const Eigen::SparseMatrix<double> B = basis(l);
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(3 * num_vertices_, 3 * B.cols());
  for (Eigen::Index k = 0; k < B.outerSize(); ++k)
    for (Eigen::SparseMatrix<double>::InnerIterator it(B, k); it; ++it) {
      const Eigen::Index v = domain_[static_cast<std::size_t>(it.row())];
      for (int b = 0; b < 3; ++b) out(3 * v + b, 3 * k + b) = it.value();
    }
  return out;
}

std::int64_t add_hierarchical_fields(GreensRequest& request, const HierarchicalBasis& H, int level) {
  Eigen::MatrixXd fields = H.traction_fields(level);
  if (request.specified.size() > 0) {
    if (request.specified.rows() != fields.rows())
      throw Error(fmt::format("specified values: {} rows, expected {}", request.specified.rows(), fields.rows()));
    Eigen::MatrixXd both(fields.rows(), fields.cols() + request.specified.cols());
    both << fields, request.specified;
    fields = std::move(both);
  }
  const std::int64_t columns = 3 * H.count(level);
  request.specified = std::move(fields);
  request.columns = GreensColumns::none;
  return columns;
}

void take_hierarchical_columns(GreensFunctions& gfs, const HierarchicalBasis& H, int level, std::int64_t columns) {
  if (columns != 3 * H.count(level) || gfs.responses.cols() < columns)
    throw Error(fmt::format("hierarchical columns: {} responses for {} level-{} columns", gfs.responses.cols(), columns,
                            level));
  if (gfs.responses.cols() == columns) {
    gfs.xi = std::move(gfs.responses);
    gfs.responses.resize(0, 0);
  } else {
    gfs.xi = gfs.responses.leftCols(columns);
    Eigen::MatrixXd rest = gfs.responses.rightCols(gfs.responses.cols() - columns);
    gfs.responses = std::move(rest);
  }
  gfs.column_nodes = H.level_vertices(level);
}

}  // namespace gf
