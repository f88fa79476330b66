// gf-hier: dense Green's functions -> the hierarchical GFs of every constraint level in one model
// file (gf-hier-greens): Ξ[l] = Ξ[l+1] H_l (docs/algorithms.md §10), each level wavelet transformed
// and block thresholded like the finest one (§6-7), or stored dense in float64 (--dense).
#include <string>

#include "formats/hier_greens_file.h"
#include "gf/models/compressed_models.h"
#include "gf/models/hierarchical_model.h"
#include "gf/wavelets/coefficient_selection.h"
#include "tool_main.h"

namespace {
// Verbose: each level's columns (and kept blocks); always: one line for the whole hierarchy.
void report(const std::string& output, const gf::formats::HierGreensFile& out, const std::string& scheme,
            const std::string& rule) {
  for (const gf::formats::HierLevel& lev : out.levels) {
    if (out.dense)
      gf::detail("level {}: {} columns", lev.level, lev.column_vertices.size());
    else
      gf::detail("level {}: {} columns, free-free block {} of {} blocks kept, compression {:.4g}, cut {:.4g}",
                 lev.level, lev.column_vertices.size(), lev.counts.free_free.kept_blocks,
                 lev.counts.free_free.dense_blocks, lev.counts.free_free.compression(), lev.sparse.epsilon);
  }
  std::string columns;
  for (const auto& lev : out.levels) columns += fmt::format(" {}", lev.column_vertices.size());
  gf::notice("{}: levels 0..{} ({} filter, {}{}), columns per level:{}", output, out.top_level,
             gf::to_string(out.filter), scheme, out.dense ? ", dense float64" : ", " + rule, columns);
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Hierarchical Green's functions: from the free vertices' GF columns Xi[L], compute Xi[l] = Xi[l+1] H_l\n"
      "for every level l = L-1..0 (H_l: interpolating Linear or Butterfly subdivision on the free domain), wavelet\n"
      "transform each level's columns (rows are transformed: Xi~[l] = W Xi[l]), select their blocks like gf-threshold\n"
      "(the budget --rms-target R, or the paper's rule --epsilon E), and store the whole hierarchy, the finest level "
      "included, in one model file.\n\n"
      "Examples:\n"
      "  gf-hier rabbit4.greens.h5 --rms-target 0.05 -o rabbit4.hier.h5       # the budget: 5% RMS on every level\n"
      "  gf-hier rabbit4.greens.h5 --epsilon 0.05 -o rabbit4.paper.hier.h5    # the paper's rule\n"
      "  gf-hier rabbit4.greens.h5 --epsilon 0.2 --filter butterfly --scheme lifted-butterfly --quantize 8 -o "
      "r.hier.h5\n"
      "  gf-hier sphere3.greens.h5 --dense -o sphere3.dense.hier.h5      # unthresholded float64, for exactness tests\n"
      "  gf-precompute dragon3.mesh.h5 --level 0 -o d0.greens.h5 && gf-hier d0.greens.h5 --epsilon 0.05 -o d0.hier.h5\n"
      "  gf-stats rabbit4.hier.h5 --against rabbit4.greens.h5",
      "gf-hier"};
  std::string input, output, scheme = "lifted-linear", filter;  // no --filter: linear, or a --level input's own
  std::string selection;
  double epsilon = -1, rms_target = 0;
  int quantize = 0;
  bool dense = false;
  app.add_option(
         "input", input,
         "gf-greens file with the free vertices' columns, or a gf-wavelet-greens file of one ('-' reads stdin); "
         "a gf-precompute --level l file gives levels 0..l")
      ->required();
  app.add_option("-o,--output", output, "Output gf-hier-greens file ('-' writes stdout)")->required();
  app.add_option("--selection", selection,
                 "Selection rule of every level, as gf-threshold's: budget (default; needs --rms-target) or paper "
                 "(needs --epsilon). Not given: the rule of the flag given")
      ->check(CLI::IsMember({"paper", "budget"}));
  auto* eps_opt = app.add_option("-e,--epsilon", epsilon,
                                 "The paper's rule: threshold eps >= 0 of every level (finest rows use eps, each "
                                 "coarser row level half)")
                      ->check(gf::tool::finite_non_negative);
  auto* rms_opt = app.add_option("--rms-target", rms_target,
                                 "The budget: RMS error R in [0, 1) of every level's free-free block (eq. 70, "
                                 "checked against that level's dense Xi[l]; 0 keeps every block)");
  app.add_option("--filter", filter,
                 "Hierarchical subdivision H_l: linear (default) or butterfly (default for a gf-precompute "
                 "--level input: its own filter)")
      ->check(CLI::IsMember({"linear", "butterfly"}));
  app.add_option("--scheme", scheme,
                 "Wavelet scheme of the rows: lifted-linear (default), linear, lifted-butterfly, butterfly")
      ->check(CLI::IsMember({"lifted-linear", "linear", "lifted-butterfly", "butterfly"}));
  app.add_option("--quantize", quantize, "Store the kept blocks as 8- or 16-bit integers with a per-column scale")
      ->check(CLI::IsMember({8, 16}));
  app.add_flag("--dense", dense,
               "Store every level's Xi[l] untransformed and unthresholded in float64 (no --epsilon, no --quantize)");

  return gf::tool::run(app, argc, argv, [&] {
    const bool eps_given = eps_opt->count() > 0, rms_given = rms_opt->count() > 0;
    if (dense && (eps_given || rms_given || quantize || !selection.empty()))
      throw gf::UsageError(
          "--dense stores every block in float64: no --selection, --epsilon, --rms-target or --quantize");
    gf::Selection sel = gf::Selection::paper;
    if (!dense) {
      if (!eps_given && !rms_given && selection.empty())
        throw gf::UsageError(
            "--epsilon is required for the paper's rule, --rms-target R for the budget (the default selection); or "
            "--dense for the unthresholded hierarchy");
      sel = gf::resolve_selection(selection, eps_given, rms_given);
      if (sel == gf::Selection::budget) gf::check_rms_target(rms_target);
    }
    gf::HierarchicalModelOptions options;
    options.scheme = gf::wavelet_scheme_from_string(scheme);
    if (!filter.empty()) options.filter = gf::hierarchical_filter_from_string(filter);
    options.dense = dense;
    options.selection = sel;
    options.epsilon = epsilon;
    options.rms_target = rms_target;
    options.quantize_bits = quantize;
    gf::h5::Reader reader(input);
    const gf::formats::HierGreensFile out =
        gf::build_hierarchical_model(gf::read_dense_greens(reader, "gf-hier"), input, options);

    gf::h5::Provenance prov;
    prov.writer = gf::tool::writer_name("gf-hier");
    prov.command_line = gf::tool::command_line(argc, argv);
    gf::h5::JsonObject params;
    params.add("filter", gf::to_string(out.filter)).add("scheme", scheme).add("dense", dense);
    if (!dense && sel == gf::Selection::paper) params.add("epsilon", epsilon).add("quantize", quantize);
    if (!dense && sel == gf::Selection::budget)
      params.add("selection", "budget").add("rms_target", rms_target).add("quantize", quantize);
    prov.parameters = params.str();
    prov.inputs.emplace_back(input, reader.sha256());
    gf::formats::write_hier_greens_file(output, out, prov);
    report(output, out, scheme,
           sel == gf::Selection::paper ? fmt::format("eps {}", epsilon) : fmt::format("budget R {}", rms_target));
  });
}
