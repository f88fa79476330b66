// gf-wavelet: a gf-greens file -> its wavelet GFs (gf-wavelet-greens): every GF column, and the body
// force, transformed per domain (free rows with the free-domain transform, fixed rows with the
// fixed-domain one).
#include <string>

#include "formats/greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/models/compressed_models.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{
      "Wavelet-transform the Green's functions of a model: each GF column (and the body force) per domain,\n"
      "Xi~ = W Xi with W = blockdiag(W_free, W_fixed); rows (columns of Xi) are not transformed.\n\n"
      "Examples:\n"
      "  gf-wavelet sphere3.greens.h5 -o sphere3.wavelet.h5\n"
      "  gf-wavelet rabbit4.greens.h5 --scheme lifted-butterfly -o rabbit4.wavelet.h5\n"
      "  gf-precompute model.mesh.h5 -o - | gf-wavelet - -o - | gf-threshold - --epsilon 0.05 -o model.sparse.h5",
      "gf-wavelet"};
  std::string input, output, scheme = "lifted-linear";
  bool float32 = false;
  app.add_option("input", input, "gf-greens file ('-' reads stdin)")->required();
  app.add_option("-o,--output", output, "Output gf-wavelet-greens file ('-' writes stdout)")->required();
  app.add_option("--scheme", scheme, "Wavelet scheme: lifted-linear (default), linear, lifted-butterfly, butterfly")
      ->check(CLI::IsMember({"lifted-linear", "linear", "lifted-butterfly", "butterfly"}));
  app.add_flag("--float32", float32,
               "Store the transformed columns in float32 (half the size; reconstruction then to ~1e-7)");

  return gf::tool::run(app, argc, argv, [&] {
    const gf::WaveletScheme s = gf::wavelet_scheme_from_string(scheme);
    gf::h5::Reader reader(input);
    reader.require_format(gf::formats::greens_format, gf::formats::greens_format_version);
    gf::formats::GreensFile dense = gf::formats::read_greens_groups(reader, true, true);
    const std::int64_t columns = dense.xi.cols();
    const gf::formats::WaveletGreensFile out =
        gf::wavelet_transform_model(std::move(dense), {.scheme = s, .float32 = float32});

    gf::h5::Provenance prov;
    prov.writer = gf::tool::writer_name("gf-wavelet");
    prov.command_line = gf::tool::command_line(argc, argv);
    prov.parameters = gf::h5::JsonObject()
                          .add("scheme", scheme)
                          .add("lifting_integrals", gf::to_string(out.integrals))
                          .add("float32", float32)
                          .str();
    prov.inputs.emplace_back(input, reader.sha256());
    gf::formats::write_wavelet_greens_file(output, out, prov);
    gf::notice("{}: {} GF columns transformed ({}, {} free + {} fixed rows)", output, columns, scheme,
               out.greens.num_free, static_cast<std::int64_t>(out.greens.row_vertices.size()) - out.greens.num_free);
  });
}
