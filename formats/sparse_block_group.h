// One group of thresholded wavelet GF blocks in HDF5: the /sparse group of a gf-sparse-greens file
// and each /hierarchy/level_<l> group of a gf-hier-greens file (formats/gf-sparse-greens.md,
// "/sparse"; formats/gf-hier-greens.md). The kept 3x3 blocks of both domains merged into one
// CSC-like matrix over all rows in domain order, as float32 or as offset-binary 8- or 16-bit
// integers with a per-column scale, with the threshold's ε and per-level counts as attributes.
#pragma once
#include <cstdint>
#include <string>

#include "formats/hdf5_file.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf::formats {

// Where a group's storage ("storage", "quantize_bits") is recorded. gf-sparse-greens records it in
// its one /sparse group; gf-hier-greens records it once in /hierarchy, for every level alike, so
// its level groups omit it. Both layouts are format version 1 and stay as they are.
enum class StorageAttributes { in_group, in_parent };

// The "storage" attribute's value for thresholded blocks: "float32" (quantize_bits 0),
// "quantised-8" or "quantised-16".
const char* sparse_storage_name(int quantize_bits);

// The shape a group must have: `block_rows` = n (all vertices), `num_free` = n_free (rows below it
// are free, the rest fixed), `block_cols` = c columns, `levels` = L (the per-level counts hold L + 1).
struct SparseBlockShape {
  std::int64_t block_rows = 0;
  std::int64_t num_free = 0;
  std::int64_t block_cols = 0;
  int levels = 0;
};

// Writes `sparse` (its ε, per-level stats and kept blocks; for a selection other than paper also its
// `selection` and `rms_target`) into the existing group `group`, with the
// kept / dense figures `counts`. With quantize_bits 8 or 16, the integers of `quantized` are
// stored instead of the float32 blocks (shuffle + deflate). `levels` = L.
void write_sparse_block_group(h5::Writer& w, const std::string& group, const SparseGreens& sparse, int quantize_bits,
                              const QuantizedGreens& quantized, const GreensFigures& counts, int levels,
                              StorageAttributes storage);

// Reads the per-level stats and the blocks of `group` into `sparse` (free and fixed domains),
// and with quantize_bits 8 or 16 the integers into `quantized` and their dequantized values into
// `sparse`; the `selection` and `rms_target` attributes into sparse.selection / rms_target (absent:
// paper, 0). The caller reads and checks ε and the storage first (they differ between the kinds);
// sparse.epsilon and sparse.scheme are left as they are. Throws gf::Error naming the file and
// group for stats of the wrong length, column pointers that do not start at 0 or decrease, rows
// out of range or not ascending, values not finite, integers beyond ±qmax, negative scales, an unknown
// selection and an rms_target outside [0, 1).
void read_sparse_block_group(const h5::Reader& r, const std::string& group, const SparseBlockShape& shape,
                             int quantize_bits, SparseGreens& sparse, QuantizedGreens& quantized);

}  // namespace gf::formats
