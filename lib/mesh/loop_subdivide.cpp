#include "gf/mesh/loop_subdivide.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

const char* to_string(LoopWeights w) { return w == LoopWeights::loop ? "loop" : "warren"; }

LoopWeights loop_weights_from_string(const std::string& s) {
  if (s == "loop") return LoopWeights::loop;
  if (s == "warren") return LoopWeights::warren;
  throw UsageError(fmt::format("--weights: '{}' is not one of loop, warren", s));
}

int MultiresMesh::level_of(std::int64_t v) const {
  for (int l = 0; l <= levels; ++l)
    if (v < level_count[l]) return l;
  throw Error(fmt::format("vertex {} is not in the mesh ({} vertices)", v, num_vertices()));
}

TriMesh MultiresMesh::level_mesh(int l) const {
  TriMesh m;
  m.V = V.topRows(level_count[l]);
  m.F = faces[l];
  return m;
}

Eigen::VectorXd nodal_areas(const MatrixX3d& V, const MatrixX3i& F, std::int64_t num_vertices) {
  Eigen::VectorXd a = Eigen::VectorXd::Zero(num_vertices);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d p = V.row(F(f, 0)), q = V.row(F(f, 1)), r = V.row(F(f, 2));
    const double third = (q - p).cross(r - p).norm() / 6.0;
    for (int k = 0; k < 3; ++k) a[F(f, k)] += third;
  }
  return a;
}

Eigen::VectorXd MultiresMesh::nodal_areas(int l) const { return gf::nodal_areas(V, faces[l], level_count[l]); }

std::int64_t expected_vertices(std::int64_t v0, int chi, int level) {
  std::int64_t p = 1;
  for (int l = 0; l < level; ++l) p *= 4;
  return p * (v0 - chi) + chi;
}

std::int64_t expected_faces(std::int64_t f0, int level) {
  std::int64_t p = 1;
  for (int l = 0; l < level; ++l) p *= 4;
  return p * f0;
}

SubdivisionStep subdivide_connectivity(const MatrixX3i& F, std::int64_t n) {
  const Eigen::Index m = F.rows();
  // Twin half-edges through per-vertex lists of outgoing half-edges (CSR): the twin of a->b is
  // the half-edge b->a among b's few outgoing ones. Linear time, no sort.
  std::vector<std::int64_t> start(static_cast<std::size_t>(n) + 1, 0);
  for (Eigen::Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) ++start[static_cast<std::size_t>(F(f, k)) + 1];
  for (std::int64_t v = 0; v < n; ++v) start[v + 1] += start[v];
  std::vector<std::int64_t> out_edges(3 * static_cast<std::size_t>(m));
  {
    std::vector<std::int64_t> fill(start.begin(), start.end() - 1);
    for (Eigen::Index f = 0; f < m; ++f)
      for (int k = 0; k < 3; ++k) out_edges[static_cast<std::size_t>(fill[F(f, k)]++)] = 3 * f + k;
  }
  // For every (face, k): the other use of the same edge, or -1 on an open boundary.
  std::vector<std::int64_t> twin(3 * static_cast<std::size_t>(m), -1);
  for (Eigen::Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      int found = 0;
      for (std::int64_t i = start[b]; i < start[b + 1]; ++i) {
        const std::int64_t h = out_edges[static_cast<std::size_t>(i)];
        if (F(h / 3, (h % 3 + 1) % 3) == a) {
          twin[3 * f + k] = h;
          ++found;
        }
      }
      if (found > 1) throw Error("subdivision needs a manifold mesh: an edge has more than two faces");
    }
  // Number odd vertices in order of first use (face order, then local edge order).
  std::vector<std::int32_t> edge_vertex(3 * static_cast<std::size_t>(m), -1);
  SubdivisionStep step;
  std::int64_t next = n;
  auto opposite = [&](std::int64_t use) { return F(use / 3, (use % 3 + 2) % 3); };
  // The vertex across edge (x, y) of face `use / 3` seen from the other side (-1 if none).
  auto across = [&](std::int64_t face, int x, int y) -> std::int32_t {
    for (int k = 0; k < 3; ++k) {
      const int a = F(face, k), b = F(face, (k + 1) % 3);
      if ((a == x && b == y) || (a == y && b == x)) {
        const std::int64_t t = twin[3 * face + k];
        return t < 0 ? -1 : opposite(t);
      }
    }
    return -1;
  };
  for (Eigen::Index f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) {
      const std::int64_t u = 3 * f + k;
      if (edge_vertex[u] >= 0) continue;
      const std::int32_t id = static_cast<std::int32_t>(next++);
      edge_vertex[u] = id;
      const std::int64_t t = twin[u];
      if (t >= 0) edge_vertex[t] = id;
      OddStencil s{};
      s.a = F(f, k);
      s.b = F(f, (k + 1) % 3);
      s.c = opposite(u);
      s.d = t >= 0 ? opposite(t) : -1;
      s.e = across(f, s.a, s.c);
      s.f = across(f, s.b, s.c);
      s.g = t >= 0 ? across(t / 3, s.a, s.d) : -1;
      s.h = t >= 0 ? across(t / 3, s.b, s.d) : -1;
      step.odd.push_back(s);
    }
  if (next > INT32_MAX) throw Error("subdivision: more than 2^31 vertices");
  step.faces.resize(4 * m, 3);
  for (Eigen::Index f = 0; f < m; ++f) {
    const int v0 = F(f, 0), v1 = F(f, 1), v2 = F(f, 2);
    const int m01 = edge_vertex[3 * f + 0], m12 = edge_vertex[3 * f + 1], m20 = edge_vertex[3 * f + 2];
    step.faces.row(4 * f + 0) << v0, m01, m20;
    step.faces.row(4 * f + 1) << m01, v1, m12;
    step.faces.row(4 * f + 2) << m20, m12, v2;
    step.faces.row(4 * f + 3) << m01, m12, m20;
  }
  return step;
}

