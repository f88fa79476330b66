// The gf-wavelet-greens file (formats/gf-wavelet-greens.md): a gf-greens file whose GF columns
// (and body force and responses) are wavelet transformed per domain, Ξ~ = W Ξ, B~ = W B, with the
// scheme recorded and the reference maxima of the untransformed columns that thresholding needs.
//
// Also the /wavelet group's attributes, shared with gf-sparse-greens and gf-hier-greens.
#pragma once
#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "gf/wavelets/surface_wavelets.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf::formats {

inline constexpr const char* wavelet_greens_format = "gf-wavelet-greens";
inline constexpr std::int64_t wavelet_greens_format_version = 1;

struct WaveletGreensFile {
  GreensFile greens;  // xi, body_force, responses hold W·(...) (rows in domain order); the rest as in gf-greens
  WaveletScheme scheme = WaveletScheme::lifted_linear;
  LiftingIntegrals integrals = LiftingIntegrals::refinable;
  Eigen::MatrixXd reference_max;  // c x 2: max_i ||ξ_ij||_F of the untransformed block column j, free / fixed rows
};

// Made from dense GFs by wavelet_transform_model() (gf/models/compressed_models.h).

// The library transform of a wavelet file's model (mesh, support, scheme).
DomainWavelets domain_wavelets(const WaveletGreensFile& w);

// The /wavelet group's attributes, shared by the kinds that store wavelet coefficients: the
// scheme, the lifting integrals and `transformed` (what the file holds transformed, for a reader).
// Reading throws gf::Error "<file>: /wavelet: ..." for a name it does not know.
void write_wavelet_group(h5::Writer& w, WaveletScheme scheme, LiftingIntegrals integrals,
                         const std::string& transformed);
void read_wavelet_group(const h5::Reader& r, WaveletScheme& scheme, LiftingIntegrals& integrals);

void write_wavelet_greens_file(const std::string& path, const WaveletGreensFile& w, h5::Provenance provenance);
WaveletGreensFile read_wavelet_greens_file(const std::string& path, bool read_columns = true);
WaveletGreensFile read_wavelet_greens(const h5::Reader& r, bool read_columns = true);  // from an open file

}  // namespace gf::formats
