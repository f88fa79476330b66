// gf-stats: a summary of any gf file; a sparse file's errors and compression against the dense
// GFs; a sweep of error against compression over eps and schemes (CSV). Data on stdout.
#include <filesystem>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "formats/mesh_file.h"
#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/model_stats.h"
#include "tool_main.h"

namespace {
std::int64_t file_bytes(const std::string& path) {
  if (path == "-") return -1;
  std::error_code ec;
  const auto n = std::filesystem::file_size(path, ec);
  return ec ? -1 : static_cast<std::int64_t>(n);
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Summarise a gf file: sizes, counts, the per-level domain sizes (paper Table I); for a sparse GF file\n"
               "its kept blocks and compression and, with --against, its RMS and MAX errors (eq. 70-71) on the\n"
               "free-free block; with --sweep, error against compression for several eps and schemes (CSV).\n"
               "Data goes to stdout.\n\n"
               "Examples:\n"
               "  gf-stats sphere3.mesh.h5\n"
               "  gf-stats rabbit4.sparse.h5 --against rabbit4.greens.h5\n"
               "  gf-stats rabbit4.sparse.h5 --against rabbit4.greens.h5 --json | jq .compression\n"
               "  gf-stats rabbit4.hier.h5 --against rabbit4.greens.h5          # per-level compression and errors\n"
               "  gf-stats rabbit4.greens.h5 --sweep --epsilons 0.01,0.05,0.2 --schemes lifted-linear,linear > fig14.csv",
               "gf-stats"};
  std::string input, against;
  bool json = false, sweep = false;
  std::vector<double> epsilons{0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5};
  std::vector<std::string> schemes{"lifted-linear", "linear", "lifted-butterfly", "butterfly"};
  app.add_option("input", input, "Any gf file ('-' reads stdin)")->required();
  app.add_option("--against", against, "With a gf-sparse-greens or gf-hier-greens input: the dense gf-greens file to measure the "
                                       "errors against (a hierarchy: every level's Xi[l] by the refinement relation)");
  app.add_flag("--json", json, "Machine-readable JSON instead of the text summary (with --sweep: a JSON array)");
  app.add_flag("--sweep", sweep, "With a gf-greens input: threshold at every --epsilons value with every --schemes scheme "
                                 "and write a CSV of errors and compression");
  app.add_option("--epsilons", epsilons, "With --sweep: comma-separated eps values (>= 0)")
      ->delimiter(',')
      ->check(gf::tool::finite_non_negative);
  app.add_option("--schemes", schemes, "With --sweep: comma-separated schemes")
      ->delimiter(',')
      ->check(CLI::IsMember({"lifted-linear", "linear", "lifted-butterfly", "butterfly"}));