MatrixX3d loop_positions(const MatrixX3d& V, const MatrixX3i& F, const SubdivisionStep& step, LoopWeights weights) {
  const Eigen::Index n = V.rows();
  const Eigen::Index n_new = n + static_cast<Eigen::Index>(step.odd.size());
  MatrixX3d out(n_new, 3);
  // Even vertices: valence and neighbour sums, one contribution per undirected edge (= odd vertex).
  std::vector<int> valence(n, 0);
  MatrixX3d nsum = MatrixX3d::Zero(n, 3);
  for (const OddStencil& s : step.odd) {
    nsum.row(s.a) += V.row(s.b);
    nsum.row(s.b) += V.row(s.a);
    ++valence[s.a];
    ++valence[s.b];
  }
  for (Eigen::Index v = 0; v < n; ++v) {
    const int k = valence[v];
    double beta;
    if (weights == LoopWeights::loop) {
      const double t = 3.0 / 8.0 + 0.25 * std::cos(2.0 * std::numbers::pi / k);
      beta = (5.0 / 8.0 - t * t) / k;
    } else {
      beta = k > 3 ? 3.0 / (8.0 * k) : 3.0 / 16.0;
    }
    out.row(v) = (1.0 - k * beta) * V.row(v) + beta * nsum.row(v);
  }
  for (std::size_t i = 0; i < step.odd.size(); ++i) {
    const OddStencil& s = step.odd[i];
    if (s.d < 0) throw Error("Loop subdivision needs a closed mesh: an edge has one face");
    out.row(n + static_cast<Eigen::Index>(i)) = 0.375 * (V.row(s.a) + V.row(s.b)) + 0.125 * (V.row(s.c) + V.row(s.d));
  }
  (void)F;
  return out;
}

MultiresMesh loop_subdivide(const TriMesh& base, int levels, LoopWeights weights) {
  if (levels < 0) throw UsageError(fmt::format("--levels: {} is negative", levels));
  if (levels > 10) throw UsageError(fmt::format("--levels: {} is more than 10 (4^L growth)", levels));
  MultiresMesh mm;
  mm.levels = levels;
  mm.weights = weights;
  mm.base_control = base.V;
  mm.faces.push_back(base.F);
  mm.level_count.push_back(base.num_vertices());
  MatrixX3d P = base.V;
  for (int l = 0; l < levels; ++l) {
    SubdivisionStep step = subdivide_connectivity(mm.faces.back(), P.rows());
    P = loop_positions(P, mm.faces.back(), step, weights);
    mm.odd.insert(mm.odd.end(), step.odd.begin(), step.odd.end());
    mm.faces.push_back(std::move(step.faces));
    mm.level_count.push_back(P.rows());
  }
  mm.V = std::move(P);
  return mm;
}

}  // namespace gf
