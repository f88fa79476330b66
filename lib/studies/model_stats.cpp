#include "gf/studies/model_stats.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <optional>
#include <random>

#include <fmt/core.h>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/hier_greens_file.h"
#include "formats/mesh_file.h"
#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/core/error.h"
#include "gf/core/support_sensitivity.h"
#include "gf/models/compressed_models.h"
#include "gf/models/hierarchical_model.h"
#include "gf/models/sampled_errors.h"
#include "gf/wavelets/coefficient_selection.h"

namespace gf {

void set_mesh_stats(ModelStats& s, const MultiresMesh& mesh, const Support* support) {
  s.levels = mesh.levels;
  s.vertices = mesh.num_vertices();
  s.faces = mesh.faces.empty() ? 0 : mesh.faces.back().rows();
  s.level_count = mesh.level_count;
  s.has_support = support != nullptr;
  if (support) {
    s.num_free = support->num_free();
    s.num_fixed = support->num_fixed();
    s.free_level_count = support->level_counts(mesh, false);
    s.fixed_level_count = support->level_counts(mesh, true);
  }
}

double dense_free_free_float32_bytes(const ModelStats& s) {
  return 36.0 * static_cast<double>(s.num_free) * static_cast<double>(s.num_free);
}

std::int64_t file_size_or_unknown(const std::string& path) {
  if (path == "-") return -1;
  std::error_code ec;
  const auto n = std::filesystem::file_size(path, ec);
  return ec ? -1 : static_cast<std::int64_t>(n);
}

namespace {
// What every GF kind shares: the mesh and support, the block columns, whether B is stored.
void set_greens_stats(ModelStats& s, const formats::GreensFile& g) {
  set_mesh_stats(s, g.mesh.mesh, &*g.mesh.support);
  s.block_columns = static_cast<std::int64_t>(g.column_vertices.size());
  s.body_force = g.body_force.size() > 0;
  s.error_estimate = g.error_estimate;
  s.rcond_1 = g.rcond_1;
  s.rim_change = g.rim_change;
  s.rim_vertices = g.rim_vertices;
}

// The error estimate's line of the text summary.
std::string error_estimate_text(const formats::GreensErrorEstimate& e) {
  return fmt::format(
      "discretisation error estimate of level {} (levels {}..{} solved, order {}): free-free {:.4g}, support "
      "{:.4g} (relative RMS of the responses to smooth loads; formats/gf-greens.md)\n",
      e.level, e.coarsest_level, e.level,
      e.order_observed ? fmt::format("observed {:.3g}/{:.3g}", e.order_free_free, e.order_support)
                       : std::string("assumed 1"),
      e.free_free, e.support);
}

std::string error_estimate_json(const std::optional<formats::GreensErrorEstimate>& e) {
  if (!e) return "null";
  // The figures first: an object opening with "level" reads as one of the hierarchy's levels.
  return h5::JsonObject()
      .add("free_free", e->free_free)
      .add("support", e->support)
      .add("level", static_cast<std::int64_t>(e->level))
      .add("coarsest_level", static_cast<std::int64_t>(e->coarsest_level))
      .add("change_free_free", e->change_free_free)
      .add("change_support", e->change_support)
      .add("order_free_free", e->order_free_free)
      .add("order_support", e->order_support)
      .add("order", e->order_observed ? "observed" : "assumed")
      .str();
}

}  // namespace

ModelStats::Difference greens_difference(const formats::GreensFile& g, const formats::GreensFile& reference,
                                         const std::string& name, const std::string& reference_name) {
  if (g.column_vertices != reference.column_vertices || g.row_vertices != reference.row_vertices ||
      g.xi.rows() != reference.xi.rows() || g.xi.cols() != reference.xi.cols() ||
      g.mesh.mesh.num_vertices() != reference.mesh.mesh.num_vertices() ||
      g.mesh.support->fixed != reference.mesh.support->fixed)
    throw Error(fmt::format("{}: not the Green's functions of {}'s model (different mesh, support or columns)", name,
                            reference_name));
  const std::vector<std::uint8_t>& fixed = g.mesh.support->fixed;
  double ff = 0, ff_ref = 0, fx = 0, fx_ref = 0;
  for (std::size_t row = 0; row < g.row_vertices.size(); ++row) {
    const auto r = 3 * static_cast<Eigen::Index>(row);
    const bool is_fixed = fixed[static_cast<std::size_t>(g.row_vertices[row])] != 0;
    for (std::size_t c = 0; c < g.column_vertices.size(); ++c) {
      if (fixed[static_cast<std::size_t>(g.column_vertices[c])]) continue;  // free columns only
      const auto col = 3 * static_cast<Eigen::Index>(c);
      const Eigen::Matrix3d ref = reference.xi.block<3, 3>(r, col);
      const double d2 = (g.xi.block<3, 3>(r, col) - ref).squaredNorm(), r2 = ref.squaredNorm();
      (is_fixed ? fx : ff) += d2;
      (is_fixed ? fx_ref : ff_ref) += r2;
    }
  }
  ModelStats::Difference d;
  const auto relative = [](double d2, double r2) {
    return r2 > 0 ? std::sqrt(d2 / r2) : std::numeric_limits<double>::quiet_NaN();
  };
  d.free_free = relative(ff, ff_ref);
  d.fixed_rows = relative(fx, fx_ref);
  d.body_force = reference.body_force.size() > 0 && g.body_force.size() == reference.body_force.size()
                     ? relative((g.body_force - reference.body_force).squaredNorm(), reference.body_force.squaredNorm())
                     : std::numeric_limits<double>::quiet_NaN();
  return d;
}

namespace {

formats::GreensFile read_against(const std::string& against) {
  const h5::Reader r(against);
  return read_dense_greens(r, "gf-stats --against");
}

void set_sparse_stats(ModelStats& s, const h5::Reader& r, const std::string& against) {
  const formats::SparseGreensFile sp = formats::read_sparse_greens(r);
  set_greens_stats(s, sp.greens);
  s.scheme = to_string(sp.scheme);
  s.sparse = true;
  s.epsilon = sp.sparse.epsilon;
  s.selection = to_string(sp.sparse.selection);
  s.rms_target = sp.sparse.rms_target;
  s.quantize_bits = sp.quantize_bits;
  s.nnz = sp.sparse.free.nnz() + sp.sparse.fixed.nnz();
  s.figures = sp.counts;
  if (against.empty()) return;
  const formats::GreensFile g = read_against(against);
  if (g.row_vertices != sp.greens.row_vertices || g.column_vertices != sp.greens.column_vertices ||
      g.mesh.mesh.V != sp.greens.mesh.mesh.V)
    throw Error(
        fmt::format("{}: not the Green's functions of {} (different mesh, support or columns)", against, r.name()));
  const DomainWavelets W = formats::domain_wavelets(sp);
  s.figures = compare_with_dense(W, sp.sparse, g.xi, free_columns(g.column_vertices, *g.mesh.support));
  s.against = against;
  s.against_bytes = file_size_or_unknown(against);
}

void set_hierarchy_stats(ModelStats& s, const h5::Reader& r, const std::string& against) {
  const formats::HierGreensFile h = formats::read_hier_greens(r);
  set_greens_stats(s, h.greens);
  s.scheme = to_string(h.scheme);
  s.epsilon = h.epsilon;
  s.selection = to_string(h.selection);
  s.rms_target = h.rms_target;
  s.quantize_bits = h.quantize_bits;
  s.hier_filter = to_string(h.filter);
  s.hier_storage = h.dense           ? "dense-float64"
                   : h.quantize_bits ? fmt::format("quantised-{}", h.quantize_bits)
                                     : "float32";
  std::vector<GreensFigures> figures;
  if (against.empty()) {
    figures = hierarchy_figures(h);
  } else {
    const formats::GreensFile g = read_against(against);
    figures = hierarchy_figures(h, &g, against);
    s.figures.has_errors = true;
    s.against = against;
    s.against_bytes = file_size_or_unknown(against);
  }
  for (const formats::HierLevel& lev : h.levels)
    s.hier_levels.push_back({lev.level, static_cast<std::int64_t>(lev.column_vertices.size()), lev.phi_integral.sum(),
                             figures[static_cast<std::size_t>(lev.level)]});
}
}  // namespace

ModelStats::Sampled sample_errors(const formats::SparseGreensFile& sp, const h5::Reader& dense, std::int64_t columns,
                                  std::uint64_t seed) {
  if (columns < 1) throw UsageError(fmt::format("--sample must be at least 1 column, not {}", columns));
  const std::string kind = dense.format();
  formats::GreensFile g;
  std::optional<DomainWavelets> back;  // a wavelet file's columns are transformed: W^-1 per column
  if (kind == formats::greens_format) {
    dense.require_format(kind, formats::greens_format_version);
    g = formats::read_greens_groups(dense, false, true);
  } else if (kind == formats::wavelet_greens_format) {
    formats::WaveletGreensFile w = formats::read_wavelet_greens(dense, false);
    back.emplace(formats::domain_wavelets(w));
    g = std::move(w.greens);
  } else {
    throw Error(fmt::format("{}: is a '{}' file; gf-stats --sample needs dense Green's functions ('{}' or '{}')",
                            dense.name(), kind, formats::greens_format, formats::wavelet_greens_format));
  }
  if (g.row_vertices != sp.greens.row_vertices || g.column_vertices != sp.greens.column_vertices ||
      g.mesh.mesh.V != sp.greens.mesh.mesh.V)
    throw Error(
        fmt::format("{}: not the Green's functions of the model (different mesh, support or columns)", dense.name()));
  const std::vector<std::int64_t> chosen =
      draw_free_columns(free_columns(g.column_vertices, *g.mesh.support), columns, seed);
  const auto rows = static_cast<std::uint64_t>(3 * g.row_vertices.size());
  return sampled_errors(sp, chosen, seed, [&](std::int64_t j) {
    const std::vector<double> v =
        dense.read_slab<double>("/greens/xi", {static_cast<std::uint64_t>(3 * j), 0}, {3, rows});
    Eigen::MatrixXd x = Eigen::Map<const Eigen::MatrixXd>(v.data(), static_cast<Eigen::Index>(rows),
                                                          3);  // dataset rows are the GF columns
    if (back) back->inverse(x);
    return x;
  });
}

ModelStats collect_sampled_stats(const h5::Reader& r, const std::string& against, std::int64_t columns,
                                 std::uint64_t seed) {
  if (r.format() != formats::sparse_greens_format)
    throw Error(fmt::format("{}: is a '{}' file; --sample measures a '{}' model", r.name(), r.format(),
                            formats::sparse_greens_format));
  ModelStats s = collect_stats(r);
  const h5::Reader dense(against);
  s.sampled = sample_errors(formats::read_sparse_greens(r), dense, columns, seed);
  s.against = against;
  s.against_bytes = file_size_or_unknown(against);
  return s;
}

ModelStats collect_stats(const h5::Reader& r, const std::string& against) {
  const std::string kind = r.format();
  ModelStats s;
  s.file = r.name();
  s.format = kind;
  s.file_bytes = file_size_or_unknown(r.name());
  s.writer = r.provenance().writer;
  if (!against.empty() && kind != formats::sparse_greens_format && kind != formats::hier_greens_format &&
      kind != formats::greens_format)
    throw Error(fmt::format("{}: is a '{}' file, but --against needs a '{}', '{}' or '{}' file", r.name(), kind,
                            formats::sparse_greens_format, formats::hier_greens_format, formats::greens_format));
  if (kind == formats::mesh_format) {
    r.require_format(kind, formats::mesh_format_version);
    const formats::MeshFile m = formats::read_mesh_groups(r);
    set_mesh_stats(s, m.mesh, m.support ? &*m.support : nullptr);
  } else if (kind == formats::greens_format || kind == formats::wavelet_greens_format) {
    formats::GreensFile g;
    if (kind == formats::greens_format) {
      r.require_format(kind, formats::greens_format_version);
      g = against.empty() ? formats::read_greens_groups(r, false, true) : read_dense_greens(r, "gf-stats --against");
    } else {
      formats::WaveletGreensFile w = formats::read_wavelet_greens(r, false);
      s.scheme = to_string(w.scheme);
      g = std::move(w.greens);
    }
    set_greens_stats(s, g);
    s.precision = g.float32 ? "float32" : "float64";
    if (!against.empty()) {
      const formats::GreensFile reference = read_against(against);
      s.difference = greens_difference(g, reference, r.name(), against);
      s.against = against;
      s.against_bytes = file_size_or_unknown(against);
    }
  } else if (kind == formats::sparse_greens_format) {
    set_sparse_stats(s, r, against);
  } else if (kind == formats::hier_greens_format) {
    set_hierarchy_stats(s, r, against);
  } else {
    throw Error(
        fmt::format("{}: '{}' is not a gf file kind that gf-stats knows (gf-mesh, gf-greens, gf-wavelet-greens, "
                    "gf-sparse-greens, gf-hier-greens)",
                    r.name(), kind));
  }
  return s;
}

std::vector<SweepRow> sweep_greens_file(const h5::Reader& r, const std::vector<WaveletScheme>& schemes,
                                        const std::vector<double>& epsilons) {
  r.require_format(formats::greens_format, formats::greens_format_version);  // gf-greens only, as gf-stats --sweep says
  const formats::GreensFile g = read_dense_greens(r, "gf-stats --sweep");
  return sweep_selections(g.mesh.mesh, *g.mesh.support, g.xi, g.column_vertices, schemes, epsilons, {});
}

std::vector<SweepRow> sweep_greens_file(const h5::Reader& r, const std::vector<WaveletScheme>& schemes,
                                        const std::vector<double>& epsilons, const std::vector<double>& rms_targets) {
  r.require_format(formats::greens_format, formats::greens_format_version);
  formats::GreensFile g = read_dense_greens(r, "gf-stats --sweep");
  return sweep_selections_in_place(g.mesh.mesh, *g.mesh.support, g.xi, g.column_vertices, schemes, epsilons,
                                   rms_targets);
}

namespace {
std::string bytes_text(std::int64_t b) {
  if (b < 0) return "unknown (stdin)";
  return fmt::format("{} bytes ({:.3f} MB)", b, static_cast<double>(b) / 1e6);
}
std::string ratio(double x) {
  return std::isnan(x) ? std::string("n/a") : std::isfinite(x) ? fmt::format("{:.4g}", x) : std::string("inf");
}
std::string json_ints(const std::vector<std::int64_t>& v) {
  std::string a = "[";
  for (std::size_t i = 0; i < v.size(); ++i) a += fmt::format("{}{}", i ? ", " : "", v[i]);
  return a + "]";
}
std::string json_num(double x) { return std::isfinite(x) ? fmt::format("{}", x) : std::string("null"); }

// A block's figures as JSON keys (formats/gf-sparse-greens.md, "gf-stats --json"); the errors
// null unless measured.
h5::JsonObject& add_block_fields(h5::JsonObject& j, const BlockFigures& b, bool errors) {
  return j.add_raw("rms_error", errors ? json_num(b.rms_error) : "null")
      .add_raw("max_error", errors ? json_num(b.max_error) : "null")
      .add("compression", b.compression())
      .add("kept_blocks", b.kept_blocks)
      .add("dense_blocks", b.dense_blocks)
      .add_raw("kept_per_level", json_ints(b.kept_per_level))
      .add_raw("total_per_level", json_ints(b.total_per_level));
}
std::string block_json(const BlockFigures& b, bool errors) {
  h5::JsonObject j;
  return add_block_fields(j, b, errors).str();
}
}  // namespace

std::string stats_text(const ModelStats& s) {
  std::string t;
  t += fmt::format("file: {} ({}), {}\n", s.file, s.format, bytes_text(s.file_bytes));
  if (!s.writer.empty()) t += fmt::format("written by: {}\n", s.writer);
  t += fmt::format("mesh: {} levels, {} vertices, {} faces at the finest level\n", s.levels, s.vertices, s.faces);
  t += fmt::format("{:>5} {:>9} {:>9}", "level", "vertices", "new");
  if (s.has_support) t += fmt::format(" {:>9} {:>9} {:>9} {:>9}", "free", "new free", "fixed", "new fixed");
  t += "\n";
  for (int l = 0; l <= s.levels && l < static_cast<int>(s.level_count.size()); ++l) {
    auto nw = [l](const std::vector<std::int64_t>& c) { return c[l] - (l ? c[l - 1] : 0); };
    t += fmt::format("{:>5} {:>9} {:>9}", l, s.level_count[l], nw(s.level_count));
    if (s.has_support)
      t += fmt::format(" {:>9} {:>9} {:>9} {:>9}", s.free_level_count[l], nw(s.free_level_count),
                       s.fixed_level_count[l], nw(s.fixed_level_count));
    t += "\n";
  }
  if (s.has_support) {
    t += fmt::format("support: {} free, {} fixed vertices\n", s.num_free, s.num_fixed);
    t += fmt::format("dense free-free GFs: {} x {} blocks of 3x3, {:.3f} MB in float32\n", s.num_free, s.num_free,
                     dense_free_free_float32_bytes(s) / 1e6);
  }
  if (s.block_columns > 0 || s.sparse) {
    t += fmt::format("GF block columns: {} (x 3 columns of {} rows)", s.block_columns, 3 * s.vertices);
    if (!s.sparse) t += fmt::format(", {}", s.precision);
    t += fmt::format(", body force: {}\n", s.body_force ? "yes" : "no");
  }
  const bool estimate_after_errors = s.error_estimate && s.figures.has_errors;
  if (s.error_estimate && !estimate_after_errors) t += error_estimate_text(*s.error_estimate);
  if (!std::isnan(s.rcond_1)) {
    t +=
        fmt::format("conditioning: cond_1 ~ {} (rounding bound cond_1 x eps {}, warns above {:g})",
                    ratio(s.rcond_1 > 0 ? 1.0 / s.rcond_1 : std::numeric_limits<double>::infinity()),
                    ratio(std::numeric_limits<double>::epsilon() / s.rcond_1), SupportConditioning::max_rounding_bound);
    if (!std::isnan(s.rim_change))
      t += fmt::format("; freeing the support's rim ({} vertices) changes the free-free GFs by {} (warns above {:g})",
                       s.rim_vertices, ratio(s.rim_change), SupportConditioning::max_rim_change);
    t += "\n";
  }
  if (s.difference)
    t += fmt::format("against {} ({}): relative Frobenius difference free-free {}, support rows {}, body force {}\n",
                     s.against, bytes_text(s.against_bytes), ratio(s.difference->free_free),
                     ratio(s.difference->fixed_rows), ratio(s.difference->body_force));
  if (!s.scheme.empty()) t += fmt::format("wavelet scheme: {}\n", s.scheme);
  if (s.sparse) {
    const BlockFigures& ff = s.figures.free_free;
    const BlockFigures& fx = s.figures.fixed_rows;
    t += fmt::format("threshold: {}, storage {}\n",
                     s.selection == "budget" ? fmt::format("budget, RMS target {} (cut {})", s.rms_target, s.epsilon)
                                             : fmt::format("epsilon {}", s.epsilon),
                     s.quantize_bits ? fmt::format("quantized to {} bits", s.quantize_bits) : std::string("float32"));
    t += fmt::format("kept blocks: {} in all (free and fixed rows of every column)\n", s.nnz);
    t += fmt::format("free-free block: {} of {} blocks kept, compression {}\n", ff.kept_blocks, ff.dense_blocks,
                     ratio(ff.compression()));
    t += fmt::format("fixed rows: {} of {} blocks kept, compression {}\n", fx.kept_blocks, fx.dense_blocks,
                     ratio(fx.compression()));
    t += fmt::format("{:>5} {:>12} {:>12} {:>9} {:>12} {:>12}\n", "level", "free kept", "free total", "fraction",
                     "fixed kept", "fixed total");
    for (std::size_t l = 0; l < ff.kept_per_level.size(); ++l)
      t += fmt::format("{:>5} {:>12} {:>12} {:>9.4f} {:>12} {:>12}\n", l, ff.kept_per_level[l], ff.total_per_level[l],
                       ff.total_per_level[l]
                           ? static_cast<double>(ff.kept_per_level[l]) / static_cast<double>(ff.total_per_level[l])
                           : 0.0,
                       fx.kept_per_level[l], fx.total_per_level[l]);
    if (s.sampled) {
      const ModelStats::Sampled& m = *s.sampled;
      t += fmt::format("against {} ({}), sampled: {} of {} free columns (seed {})\n", s.against,
                       bytes_text(s.against_bytes), m.columns, m.population, m.seed);
      t += fmt::format("free-free block (eq. 70, sampled): RMS error {:.6g}, 95% interval [{:.6g}, {:.6g}]\n",
                       m.rms_error, m.rms_low, m.rms_high);
      t += fmt::format(
          "free-free block (eq. 71, sampled): MAX error >= {:.6g} (with 95% confidence above the {:.4g}-quantile of "
          "the columns)\n",
          m.max_error, m.max_quantile);
    }
    if (s.figures.has_errors) {
      t += fmt::format("against {} ({})\n", s.against, bytes_text(s.against_bytes));
      t += fmt::format("free-free block (eq. 70-71): RMS error {:.6g}, MAX error {:.6g}\n", ff.rms_error, ff.max_error);
      t += fmt::format("fixed rows: RMS error {:.6g}, MAX error {:.6g}\n", fx.rms_error, fx.max_error);
      if (estimate_after_errors) t += error_estimate_text(*s.error_estimate);
      if (s.file_bytes > 0 && s.against_bytes > 0)
        t += fmt::format("file size ratio: {:.4g} (dense file / sparse file)\n",
                         static_cast<double>(s.against_bytes) / static_cast<double>(s.file_bytes));
    }
  }
  if (!s.hier_levels.empty()) {
    const bool e = s.figures.has_errors;
    t += fmt::format("hierarchy: levels 0..{}, filter {}, storage {}{}\n", s.hier_levels.back().level, s.hier_filter,
                     s.hier_storage,
                     s.hier_storage == "dense-float64" ? std::string()
                     : s.selection == "budget"         ? fmt::format(", budget, RMS target {} per level", s.rms_target)
                                                       : fmt::format(", epsilon {}", s.epsilon));
    t += fmt::format("{:>5} {:>8} {:>12} {:>12} {:>12} {:>11}", "level", "columns", "sum int phi", "free kept",
                     "free dense", "compression");
    if (e) t += fmt::format(" {:>11} {:>11} {:>11}", "RMS error", "MAX error", "fixed RMS");
    t += "\n";
    for (const ModelStats::HierLevel& h : s.hier_levels) {
      const BlockFigures& ff = h.figures.free_free;
      t += fmt::format("{:>5} {:>8} {:>12.6g} {:>12} {:>12} {:>11}", h.level, h.columns, h.phi_integral_sum,
                       ff.kept_blocks, ff.dense_blocks, ratio(ff.compression()));
      if (e)
        t += fmt::format(" {:>11.4g} {:>11.4g} {:>11.4g}", ff.rms_error, ff.max_error, h.figures.fixed_rows.rms_error);
      t += "\n";
    }
    if (e) t += fmt::format("against {} ({})\n", s.against, bytes_text(s.against_bytes));
    if (estimate_after_errors) t += error_estimate_text(*s.error_estimate);
  }
  return t;
}

std::string stats_json(const ModelStats& s) {
  h5::JsonObject j;
  j.add("file", s.file).add("format", s.format).add("file_bytes", s.file_bytes);
  j.add("levels", static_cast<std::int64_t>(s.levels)).add("vertices", s.vertices).add("faces", s.faces);
  j.add_raw("level_vertex_count", json_ints(s.level_count));
  j.add("num_free", s.num_free).add("num_fixed", s.num_fixed);
  j.add_raw("free_level_count", json_ints(s.free_level_count))
      .add_raw("fixed_level_count", json_ints(s.fixed_level_count));
  j.add("dense_free_free_float32_bytes", dense_free_free_float32_bytes(s));
  j.add("block_columns", s.block_columns);
  j.add_raw("scheme", s.scheme.empty() ? "null" : h5::json_quote(s.scheme));
  j.add_raw("error_estimate", error_estimate_json(s.error_estimate));
  if (s.difference)
    j.add_raw("difference", h5::JsonObject()
                                .add_raw("free_free", json_num(s.difference->free_free))
                                .add_raw("fixed_rows", json_num(s.difference->fixed_rows))
                                .add_raw("body_force", json_num(s.difference->body_force))
                                .add_raw("against", h5::json_quote(s.against))
                                .str());
  if (s.sparse) {
    const bool e = s.figures.has_errors;
    j.add("epsilon", s.epsilon).add("quantize_bits", static_cast<std::int64_t>(s.quantize_bits)).add("nnz", s.nnz);
    j.add("selection", s.selection).add_raw("rms_target", s.selection == "budget" ? json_num(s.rms_target) : "null");
    add_block_fields(j, s.figures.free_free, e).add_raw("fixed_rows", block_json(s.figures.fixed_rows, e));
    j.add_raw("against", s.against.empty() ? "null" : h5::json_quote(s.against)).add("against_bytes", s.against_bytes);
    if (s.sampled) {
      const ModelStats::Sampled& m = *s.sampled;
      j.add_raw("sampled", h5::JsonObject()
                               .add("columns", m.columns)
                               .add("population", m.population)
                               .add("seed", static_cast<std::int64_t>(m.seed))
                               .add("rms_error", m.rms_error)
                               .add("rms_ci95_low", m.rms_low)
                               .add("rms_ci95_high", m.rms_high)
                               .add("max_error_lower_bound", m.max_error)
                               .add("max_quantile", m.max_quantile)
                               .str());
    } else {
      j.add_raw("sampled", "null");
    }
  } else {
    for (const char* k : {"epsilon", "rms_error", "max_error", "compression", "kept_blocks", "dense_blocks"})
      j.add_raw(k, "null");
  }
  if (!s.hier_levels.empty()) {
    const bool e = s.figures.has_errors;
    std::string levels = "[";
    for (std::size_t i = 0; i < s.hier_levels.size(); ++i) {
      const ModelStats::HierLevel& h = s.hier_levels[i];
      h5::JsonObject level;
      level.add("level", static_cast<std::int64_t>(h.level))
          .add("columns", h.columns)
          .add("phi_integral_sum", h.phi_integral_sum);
      add_block_fields(level, h.figures.free_free, e).add_raw("fixed_rows", block_json(h.figures.fixed_rows, e));
      levels += (i ? ", " : "") + level.str();
    }
    j.add_raw("hierarchy", h5::JsonObject()
                               .add("filter", s.hier_filter)
                               .add("storage", s.hier_storage)
                               .add_raw("epsilon", s.hier_storage == "dense-float64" ? "null" : json_num(s.epsilon))
                               .add("selection", s.selection)
                               .add_raw("rms_target", s.selection == "budget" ? json_num(s.rms_target) : "null")
                               .add_raw("against", s.against.empty() ? "null" : h5::json_quote(s.against))
                               .add_raw("levels", levels + "]")
                               .str());
  }
  return j.str() + "\n";
}

std::string sweep_csv(const std::vector<SweepRow>& rows) {
  std::string t =
      "scheme,epsilon,kept_blocks,dense_blocks,compression,rms_error,max_error,fixed_kept_blocks,fixed_dense_blocks,"
      "fixed_rms_error,fixed_max_error,stored_bytes_float32,selection,rms_target\n";
  for (const SweepRow& r : rows) {
    const BlockFigures& f = r.figures.free_free;
    const BlockFigures& x = r.figures.fixed_rows;
    t += fmt::format(
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", to_string(r.scheme), r.epsilon, f.kept_blocks, f.dense_blocks,
        json_num(f.compression()), json_num(f.rms_error), json_num(f.max_error), x.kept_blocks, x.dense_blocks,
        json_num(x.rms_error), json_num(x.max_error), r.stored_bytes_float32, to_string(r.selection),
        r.selection == Selection::budget || r.rms_target > 0 ? fmt::format("{}", r.rms_target) : std::string());
  }
  return t;
}

std::string sweep_json(const std::vector<SweepRow>& rows) {
  std::string t = "[";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const SweepRow& r = rows[i];
    const BlockFigures& f = r.figures.free_free;
    // The R of a budget row, or the R a paper row was matched to (sweep_selections).
    const std::string target = r.selection == Selection::budget || r.rms_target > 0 ? json_num(r.rms_target) : "null";
    t += (i ? ",\n " : "") + h5::JsonObject()
                                 .add("scheme", to_string(r.scheme))
                                 .add("selection", to_string(r.selection))
                                 .add("epsilon", r.epsilon)
                                 .add_raw("rms_target", target)
                                 .add("rms_error", f.rms_error)
                                 .add("max_error", f.max_error)
                                 .add("compression", f.compression())
                                 .add("kept_blocks", f.kept_blocks)
                                 .add("dense_blocks", f.dense_blocks)
                                 .add_raw("kept_per_level", json_ints(f.kept_per_level))
                                 .add_raw("fixed_rows", block_json(r.figures.fixed_rows, true))
                                 .add("stored_bytes_float32", r.stored_bytes_float32)
                                 .str();
  }
  return t + "]\n";
}

}  // namespace gf
