#include "gf/model_stats.h"

#include <cmath>

#include <fmt/core.h>

#include "formats/hdf5_file.h"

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

namespace {
std::string bytes_text(std::int64_t b) {
  if (b < 0) return "unknown (stdin)";
  return fmt::format("{} bytes ({:.3f} MB)", b, static_cast<double>(b) / 1e6);
}
std::string ratio(double x) { return std::isnan(x) ? std::string("n/a") : std::isfinite(x) ? fmt::format("{:.4g}", x) : std::string("inf"); }
std::string json_ints(const std::vector<std::int64_t>& v) {
  std::string a = "[";
  for (std::size_t i = 0; i < v.size(); ++i) a += fmt::format("{}{}", i ? ", " : "", v[i]);
  return a + "]";
}
std::string json_num(double x) { return std::isfinite(x) ? fmt::format("{}", x) : std::string("null"); }

std::string block_json(const BlockFigures& b, bool errors) {
  return h5::JsonObject()
      .add_raw("rms_error", errors ? json_num(b.rms_error) : "null")
      .add_raw("max_error", errors ? json_num(b.max_error) : "null")
      .add("compression", b.compression())
      .add("kept_blocks", b.kept_blocks)
      .add("dense_blocks", b.dense_blocks)
      .add_raw("kept_per_level", json_ints(b.kept_per_level))
      .add_raw("total_per_level", json_ints(b.total_per_level))
      .str();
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
      t += fmt::format(" {:>9} {:>9} {:>9} {:>9}", s.free_level_count[l], nw(s.free_level_count), s.fixed_level_count[l],
                       nw(s.fixed_level_count));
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
  if (!s.scheme.empty()) t += fmt::format("wavelet scheme: {}\n", s.scheme);
  if (s.sparse) {
    const BlockFigures& ff = s.figures.free_free;
    const BlockFigures& fx = s.figures.fixed_rows;
    t += fmt::format("threshold: epsilon {}, storage {}\n", s.epsilon,
                     s.quantize_bits ? fmt::format("quantised to {} bits", s.quantize_bits) : std::string("float32"));
    t += fmt::format("kept blocks: {} in all (free and fixed rows of every column)\n", s.nnz);
    t += fmt::format("free-free block: {} of {} blocks kept, compression {}\n", ff.kept_blocks, ff.dense_blocks, ratio(ff.compression()));
    t += fmt::format("fixed rows: {} of {} blocks kept, compression {}\n", fx.kept_blocks, fx.dense_blocks, ratio(fx.compression()));
    t += fmt::format("{:>5} {:>12} {:>12} {:>9} {:>12} {:>12}\n", "level", "free kept", "free total", "fraction", "fixed kept",
                     "fixed total");
    for (std::size_t l = 0; l < ff.kept_per_level.size(); ++l)
      t += fmt::format("{:>5} {:>12} {:>12} {:>9.4f} {:>12} {:>12}\n", l, ff.kept_per_level[l], ff.total_per_level[l],
                       ff.total_per_level[l] ? static_cast<double>(ff.kept_per_level[l]) / static_cast<double>(ff.total_per_level[l]) : 0.0,
                       fx.kept_per_level[l], fx.total_per_level[l]);
    if (s.figures.has_errors) {
      t += fmt::format("against {} ({})\n", s.against, bytes_text(s.against_bytes));
      t += fmt::format("free-free block (eq. 70-71): RMS error {:.6g}, MAX error {:.6g}\n", ff.rms_error, ff.max_error);
      t += fmt::format("fixed rows: RMS error {:.6g}, MAX error {:.6g}\n", fx.rms_error, fx.max_error);
      if (s.file_bytes > 0 && s.against_bytes > 0)
        t += fmt::format("file size ratio: {:.4g} (dense file / sparse file)\n",
                         static_cast<double>(s.against_bytes) / static_cast<double>(s.file_bytes));
    }
  }
  if (!s.hier_levels.empty()) {
    const bool e = s.figures.has_errors;
    t += fmt::format("hierarchy: levels 0..{}, filter {}, storage {}{}\n", s.hier_levels.back().level, s.hier_filter, s.hier_storage,
                     s.hier_storage == "dense-float64" ? std::string() : fmt::format(", epsilon {}", s.epsilon));
    t += fmt::format("{:>5} {:>8} {:>12} {:>12} {:>12} {:>11}", "level", "columns", "sum int phi", "free kept", "free dense",
                     "compression");
    if (e) t += fmt::format(" {:>11} {:>11} {:>11}", "RMS error", "MAX error", "fixed RMS");
    t += "\n";
    for (const ModelStats::HierLevel& h : s.hier_levels) {
      const BlockFigures& ff = h.figures.free_free;
      t += fmt::format("{:>5} {:>8} {:>12.6g} {:>12} {:>12} {:>11}", h.level, h.columns, h.phi_integral_sum, ff.kept_blocks,
                       ff.dense_blocks, ratio(ff.compression()));
      if (e) t += fmt::format(" {:>11.4g} {:>11.4g} {:>11.4g}", ff.rms_error, ff.max_error, h.figures.fixed_rows.rms_error);
      t += "\n";
    }
    if (e) t += fmt::format("against {} ({})\n", s.against, bytes_text(s.against_bytes));
  }
  return t;
}

std::string stats_json(const ModelStats& s) {
  h5::JsonObject j;
  j.add("file", s.file).add("format", s.format).add("file_bytes", s.file_bytes);
  j.add("levels", static_cast<std::int64_t>(s.levels)).add("vertices", s.vertices).add("faces", s.faces);
  j.add_raw("level_vertex_count", json_ints(s.level_count));
  j.add("num_free", s.num_free).add("num_fixed", s.num_fixed);
  j.add_raw("free_level_count", json_ints(s.free_level_count)).add_raw("fixed_level_count", json_ints(s.fixed_level_count));
  j.add("dense_free_free_float32_bytes", dense_free_free_float32_bytes(s));
  j.add("block_columns", s.block_columns);
  j.add_raw("scheme", s.scheme.empty() ? "null" : h5::json_quote(s.scheme));
  if (s.sparse) {
    const BlockFigures& ff = s.figures.free_free;
    const bool e = s.figures.has_errors;
    j.add("epsilon", s.epsilon).add("quantize_bits", static_cast<std::int64_t>(s.quantize_bits)).add("nnz", s.nnz);
    j.add_raw("rms_error", e ? json_num(ff.rms_error) : "null").add_raw("max_error", e ? json_num(ff.max_error) : "null");
    j.add("compression", ff.compression()).add("kept_blocks", ff.kept_blocks).add("dense_blocks", ff.dense_blocks);
    j.add_raw("kept_per_level", json_ints(ff.kept_per_level)).add_raw("total_per_level", json_ints(ff.total_per_level));
    j.add_raw("fixed_rows", block_json(s.figures.fixed_rows, e));
    j.add_raw("against", s.against.empty() ? "null" : h5::json_quote(s.against)).add("against_bytes", s.against_bytes);
  } else {
    for (const char* k : {"epsilon", "rms_error", "max_error", "compression", "kept_blocks", "dense_blocks"}) j.add_raw(k, "null");
  }
  if (!s.hier_levels.empty()) {
    const bool e = s.figures.has_errors;
    std::string levels = "[";
    for (std::size_t i = 0; i < s.hier_levels.size(); ++i) {
      const ModelStats::HierLevel& h = s.hier_levels[i];
      const BlockFigures& ff = h.figures.free_free;
      levels += (i ? ", " : "") + h5::JsonObject()
                                      .add("level", static_cast<std::int64_t>(h.level))
                                      .add("columns", h.columns)
                                      .add("phi_integral_sum", h.phi_integral_sum)
                                      .add_raw("rms_error", e ? json_num(ff.rms_error) : "null")
                                      .add_raw("max_error", e ? json_num(ff.max_error) : "null")
                                      .add("compression", ff.compression())
                                      .add("kept_blocks", ff.kept_blocks)
                                      .add("dense_blocks", ff.dense_blocks)
                                      .add_raw("kept_per_level", json_ints(ff.kept_per_level))
                                      .add_raw("total_per_level", json_ints(ff.total_per_level))
                                      .add_raw("fixed_rows", block_json(h.figures.fixed_rows, e))
                                      .str();
    }
    j.add_raw("hierarchy", h5::JsonObject()
                               .add("filter", s.hier_filter)
                               .add("storage", s.hier_storage)
                               .add_raw("epsilon", s.hier_storage == "dense-float64" ? "null" : json_num(s.epsilon))
                               .add_raw("against", s.against.empty() ? "null" : h5::json_quote(s.against))
                               .add_raw("levels", levels + "]")
                               .str());
  }
  return j.str() + "\n";
}

std::string sweep_csv(const std::vector<SweepRow>& rows) {
  std::string t =
      "scheme,epsilon,kept_blocks,dense_blocks,compression,rms_error,max_error,fixed_kept_blocks,fixed_dense_blocks,"
      "fixed_rms_error,fixed_max_error,stored_bytes_float32\n";
  for (const SweepRow& r : rows) {
    const BlockFigures& f = r.figures.free_free;
    const BlockFigures& x = r.figures.fixed_rows;
    t += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}\n", to_string(r.scheme), r.epsilon, f.kept_blocks, f.dense_blocks,
                     json_num(f.compression()), json_num(f.rms_error), json_num(f.max_error), x.kept_blocks, x.dense_blocks,
                     json_num(x.rms_error), json_num(x.max_error), r.stored_bytes_float32);
  }
  return t;
}

std::string sweep_json(const std::vector<SweepRow>& rows) {
  std::string t = "[";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const SweepRow& r = rows[i];
    const BlockFigures& f = r.figures.free_free;
    t += (i ? ",\n " : "") + h5::JsonObject()
                                 .add("scheme", to_string(r.scheme))
                                 .add("epsilon", r.epsilon)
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
