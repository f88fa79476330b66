#include "gf/wavelets/near_field.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

namespace {
// Vertex adjacency of the finest mesh, CSR (neighbours ascending).
struct Adjacency {
  std::vector<std::int64_t> start;
  std::vector<std::int32_t> next;
};
Adjacency finest_adjacency(const MultiresMesh& mesh) {
  const std::int64_t n = mesh.num_vertices();
  const MatrixX3i& F = mesh.faces.back();
  std::vector<std::pair<std::int32_t, std::int32_t>> edges;
  edges.reserve(static_cast<std::size_t>(6 * F.rows()));
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int a = 0; a < 3; ++a) {
      const std::int32_t u = F(f, a), v = F(f, (a + 1) % 3);
      edges.emplace_back(u, v);
      edges.emplace_back(v, u);
    }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  Adjacency A;
  A.start.assign(static_cast<std::size_t>(n) + 1, 0);
  for (const auto& e : edges) ++A.start[static_cast<std::size_t>(e.first) + 1];
  for (std::int64_t v = 0; v < n; ++v) A.start[v + 1] += A.start[v];
  A.next.resize(edges.size());
  for (std::size_t k = 0; k < edges.size(); ++k) A.next[k] = edges[k].second;
  return A;
}

// Breadth-first over `rings` hops from `vertex`; `mark` is all -1 on entry and on return.
void rows_within(const Adjacency& A, const SurfaceWaveletTransform& free_domain, std::int32_t vertex, int rings,
                 std::vector<std::int32_t>& mark, std::vector<std::int32_t>& frontier, std::vector<std::int32_t>& out) {
  out.clear();
  frontier.assign(1, vertex);
  mark[static_cast<std::size_t>(vertex)] = 0;
  for (std::size_t head = 0; head < frontier.size(); ++head) {
    const std::int32_t v = frontier[head];
    const std::int32_t d = mark[static_cast<std::size_t>(v)];
    if (d >= rings) continue;
    for (std::int64_t k = A.start[static_cast<std::size_t>(v)]; k < A.start[static_cast<std::size_t>(v) + 1]; ++k) {
      const std::int32_t w = A.next[static_cast<std::size_t>(k)];
      if (mark[static_cast<std::size_t>(w)] >= 0) continue;
      mark[static_cast<std::size_t>(w)] = d + 1;
      frontier.push_back(w);
    }
  }
  for (std::int32_t v : frontier) {
    const std::int32_t local = free_domain.local_index(v);
    if (local >= 0) out.push_back(local);
    mark[static_cast<std::size_t>(v)] = -1;
  }
  std::sort(out.begin(), out.end());
}

void require_wavelet_columns(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wxi,
                             const SparseGreens& S) {
  if (wxi.rows() != W.rows() || wxi.cols() != 3 * S.free.block_cols() || S.free.block_rows != W.num_free())
    throw Error(
        fmt::format("near field: {} x {} wavelet columns for {} block columns of {} free rows (domains of {} "
                    "vertices)",
                    wxi.rows(), wxi.cols(), S.free.block_cols(), S.free.block_rows, W.rows() / 3));
}
}  // namespace

std::vector<std::int32_t> near_field_rows(const MultiresMesh& mesh, const SurfaceWaveletTransform& free_domain,
                                          std::int32_t vertex, int rings) {
  if (rings < 0) throw UsageError(fmt::format("the near field's rings must be >= 0, not {}", rings));
  if (vertex < 0 || vertex >= mesh.num_vertices())
    throw Error(fmt::format("near field: vertex {} is not in the mesh ({} vertices)", vertex, mesh.num_vertices()));
  const Adjacency A = finest_adjacency(mesh);
  std::vector<std::int32_t> mark(static_cast<std::size_t>(mesh.num_vertices()), -1), frontier, out;
  rows_within(A, free_domain, vertex, rings, mark, frontier, out);
  return out;
}

