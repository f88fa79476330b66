// gf-threshold: a gf-wavelet-greens file -> sparse wavelet GFs (gf-sparse-greens): the block
// threshold with level-dependent tolerances (docs/algorithms.md §7), optionally quantized (paper §4.6).
#include <cmath>
#include <cstdlib>
#include <string>

#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/models/compressed_models.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{
      "Threshold wavelet Green's functions: drop the 3x3 blocks with ||xi~_ij||_F < 2^(l-L) eps max_k ||xi_kj||_F\n"
      "(per column and domain; level-0 blocks always kept) and store the rest by column in float32,\n"
      "or quantized to 8 or 16 bits with a per-column scale, for transmission. Every column also keeps its\n"
      "near field (the free-row blocks within --near-field rings of its vertex), so that contact on many\n"
      "adjacent vertices stays solvable, and the file records each column's measured thresholding error\n"
      "for the runtime's error model.\n\n"
      "Examples:\n"
      "  gf-threshold sphere3.wavelet.h5 --epsilon 0.05 -o sphere3.sparse.h5\n"
      "  gf-threshold rabbit4.wavelet.h5 --epsilon 0.2 --quantize 8 -o rabbit4.q8.sparse.h5\n"
      "  gf-wavelet model.greens.h5 -o - | gf-threshold - --epsilon 0.01 -o model.sparse.h5\n"
      "  gf-stats model.sparse.h5 --against model.greens.h5",
      "gf-threshold"};
  std::string input, output;
  double epsilon = 0;
  int quantize = 0;
  int near_field = gf::SparseModelOptions{}.near_field_rings;
  app.add_option("input", input, "gf-wavelet-greens file ('-' reads stdin)")->required();
  app.add_option("-o,--output", output, "Output gf-sparse-greens file ('-' writes stdout)")->required();
  app.add_option("-e,--epsilon", epsilon, "Threshold eps >= 0 (finest level; each coarser level uses half)")
      ->required()
      ->check(gf::tool::finite_non_negative);
  app.add_option("--quantize", quantize,
                 "Store the kept blocks as 8- or 16-bit integers with a per-column scale (shuffle + deflate)")
      ->check(CLI::IsMember({8, 16}));
  app.add_option("--near-field", near_field,
                 "Keep every free-row block within this many edge rings of each column's vertex (0: none)")
      ->capture_default_str()
      ->check(CLI::Range(0, 16));

  return gf::tool::run(app, argc, argv, [&] {
    gf::h5::Reader reader(input);
    const gf::formats::WaveletGreensFile w = gf::formats::read_wavelet_greens(reader);
    const gf::formats::SparseGreensFile out =
        gf::threshold_wavelet_model(w, {.epsilon = epsilon, .quantize_bits = quantize, .near_field_rings = near_field});

    gf::h5::Provenance prov;
    prov.writer = gf::tool::writer_name("gf-threshold");
    prov.command_line = gf::tool::command_line(argc, argv);
    prov.parameters =
        gf::h5::JsonObject().add("epsilon", epsilon).add("quantize", quantize).add("near_field", near_field).str();
    prov.inputs.emplace_back(input, reader.sha256());
    gf::formats::write_sparse_greens_file(output, out, prov);
    const gf::BlockFigures& ff = out.counts.free_free;
    gf::notice("{}: eps {} ({}): free-free block {} of {} blocks kept, compression {:.4g}; {} blocks in all{}", output,
               epsilon, gf::to_string(out.scheme), ff.kept_blocks, ff.dense_blocks, ff.compression(),
               out.sparse.free.nnz() + out.sparse.fixed.nnz(),
               quantize ? fmt::format(", quantized to {} bits", quantize) : "");
    gf::notice("{}: near field of {} rings: {} blocks; free-free RMS error {:.4g}, MAX error {:.4g} (eq. 70-71)",
               output, near_field, out.error_model.near_field_blocks, out.error_model.rms_error,
               out.error_model.max_error);
  });
}
