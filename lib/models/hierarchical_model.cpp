#include "gf/models/hierarchical_model.h"

#include <cmath>
#include <cstdint>
#include <utility>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/wavelets/coefficient_selection.h"

namespace gf {

Eigen::MatrixXd free_level_columns(const formats::GreensFile& g, const std::string& name) {
  const int L = g.mesh.mesh.levels;
  const int level = g.level < 0 ? L : g.level;
  if (g.column_vertices.empty() || g.xi.size() == 0)
    throw Error(fmt::format(
        "{}: holds no GF columns (gf-precompute --columns none?); the hierarchy needs the free vertices' columns",
        name));
  if (level < L) return g.xi;  // the reader checked: the columns are K(level) ∩ Λp ascending
  const std::vector<std::int32_t> free = g.mesh.support->free_domain();
  std::vector<std::int32_t> column_of(static_cast<std::size_t>(g.mesh.mesh.num_vertices()), -1);
  for (std::size_t q = 0; q < g.column_vertices.size(); ++q)
    column_of[static_cast<std::size_t>(g.column_vertices[q])] = static_cast<std::int32_t>(q);
  Eigen::MatrixXd out(g.xi.rows(), 3 * static_cast<Eigen::Index>(free.size()));
  for (std::size_t k = 0; k < free.size(); ++k) {
    const std::int32_t q = column_of[static_cast<std::size_t>(free[k])];
    if (q < 0)
      throw Error(
          fmt::format("{}: has no GF column for free vertex {} (the hierarchy needs every free vertex's column: "
                      "gf-precompute --columns free or all)",
                      name, free[k]));
    out.middleCols<3>(3 * static_cast<Eigen::Index>(k)) = g.xi.middleCols<3>(3 * static_cast<Eigen::Index>(q));
  }
  return out;
}

namespace {
// The filter of the hierarchy: the one asked for, else a level input's own (its columns are
// already that filter's basis), else linear.
HierarchicalFilter resolved_filter(const formats::GreensFile& g, const HierarchicalModelOptions& options) {
  if (options.filter) return *options.filter;
  const bool level_input = g.level >= 0 && g.level < g.mesh.mesh.levels;
  return level_input ? g.filter : HierarchicalFilter::linear;
}

// Fills h.levels[top..0] from `cur` = Ξ[top] (3n x 3 count(top)), coarsening one level at a time:
// Ξ[l-1] = Ξ[l] H_{l-1} (eq. 57-61) is taken before Ξ[l] is transformed and thresholded.
void fill_levels(formats::HierGreensFile& h, Eigen::MatrixXd cur, const formats::GreensFile& g,
                 const HierarchicalBasis& H, const DomainWavelets& W) {
  h.levels.resize(static_cast<std::size_t>(h.top_level) + 1);
  for (int l = h.top_level; l >= 0; --l) {
    formats::HierLevel& lev = h.levels[static_cast<std::size_t>(l)];
    lev.level = l;
    lev.column_vertices = H.level_vertices(l);
    lev.phi_integral = H.integrals(l, g.nodal_area);
    Eigen::MatrixXd next;
    if (l > 0) next = H.coarsen(cur, l - 1);
    if (h.dense) {
      lev.xi = std::move(cur);
    } else {
      // The rule of gf-threshold (docs/algorithms.md §7): reference maxima of the untransformed Ξ[l].
      const Eigen::MatrixXd ref = domain_reference_maxima(cur, g.num_free);
      W.forward(cur);
      lev.sparse = h.selection == Selection::budget
                       ? select_budget(W, cur, ref, std::vector<bool>(lev.column_vertices.size(), true),
                                       BudgetOptions{.rms_target = h.rms_target})
                       : threshold_greens(W, cur, ref, h.epsilon);
      if (h.quantize_bits) {
        lev.quantized = quantize_greens(lev.sparse, h.quantize_bits);
        dequantize_greens(lev.quantized, lev.sparse);
      }
      lev.counts = count_figures(W, lev.sparse, std::vector<bool>(lev.column_vertices.size(), true));
    }
    cur = std::move(next);
  }
}
}  // namespace

formats::HierGreensFile build_hierarchical_model(formats::GreensFile g, const std::string& name,
                                                 const HierarchicalModelOptions& options) {
  const bool dense = options.dense;
  const bool budget = !dense && options.selection == Selection::budget;
  if (!dense && !budget && (!(options.epsilon >= 0) || !std::isfinite(options.epsilon)))
    throw UsageError(fmt::format("--epsilon must be a finite number >= 0, not {}", options.epsilon));
  if (budget) check_rms_target(options.rms_target);
  if (!dense && options.quantize_bits != 0 && options.quantize_bits != 8 && options.quantize_bits != 16)
    throw UsageError(fmt::format("--quantize must be 8 or 16, not {}", options.quantize_bits));
  if (!g.mesh.support) throw Error(fmt::format("{}: no support", name));
  const HierarchicalFilter filter = resolved_filter(g, options);
  formats::HierGreensFile h;
  h.scheme = options.scheme;
  h.integrals = LiftingIntegrals::refinable;
  h.filter = filter;
  h.dense = dense;
  h.epsilon = dense || budget ? 0.0 : options.epsilon;
  h.selection = budget ? Selection::budget : Selection::paper;
  h.rms_target = budget ? options.rms_target : 0.0;
  h.quantize_bits = dense ? 0 : options.quantize_bits;
  const int L = g.mesh.mesh.levels;
  h.top_level = g.level < 0 ? L : g.level;
  if (h.top_level < L && g.filter != filter)
    throw Error(fmt::format(
        "{}: holds level-{} hierarchical GFs of the {} filter; coarsening them with the {} filter would mix two bases",
        name, h.top_level, to_string(g.filter), to_string(filter)));
  Eigen::MatrixXd top = free_level_columns(g, name);
  g.xi.resize(0, 0);

  const HierarchicalBasis H(g.mesh.mesh, *g.mesh.support, filter);
  const DomainWavelets W(g.mesh.mesh, *g.mesh.support, options.scheme, h.integrals);
  fill_levels(h, std::move(top), g, H, W);
  g.responses.resize(0, 0);
  if (g.body_force.size() > 0) W.forward(g.body_force);
  g.float32 = false;
  g.column_vertices = h.levels.back().column_vertices;
  g.level = h.top_level;
  g.columns = h.top_level < L ? "hierarchical" : "free";
  g.filter = filter;
  h.greens = std::move(g);
  return h;
}

formats::SparseGreensFile level_sparse_file(const formats::HierGreensFile& h, int l) {
  const formats::HierLevel& lev = h.at(l);
  if (h.dense)
    throw Error(fmt::format("hierarchical GFs: level {} is stored dense (gf-hier --dense), not as sparse blocks", l));
  formats::SparseGreensFile s;
  s.greens = h.greens;
  s.greens.column_vertices = lev.column_vertices;
  s.greens.level = l;
  s.greens.columns = l < h.greens.mesh.mesh.levels ? "hierarchical" : "free";
  s.scheme = h.scheme;
  s.integrals = h.integrals;
  s.sparse = lev.sparse;
  s.quantize_bits = h.quantize_bits;
  s.quantized = lev.quantized;
  s.counts = lev.counts;
  return s;
}

formats::GreensFile level_greens_file(const formats::HierGreensFile& h, int l) {
  const formats::HierLevel& lev = h.at(l);
  if (!h.dense)
    throw Error(fmt::format(
        "hierarchical GFs: level {} is stored as thresholded sparse blocks, not dense (gf-hier --dense)", l));
  formats::GreensFile g = h.greens;
  g.column_vertices = lev.column_vertices;
  g.level = l;
  g.columns = l < h.greens.mesh.mesh.levels ? "hierarchical" : "free";
  g.xi = lev.xi;
  if (g.body_force.size() > 0) formats::domain_wavelets(h).inverse(g.body_force);
  return g;
}

namespace {
// Counts of a dense block of c columns over a domain: every block kept.
BlockFigures dense_counts(const std::vector<std::int64_t>& level_counts, std::int64_t columns) {
  BlockFigures b;
  for (std::size_t l = 0; l < level_counts.size(); ++l) {
    const std::int64_t nw = level_counts[l] - (l ? level_counts[l - 1] : 0);
    b.kept_per_level.push_back(nw * columns);
    b.total_per_level.push_back(nw * columns);
  }
  b.dense_blocks = b.kept_blocks = level_counts.back() * columns;
  return b;
}

// `against` at its level, checked to be the same model as `h` and fine enough to give h's top level.
int checked_against_level(const formats::HierGreensFile& h, const formats::GreensFile& against,
                          const std::string& against_name) {
  const MultiresMesh& mesh = h.greens.mesh.mesh;
  if (against.row_vertices != h.greens.row_vertices || against.mesh.mesh.V != mesh.V ||
      against.mesh.mesh.level_count != mesh.level_count)
    throw Error(
        fmt::format("{}: not the Green's functions of the same model (different mesh or support)", against_name));
  const int a_level = against.level < 0 ? mesh.levels : against.level;
  if (a_level < mesh.levels && against.filter != h.filter)
    throw Error(fmt::format("{}: holds level-{} hierarchical GFs of the {} filter, the hierarchy uses {}", against_name,
                            a_level, to_string(against.filter), to_string(h.filter)));
  if (a_level < h.top_level)
    throw Error(fmt::format("{}: holds level-{} columns, coarser than the hierarchy's top level {}", against_name,
                            a_level, h.top_level));
  return a_level;
}
}  // namespace

std::vector<GreensFigures> hierarchy_figures(const formats::HierGreensFile& h, const formats::GreensFile* against,
                                             const std::string& against_name) {
  const MultiresMesh& mesh = h.greens.mesh.mesh;
  const Support& support = *h.greens.mesh.support;
  std::vector<GreensFigures> out(h.levels.size());
  const DomainWavelets W = formats::domain_wavelets(h);
  for (std::size_t l = 0; l < h.levels.size(); ++l) {
    const formats::HierLevel& lev = h.levels[l];
    if (h.dense) {
      out[l].free_free =
          dense_counts(support.level_counts(mesh, false), static_cast<std::int64_t>(lev.column_vertices.size()));
      out[l].fixed_rows =
          dense_counts(support.level_counts(mesh, true), static_cast<std::int64_t>(lev.column_vertices.size()));
    } else {
      out[l] = lev.counts;
    }
  }
  if (!against) return out;
  const int a_level = checked_against_level(h, *against, against_name);
  const HierarchicalBasis H = formats::hierarchical_basis(h);
  Eigen::MatrixXd cur = H.coarsen(free_level_columns(*against, against_name), a_level, h.top_level);
  const Eigen::Index nf = 3 * h.greens.num_free;
  for (int l = h.top_level; l >= 0; --l) {
    const formats::HierLevel& lev = h.levels[static_cast<std::size_t>(l)];
    const std::vector<bool> all(lev.column_vertices.size(), true);
    GreensFigures& f = out[static_cast<std::size_t>(l)];
    if (h.dense) {
      f.free_free.rms_error = rms_error(cur.topRows(nf), lev.xi.topRows(nf));
      f.free_free.max_error = max_error(cur.topRows(nf), lev.xi.topRows(nf));
      f.fixed_rows.rms_error = rms_error(cur.bottomRows(cur.rows() - nf), lev.xi.bottomRows(cur.rows() - nf));
      f.fixed_rows.max_error = max_error(cur.bottomRows(cur.rows() - nf), lev.xi.bottomRows(cur.rows() - nf));
      f.has_errors = true;
    } else {
      f = compare_with_dense(W, lev.sparse, cur, all);
    }
    if (l > 0) cur = H.coarsen(cur, l - 1);
  }
  return out;
}

}  // namespace gf
