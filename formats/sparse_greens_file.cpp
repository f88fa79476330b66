#include "formats/sparse_greens_file.h"

#include <cmath>

#include <fmt/core.h>

#include "formats/sparse_block_group.h"
#include "formats/threshold_error_group.h"
#include "gf/core/error.h"

namespace gf::formats {

DomainWavelets domain_wavelets(const SparseGreensFile& s) {
  return DomainWavelets(s.greens.mesh.mesh, *s.greens.mesh.support, s.scheme, s.integrals);
}

void write_sparse_greens_file(const std::string& path, const SparseGreensFile& s, h5::Provenance provenance) {
  provenance.format = sparse_greens_format;
  provenance.version = sparse_greens_format_version;
  h5::Writer w(path);
  w.write_provenance(provenance);
  write_greens_groups(w, s.greens, false, false);
  write_wavelet_group(w, s.scheme, s.integrals, "/sparse (the kept blocks of W Xi), /greens/body_force (W B)");
  w.create_group("/sparse");
  write_sparse_block_group(w, "/sparse", s.sparse, s.quantize_bits, s.quantized, s.counts, s.greens.mesh.mesh.levels,
                           StorageAttributes::in_group);
  if (s.error_model.present()) write_threshold_error_group(w, s.error_model);
  w.commit();
}

SparseGreensFile read_sparse_greens_file(const std::string& path) {
  h5::Reader r(path);
  return read_sparse_greens(r);
}

SparseGreensFile read_sparse_greens(const h5::Reader& r) {
  const std::string& path = r.name();
  r.require_format(sparse_greens_format, sparse_greens_format_version);
  SparseGreensFile s;
  s.greens = read_greens_groups(r, false, false);
  if (!r.exists("/wavelet") || !r.exists("/sparse")) throw Error(fmt::format("{}: no /wavelet or /sparse group", path));
  read_wavelet_group(r, s.scheme, s.integrals);
  const std::int64_t n = s.greens.mesh.mesh.num_vertices(), nf = s.greens.num_free;
  const std::int64_t c = static_cast<std::int64_t>(s.greens.column_vertices.size());
  const int L = s.greens.mesh.mesh.levels;
  s.sparse.scheme = s.scheme;
  s.sparse.epsilon = r.attr_double("/sparse", "epsilon");
  if (!(s.sparse.epsilon >= 0) || !std::isfinite(s.sparse.epsilon))
    throw Error(fmt::format("{}: /sparse epsilon is {}", path, s.sparse.epsilon));
  s.quantize_bits = static_cast<int>(r.attr_int("/sparse", "quantize_bits"));
  if (s.quantize_bits != 0 && s.quantize_bits != 8 && s.quantize_bits != 16)
    throw Error(fmt::format("{}: /sparse quantize_bits is {} (0, 8 or 16)", path, s.quantize_bits));
  read_sparse_block_group(r, "/sparse", SparseBlockShape{n, nf, c, L}, s.quantize_bits, s.sparse, s.quantized);
  // The counts follow from the blocks; they need the domains' levels.
  const DomainWavelets W = domain_wavelets(s);
  s.counts = count_figures(W, s.sparse, free_columns(s.greens.column_vertices, *s.greens.mesh.support));
  s.error_model = read_threshold_error_group(r, c);
  return s;
}

}  // namespace gf::formats