  return gf::tool::run(app, argc, argv, [&] {
    if (sweep && !against.empty()) throw gf::UsageError("--sweep and --against do not go together");
    gf::h5::Reader reader(input);
    const std::string kind = reader.format();
    gf::ModelStats s;
    s.file = input;
    s.format = kind;
    s.file_bytes = file_bytes(input);
    s.writer = reader.provenance().writer;

    if (sweep) {
      reader.require_format(gf::formats::greens_format, gf::formats::greens_format_version);
      const gf::formats::GreensFile g = gf::formats::read_greens_groups(reader, true, true);
      std::vector<gf::WaveletScheme> ws;
      for (const auto& name : schemes) ws.push_back(gf::wavelet_scheme_from_string(name));
      const auto rows = gf::sweep_thresholds(g.mesh.mesh, *g.mesh.support, g.xi, g.column_vertices, ws, epsilons);
      fmt::print("{}", json ? gf::sweep_json(rows) : gf::sweep_csv(rows));
      return;
    }
    if (!against.empty() && kind != gf::formats::sparse_greens_format && kind != gf::formats::hier_greens_format)
      throw gf::Error(fmt::format("{}: is a '{}' file, but --against needs a '{}' file or a '{}' file", input, kind,
                                  gf::formats::sparse_greens_format, gf::formats::hier_greens_format));

    if (kind == gf::formats::mesh_format) {
      reader.require_format(kind, gf::formats::mesh_format_version);
      const gf::formats::MeshFile m = gf::formats::read_mesh_groups(reader);
      gf::set_mesh_stats(s, m.mesh, m.support ? &*m.support : nullptr);
    } else if (kind == gf::formats::greens_format || kind == gf::formats::wavelet_greens_format) {
      gf::formats::GreensFile g;
      if (kind == gf::formats::greens_format) {
        reader.require_format(kind, gf::formats::greens_format_version);
        g = gf::formats::read_greens_groups(reader, false, true);
      } else {
        gf::formats::WaveletGreensFile w = gf::formats::read_wavelet_greens(reader, false);
        s.scheme = gf::to_string(w.scheme);
        g = std::move(w.greens);
      }
      gf::set_mesh_stats(s, g.mesh.mesh, &*g.mesh.support);
      s.block_columns = static_cast<std::int64_t>(g.column_vertices.size());
      s.precision = g.float32 ? "float32" : "float64";
      s.body_force = g.body_force.size() > 0;
    } else if (kind == gf::formats::sparse_greens_format) {
      const gf::formats::SparseGreensFile sp = gf::formats::read_sparse_greens(reader);
      gf::set_mesh_stats(s, sp.greens.mesh.mesh, &*sp.greens.mesh.support);
      s.block_columns = static_cast<std::int64_t>(sp.greens.column_vertices.size());
      s.body_force = sp.greens.body_force.size() > 0;
      s.scheme = gf::to_string(sp.scheme);
      s.sparse = true;
      s.epsilon = sp.sparse.epsilon;
      s.quantize_bits = sp.quantize_bits;
      s.nnz = sp.sparse.free.nnz() + sp.sparse.fixed.nnz();
      s.figures = sp.counts;
      if (!against.empty()) {
        gf::h5::Reader dr(against);
        dr.require_format(gf::formats::greens_format, gf::formats::greens_format_version);
        const gf::formats::GreensFile g = gf::formats::read_greens_groups(dr, true, true);
        if (g.row_vertices != sp.greens.row_vertices || g.column_vertices != sp.greens.column_vertices ||
            g.mesh.mesh.V != sp.greens.mesh.mesh.V)
          throw gf::Error(fmt::format("{}: not the Green's functions of {} (different mesh, support or columns)", against, input));
        const gf::DomainWavelets W = gf::formats::domain_wavelets(sp);
        s.figures = gf::compare_with_dense(W, sp.sparse, g.xi, gf::free_columns(g.column_vertices, *g.mesh.support));
        s.against = against;
        s.against_bytes = file_bytes(against);
      }
    } else if (kind == gf::formats::hier_greens_format) {
      const gf::formats::HierGreensFile h = gf::formats::read_hier_greens(reader);
      gf::set_mesh_stats(s, h.greens.mesh.mesh, &*h.greens.mesh.support);
      s.block_columns = static_cast<std::int64_t>(h.greens.column_vertices.size());
      s.body_force = h.greens.body_force.size() > 0;
      s.scheme = gf::to_string(h.scheme);
      s.epsilon = h.epsilon;
      s.quantize_bits = h.quantize_bits;
      s.hier_filter = gf::to_string(h.filter);
      s.hier_storage = h.dense ? "dense-float64" : h.quantize_bits ? fmt::format("quantised-{}", h.quantize_bits) : "float32";
      std::vector<gf::GreensFigures> figures;
      if (against.empty()) {
        figures = gf::formats::hierarchy_figures(h);
      } else {
        gf::h5::Reader dr(against);
        dr.require_format(gf::formats::greens_format, gf::formats::greens_format_version);
        const gf::formats::GreensFile g = gf::formats::read_greens_groups(dr, true, true);
        figures = gf::formats::hierarchy_figures(h, &g, against);
        s.figures.has_errors = true;
        s.against = against;
        s.against_bytes = file_bytes(against);
      }
      for (const gf::formats::HierLevel& lev : h.levels)
        s.hier_levels.push_back({lev.level, static_cast<std::int64_t>(lev.column_vertices.size()), lev.phi_integral.sum(),
                                 figures[static_cast<std::size_t>(lev.level)]});
    } else {
      throw gf::Error(fmt::format("{}: '{}' is not a gf file kind that gf-stats knows (gf-mesh, gf-greens, gf-wavelet-greens, "
                                  "gf-sparse-greens, gf-hier-greens)", input, kind));
    }
    fmt::print("{}", json ? gf::stats_json(s) : gf::stats_text(s));
  });
}