std::int64_t keep_near_field(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wxi,
                             const MultiresMesh& mesh, const std::vector<std::int32_t>& column_vertices, int rings,
                             SparseGreens& S) {
  if (rings < 0) throw UsageError(fmt::format("the near field's rings must be >= 0, not {}", rings));
  require_wavelet_columns(W, wxi, S);
  if (static_cast<std::int64_t>(column_vertices.size()) != S.free.block_cols())
    throw Error(fmt::format("near field: {} column vertices for {} block columns", column_vertices.size(),
                            S.free.block_cols()));
  if (rings == 0) return 0;
  const Adjacency A = finest_adjacency(mesh);
  const SurfaceWaveletTransform& Wf = W.free();
  std::vector<std::int32_t> mark(static_cast<std::size_t>(mesh.num_vertices()), -1), frontier, near;
  SparseBlockColumns out;
  out.block_rows = S.free.block_rows;
  out.row.reserve(S.free.row.size());
  out.blocks.reserve(S.free.blocks.size());
  if (S.free_stats.kept.size() != static_cast<std::size_t>(Wf.levels()) + 1) S.free_stats.resize(Wf.levels());
  std::int64_t added = 0;
  for (std::int64_t j = 0; j < S.free.block_cols(); ++j) {
    rows_within(A, Wf, column_vertices[static_cast<std::size_t>(j)], rings, mark, frontier, near);
    std::size_t a = 0;
    std::int64_t k = S.free.col_ptr[j];
    const std::int64_t end = S.free.col_ptr[j + 1];
    // Merge the kept rows with the near rows, both ascending.
    while (k < end || a < near.size()) {
      if (a == near.size() || (k < end && S.free.row[k] <= near[a])) {
        if (a < near.size() && S.free.row[k] == near[a]) ++a;
        out.row.push_back(S.free.row[k]);
        out.blocks.insert(out.blocks.end(), S.free.blocks.begin() + 9 * k, S.free.blocks.begin() + 9 * (k + 1));
        ++k;
      } else {
        const std::int32_t i = near[a++];
        out.row.push_back(i);
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) out.blocks.push_back(static_cast<float>(wxi(3 * i + r, 3 * j + c)));
        ++S.free_stats.kept[static_cast<std::size_t>(Wf.level(i))];
        ++added;
      }
    }
    out.col_ptr.push_back(static_cast<std::int64_t>(out.row.size()));
  }
  S.free = std::move(out);
  return added;
}

void add_threshold_errors(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wxi, const SparseGreens& S,
                          const std::vector<bool>& free_column, ColumnErrorSums& sums,
                          Eigen::Ref<Eigen::VectorXd> column_error) {
  require_wavelet_columns(W, wxi, S);
  if (static_cast<std::int64_t>(free_column.size()) != S.free.block_cols() ||
      column_error.size() != S.free.block_cols())
    throw Error(fmt::format("error model: {} column flags and {} errors for {} block columns", free_column.size(),
                            column_error.size(), S.free.block_cols()));
  const Eigen::Index nf = 3 * W.num_free();
  ColumnErrorSums unused;
  Eigen::MatrixXd kept, full;
  for (std::int64_t j = 0; j < S.free.block_cols(); ++j) {
    kept = S.free.column_dense(j);
    W.free().inverse(kept);
    full = wxi.block(0, 3 * j, nf, 3);
    W.free().inverse(full);
    // Every column's own error; eq. 70-71 over the free columns only.
    column_error[j] = std::sqrt((free_column[static_cast<std::size_t>(j)] ? sums : unused).add(full, kept));
  }
}

ThresholdErrorModel threshold_error_model(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wxi,
                                          const SparseGreens& S, const std::vector<bool>& free_column) {
  ThresholdErrorModel m;
  m.column_error.resize(S.free.block_cols());
  ColumnErrorSums sums;
  add_threshold_errors(W, wxi, S, free_column, sums, m.column_error);
  m.rms_error = sums.rms();
  m.max_error = sums.max();
  return m;
}

}  // namespace gf
