#include "gf/capacitance_solver.h"

#include <fmt/core.h>

#include "gf/error.h"

namespace gf {

DenseCapacitanceSolver::DenseCapacitanceSolver(std::shared_ptr<const formats::GreensFile> greens) : g_(std::move(greens)) {
  const std::int64_t n = g_->mesh.mesh.num_vertices();
  if (g_->xi.size() == 0 && !g_->column_vertices.empty())
    throw Error("the capacitance solver needs the GF columns in memory");
  row_of_vertex_.assign(static_cast<std::size_t>(n), -1);
  for (std::size_t r = 0; r < g_->row_vertices.size(); ++r) row_of_vertex_[g_->row_vertices[r]] = static_cast<std::int32_t>(r);
  column_of_vertex_.assign(static_cast<std::size_t>(n), -1);
  for (std::size_t c = 0; c < g_->column_vertices.size(); ++c)
    column_of_vertex_[g_->column_vertices[c]] = static_cast<std::int32_t>(c);
  set_constrained({});
}

void DenseCapacitanceSolver::set_constrained(const std::vector<std::int32_t>& vertices) {
  const std::int64_t n = g_->mesh.mesh.num_vertices();
  std::vector<char> seen(static_cast<std::size_t>(n), 0);
  for (auto v : vertices) {
    if (v < 0 || v >= n) throw Error(fmt::format("constrained vertex {} is not in the mesh ({} vertices)", v, n));
    if (g_->mesh.support->fixed[v]) throw Error(fmt::format("vertex {} is fixed by the support; only free vertices can be constrained", v));
    if (column_of_vertex_[v] < 0) throw Error(fmt::format("vertex {} has no GF column", v));
    if (seen[v]++) throw Error(fmt::format("vertex {} is constrained twice", v));
  }
  constrained_ = vertices;
  const std::int64_t s = static_cast<std::int64_t>(vertices.size());
  // C = -E^T Ξ E (eq. 19): the S rows of the S columns.
  Eigen::MatrixXd C(3 * s, 3 * s);
  for (std::int64_t b = 0; b < s; ++b)
    for (std::int64_t a = 0; a < s; ++a)
      C.block<3, 3>(3 * a, 3 * b) =
          -g_->xi.block<3, 3>(3 * row_of_vertex_[vertices[a]], 3 * column_of_vertex_[vertices[b]]);
  capacitance_lu_ = Eigen::PartialPivLU<Eigen::MatrixXd>(C);
}

CmaSolution DenseCapacitanceSolver::solve(const CmaLoads& loads) const {
  const formats::GreensFile& g = *g_;
  const double E = g.material.youngs_modulus;
  const std::int64_t n = g.mesh.mesh.num_vertices();
  const std::int64_t s = static_cast<std::int64_t>(constrained_.size());
  if (static_cast<std::int64_t>(loads.prescribed.size()) != s)
    throw Error(fmt::format("{} prescribed displacements for {} constrained vertices", loads.prescribed.size(), s));
  std::vector<char> in_s(static_cast<std::size_t>(n), 0);
  for (auto v : constrained_) in_s[v] = 1;

  // v0 = Ξ (I - E E^T) vbar - E E^T vbar + B β (eq. 20), E-scaled, rows in domain order.
  Eigen::VectorXd v0 = Eigen::VectorXd::Zero(3 * n);
  for (const auto& [vertex, p] : loads.tractions) {
    if (vertex < 0 || vertex >= n || g.mesh.support->fixed[vertex] || in_s[vertex])
      throw Error(fmt::format("a traction can only be applied to a free, unconstrained vertex (vertex {})", vertex));
    const std::int32_t c = column_of_vertex_[vertex];
    if (c < 0) throw Error(fmt::format("vertex {} has no GF column", vertex));
    v0.noalias() += g.xi.middleCols<3>(3 * c) * (p / E);
  }
  if (loads.body_force.squaredNorm() > 0) {
    if (g.body_force.size() == 0) throw Error("the GF file has no body-force columns (precomputed with --no-body-force)");
    v0.noalias() += g.body_force * (loads.body_force / E);
  }
  Eigen::VectorXd es_v0(3 * s);  // E^T v0
  for (std::int64_t a = 0; a < s; ++a) {
    const std::int64_t r = row_of_vertex_[constrained_[a]];
    v0.segment<3>(3 * r) -= loads.prescribed[a];
    es_v0.segment<3>(3 * a) = v0.segment<3>(3 * r);
  }
  // v = v0 + (E + Ξ E) C^-1 E^T v0 (eq. 18): g_s is the new unknown at S (traction / E).
  Eigen::VectorXd gs = s > 0 ? Eigen::VectorXd(capacitance_lu_.solve(es_v0)) : Eigen::VectorXd();
  Eigen::VectorXd v = v0;
  for (std::int64_t a = 0; a < s; ++a) {
    v.noalias() += g.xi.middleCols<3>(3 * column_of_vertex_[constrained_[a]]) * gs.segment<3>(3 * a);
    v.segment<3>(3 * row_of_vertex_[constrained_[a]]) += gs.segment<3>(3 * a);
  }

  CmaSolution out;
  out.displacement = Eigen::MatrixXd::Zero(n, 3);
  out.traction = Eigen::MatrixXd::Zero(n, 3);
  for (std::int64_t r = 0; r < n; ++r) {
    const std::int32_t vtx = g.row_vertices[r];
    const Eigen::Vector3d x = v.segment<3>(3 * r);
    if (g.mesh.support->fixed[vtx] || in_s[vtx]) out.traction.row(vtx) = E * x;  // E-scaled traction -> physical
    else out.displacement.row(vtx) = x;
  }
  for (const auto& [vertex, p] : loads.tractions) out.traction.row(vertex) = p;
  for (std::int64_t a = 0; a < s; ++a) {
    out.displacement.row(constrained_[a]) = loads.prescribed[a];
    out.constraint_force += g.nodal_area[constrained_[a]] * out.traction.row(constrained_[a]).transpose();
  }
  return out;
}

}  // namespace gf
