// gf-threshold: a gf-wavelet-greens file -> sparse wavelet GFs (gf-sparse-greens): the RMS budget
// (gf/wavelets/coefficient_selection.h) or the paper's block threshold with level-dependent tolerances
// (docs/algorithms.md §7), optionally quantized (paper §4.6).
#include <cmath>
#include <cstdlib>
#include <string>

#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/models/compressed_models.h"
#include "gf/wavelets/coefficient_selection.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{
      "Threshold wavelet Green's functions: keep a subset of the 3x3 blocks of xi~ = W xi and store them by column\n"
      "in float32, or quantized to 8 or 16 bits with a per-column scale, for transmission. Two selection rules:\n"
      "  budget (the default, --rms-target R): drop the blocks of least synthesis-weighted norm over the whole "
      "matrix,\n"
      "    every level included, until the free-free RMS error (eq. 70) is R, checked by reconstruction, while no\n"
      "    column's largest block error exceeds a cap relative to its largest response (eq. 71);\n"
      "  paper (--epsilon E): the paper's rule, eq. 31-33: drop ||xi~_ij||_F < 2^(l-L) E max_k ||xi_kj||_F per\n"
      "    column and domain, level-0 blocks always kept.\n"
      "--epsilon alone selects the paper's rule (as before the budget existed), --rms-target alone the budget.\n"
      "Every column also keeps its near field (the free-row blocks within --near-field rings of its vertex), so\n"
      "that contact on many adjacent vertices stays solvable, and the file records each column's measured\n"
      "thresholding error for the runtime's error model.\n\n"
      "Examples:\n"
      "  gf-threshold sphere3.wavelet.h5 --rms-target 0.05 -o sphere3.sparse.h5\n"
      "  gf-threshold sphere3.wavelet.h5 --epsilon 0.05 -o sphere3.paper.sparse.h5      # the paper's rule\n"
      "  gf-threshold rabbit4.wavelet.h5 --selection paper --epsilon 0.2 --quantize 8 -o rabbit4.q8.sparse.h5\n"
      "  gf-wavelet model.greens.h5 -o - | gf-threshold - --rms-target 0.02 -o model.sparse.h5\n"
      "  gf-stats model.sparse.h5 --against model.greens.h5",
      "gf-threshold"};
  std::string input, output, selection;
  double epsilon = 0, rms_target = 0;
  int quantize = 0;
  int near_field = gf::SparseModelOptions{}.near_field_rings;
  app.add_option("input", input, "gf-wavelet-greens file ('-' reads stdin)")->required();
  app.add_option("-o,--output", output, "Output gf-sparse-greens file ('-' writes stdout)")->required();
  app.add_option("--selection", selection,
                 "Selection rule: budget (default; needs --rms-target) or paper (needs --epsilon). Not given: "
                 "the rule of the flag given")
      ->check(CLI::IsMember({"paper", "budget"}));
  auto* eps_opt = app.add_option("-e,--epsilon", epsilon,
                                 "The paper's rule: threshold eps >= 0 (finest level; each coarser level uses half)")
                      ->check(gf::tool::finite_non_negative);
  auto* rms_opt = app.add_option("--rms-target", rms_target,
                                 "The budget: free-free RMS error R in [0, 1) to reach (eq. 70; 0 keeps every block)");
  app.add_option("--quantize", quantize,
                 "Store the kept blocks as 8- or 16-bit integers with a per-column scale (shuffle + deflate)")
      ->check(CLI::IsMember({8, 16}));
  app.add_option("--near-field", near_field,
                 "Keep every free-row block within this many edge rings of each column's vertex (0: none)")
      ->capture_default_str()
      ->check(CLI::Range(0, 16));

  return gf::tool::run(app, argc, argv, [&] {
    const gf::Selection sel = gf::resolve_selection(selection, eps_opt->count() > 0, rms_opt->count() > 0);
    if (sel == gf::Selection::budget) gf::check_rms_target(rms_target);
    gf::h5::Reader reader(input);
    const gf::formats::WaveletGreensFile w = gf::formats::read_wavelet_greens(reader);
    const gf::formats::SparseGreensFile out = gf::threshold_wavelet_model(w, {.selection = sel,
                                                                              .epsilon = epsilon,
                                                                              .rms_target = rms_target,
                                                                              .quantize_bits = quantize,
                                                                              .near_field_rings = near_field});

    gf::h5::Provenance prov;
    prov.writer = gf::tool::writer_name("gf-threshold");
    prov.command_line = gf::tool::command_line(argc, argv);
    // The paper's parameters as they always were, plus the near field; the budget's with its cut.
    prov.parameters =
        sel == gf::Selection::paper
            ? gf::h5::JsonObject().add("epsilon", epsilon).add("quantize", quantize).add("near_field", near_field).str()
            : gf::h5::JsonObject()
                  .add("selection", "budget")
                  .add("rms_target", rms_target)
                  .add("cut", out.sparse.epsilon)
                  .add("quantize", quantize)
                  .add("near_field", near_field)
                  .str();
    prov.inputs.emplace_back(input, reader.sha256());
    gf::formats::write_sparse_greens_file(output, out, prov);
    const gf::BlockFigures& ff = out.counts.free_free;
    const std::string rule = sel == gf::Selection::paper
                                 ? fmt::format("eps {}", epsilon)
                                 : fmt::format("budget R {} (cut {:.4g})", rms_target, out.sparse.epsilon);
    gf::notice("{}: {} ({}): free-free block {} of {} blocks kept, compression {:.4g}; {} blocks in all{}", output,
               rule, gf::to_string(out.scheme), ff.kept_blocks, ff.dense_blocks, ff.compression(),
               out.sparse.free.nnz() + out.sparse.fixed.nnz(),
               quantize ? fmt::format(", quantized to {} bits", quantize) : "");
    gf::notice("{}: near field of {} rings: {} blocks; free-free RMS error {:.4g}, MAX error {:.4g} (eq. 70-71)",
               output, near_field, out.error_model.near_field_blocks, out.error_model.rms_error,
               out.error_model.max_error);
  });
}
