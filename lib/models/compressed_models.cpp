#include "gf/models/compressed_models.h"

#include <utility>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/wavelets/coefficient_selection.h"
#include "gf/wavelets/near_field.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf {

formats::WaveletGreensFile wavelet_transform_model(formats::GreensFile dense, const WaveletModelOptions& options) {
  if (!dense.mesh.support) throw Error("a wavelet GF file needs the mesh's support");
  formats::WaveletGreensFile w;
  w.scheme = options.scheme;
  w.integrals = LiftingIntegrals::refinable;
  const DomainWavelets W(dense.mesh.mesh, *dense.mesh.support, options.scheme, w.integrals);
  // §7 thresholds against the largest physical response of each column: taken before W acts.
  w.reference_max = domain_reference_maxima(dense.xi, dense.num_free);
  if (dense.xi.size() > 0) W.forward(dense.xi);
  if (dense.body_force.size() > 0) W.forward(dense.body_force);
  if (dense.responses.size() > 0) W.forward(dense.responses);
  dense.float32 = options.float32;
  w.greens = std::move(dense);
  return w;
}

formats::SparseGreensFile threshold_wavelet_model(const formats::WaveletGreensFile& wavelet,
                                                  const SparseModelOptions& options) {
  const int bits = options.quantize_bits;
  if (bits != 0 && bits != 8 && bits != 16) throw UsageError(fmt::format("--quantize must be 8 or 16, not {}", bits));
  if (options.near_field_rings < 0)
    throw UsageError(fmt::format("--near-field must be >= 0 rings, not {}", options.near_field_rings));
  formats::SparseGreensFile s;
  s.scheme = wavelet.scheme;
  s.integrals = wavelet.integrals;
  const DomainWavelets W = formats::domain_wavelets(wavelet);
  s.sparse = options.selection == Selection::budget
                 ? select_budget(W, wavelet.greens.xi, wavelet.reference_max,
                                 free_columns(wavelet.greens.column_vertices, *wavelet.greens.mesh.support),
                                 BudgetOptions{.rms_target = options.rms_target})
                 : threshold_greens(W, wavelet.greens.xi, wavelet.reference_max, options.epsilon);
  const std::int64_t near_blocks = keep_near_field(W, wavelet.greens.xi, wavelet.greens.mesh.mesh,
                                                   wavelet.greens.column_vertices, options.near_field_rings, s.sparse);
  s.quantize_bits = bits;
  if (bits) {
    s.quantized = quantize_greens(s.sparse, bits);
    // The simulator runs on what the file holds: the dequantized values, not the float32 blocks.
    dequantize_greens(s.quantized, s.sparse);
  }
  const std::vector<bool> free_column = free_columns(wavelet.greens.column_vertices, *wavelet.greens.mesh.support);
  s.error_model = threshold_error_model(W, wavelet.greens.xi, s.sparse, free_column);
  s.error_model.near_field_rings = options.near_field_rings;
  s.error_model.near_field_blocks = near_blocks;
  s.greens = wavelet.greens;
  s.greens.xi.resize(0, 0);
  s.greens.responses.resize(0, 0);
  s.greens.float32 = false;
  s.counts = count_figures(W, s.sparse, free_column);
  return s;
}

formats::GreensFile read_dense_greens(const h5::Reader& reader, const std::string& consumer) {
  const std::string kind = reader.format();
  if (kind == formats::greens_format) {
    reader.require_format(kind, formats::greens_format_version);
    return formats::read_greens_groups(reader, true, true);
  }
  if (kind != formats::wavelet_greens_format)
    throw Error(fmt::format("{}: is a '{}' file; {} needs dense Green's functions ('{}' from gf-precompute, or '{}')",
                            reader.name(), kind, consumer, formats::greens_format, formats::wavelet_greens_format));
  formats::WaveletGreensFile w = formats::read_wavelet_greens(reader, true);
  const DomainWavelets W = formats::domain_wavelets(w);
  if (w.greens.xi.size() > 0) W.inverse(w.greens.xi);
  if (w.greens.body_force.size() > 0) W.inverse(w.greens.body_force);
  if (w.greens.responses.size() > 0) W.inverse(w.greens.responses);
  return std::move(w.greens);
}

}  // namespace gf
