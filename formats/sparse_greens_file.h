// The gf-sparse-greens file (formats/gf-sparse-greens.md): thresholded wavelet Green's functions
// as 3x3 blocks compressed by column (CSC-like), float32 or quantized to 8 or 16 bits, with
// everything the simulator needs: the transformed body force B~ = W B, the mesh, the support, the
// material and the wavelet scheme.
#pragma once
#include <cstdint>
#include <string>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/wavelets/near_field.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf::formats {

inline constexpr const char* sparse_greens_format = "gf-sparse-greens";
inline constexpr std::int64_t sparse_greens_format_version = 1;

struct SparseGreensFile {
  GreensFile greens;  // no xi and no responses; body_force holds B~ = W B (float64)
  WaveletScheme scheme = WaveletScheme::lifted_linear;
  LiftingIntegrals integrals = LiftingIntegrals::refinable;
  SparseGreens sparse;    // kept blocks per domain (dequantized when quantized), ε and per-level stats
  int quantize_bits = 0;  // 0: float32 blocks; 8 or 16: `quantized` is what is stored
  QuantizedGreens quantized;
  GreensFigures counts;             // kept / dense blocks of the free-free block and the fixed rows
  ThresholdErrorModel error_model;  // /error_model; absent (not present()) in files of older writers
};

// Made from a wavelet GF file by threshold_wavelet_model() (gf/models/compressed_models.h).

// The library transform of the file's model (mesh, support, scheme).
DomainWavelets domain_wavelets(const SparseGreensFile& s);

void write_sparse_greens_file(const std::string& path, const SparseGreensFile& s, h5::Provenance provenance);
SparseGreensFile read_sparse_greens_file(const std::string& path);
SparseGreensFile read_sparse_greens(const h5::Reader& r);  // the same from an open file

}  // namespace gf::formats
