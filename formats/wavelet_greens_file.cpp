#include "formats/wavelet_greens_file.h"

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf::formats {

DomainWavelets domain_wavelets(const WaveletGreensFile& w) {
  return DomainWavelets(w.greens.mesh.mesh, *w.greens.mesh.support, w.scheme, w.integrals);
}

void write_wavelet_group(h5::Writer& w, WaveletScheme scheme, LiftingIntegrals integrals,
                         const std::string& transformed) {
  w.create_group("/wavelet");
  w.attr("/wavelet", "scheme", std::string(to_string(scheme)));
  w.attr("/wavelet", "lifting_integrals", std::string(to_string(integrals)));
  w.attr("/wavelet", "transformed", transformed);
}

void read_wavelet_group(const h5::Reader& r, WaveletScheme& scheme, LiftingIntegrals& integrals) {
  try {
    scheme = wavelet_scheme_from_string(r.attr_string("/wavelet", "scheme"));
    integrals = lifting_integrals_from_string(r.attr_string("/wavelet", "lifting_integrals"));
  } catch (const Error& e) {
    throw Error(fmt::format("{}: /wavelet: {}", r.name(), e.what()));
  }
}

void write_wavelet_greens_file(const std::string& path, const WaveletGreensFile& wf, h5::Provenance provenance) {
  provenance.format = wavelet_greens_format;
  provenance.version = wavelet_greens_format_version;
  h5::Writer w(path);
  w.write_provenance(provenance);
  write_greens_groups(w, wf.greens, true);
  write_wavelet_group(w, wf.scheme, wf.integrals,
                      "/greens/xi, /greens/body_force, /greens/responses: W = blockdiag(W_free, W_fixed) on the rows");
  w.write_matrix("/wavelet/reference_max", wf.reference_max);
  w.commit();
}

WaveletGreensFile read_wavelet_greens_file(const std::string& path, bool read_columns_) {
  h5::Reader r(path);
  return read_wavelet_greens(r, read_columns_);
}

WaveletGreensFile read_wavelet_greens(const h5::Reader& r, bool read_columns_) {
  const std::string& path = r.name();
  r.require_format(wavelet_greens_format, wavelet_greens_format_version);
  WaveletGreensFile wf;
  wf.greens = read_greens_groups(r, read_columns_, true);
  if (!r.exists("/wavelet")) throw Error(fmt::format("{}: no /wavelet group", path));
  read_wavelet_group(r, wf.scheme, wf.integrals);
  const std::int64_t c = static_cast<std::int64_t>(wf.greens.column_vertices.size());
  const auto ref = r.read_shape<double>("/wavelet/reference_max", {static_cast<std::uint64_t>(c), 2});
  wf.reference_max = Eigen::Map<const h5::RowMajor<double>>(ref.data(), c, 2);
  if (!wf.reference_max.allFinite() || (c > 0 && wf.reference_max.minCoeff() < 0))
    throw Error(fmt::format("{}: /wavelet/reference_max holds a negative or non-finite value", path));
  return wf;
}

}  // namespace gf::formats
