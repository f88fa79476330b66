// The single-level compressed models, computed from the file structs of formats/ (docs/algorithms.md
// §6-7; paper §4.1-4.6): what gf-wavelet and gf-threshold do between reading and writing.
//
//   gf-greens  --wavelet_transform_model-->  gf-wavelet-greens  --threshold_wavelet_model-->  gf-sparse-greens
//
// and back to dense GFs from either of the first two (read_dense_greens, for gf-hier).
// Rows are in domain order throughout (free vertices, then fixed; formats/gf-greens.md) and
// values E-scaled, as in the files.
#pragma once
#include <string>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/wavelets/surface_wavelets.h"
#include "gf/wavelets/wavelet_threshold.h"

namespace gf {

struct WaveletModelOptions {
  WaveletScheme scheme = WaveletScheme::lifted_linear;  // W of the rows (docs/algorithms.md §6)
  bool float32 = false;  // the file then stores the transformed columns in float32 (reconstruction to ~1e-7)
};

// Ξ~ = W Ξ, B~ = W B and the transformed responses, W = blockdiag(W_free, W_fixed) on the rows of
// `dense` (3n x 3c, 3n x 3 and 3n x k; any of them may be empty), eq. 28-29, with the reference
// maxima max_i ||ξ_ij||_F of the UNtransformed columns (c x 2, free / fixed rows) that §7's
// threshold needs. Lifting integrals: refinable. Throws gf::Error when `dense` has no support.
formats::WaveletGreensFile wavelet_transform_model(formats::GreensFile dense, const WaveletModelOptions& options);

struct SparseModelOptions {
  // paper: the per-level ε rule of eq. 31-33 at `epsilon`; budget: the RMS budget at `rms_target`
  // (gf/wavelets/coefficient_selection.h), `epsilon` unused.
  Selection selection = Selection::paper;
  double epsilon = 0;     // paper: ε >= 0 of the finest level; row level l uses 2^(l-L) ε (docs/algorithms.md §7)
  double rms_target = 0;  // budget: R in [0, 1), the free-free RMS error of eq. 70
  int quantize_bits = 0;  // 0: float32 blocks; 8 or 16: integers with a per-column scale (paper §4.6)
  // Free-row blocks kept whole within this many edge hops of each column's vertex (0: none), so that
  // the capacitance matrices of adjacent constraints stay regular (gf/wavelets/near_field.h).
  int near_field_rings = 4;
};

// The coefficient selection of every column of Ξ~ per domain (threshold_greens, eq. 31-33; or the
// budget, select_budget, which reconstructs the free-free block to check its RMS), the near field
// (keep_near_field) and, with quantize_bits 8 or 16, the quantized kept blocks (the file's `sparse`
// then holds their dequantized values); with the kept / dense block counts of the free columns
// (eq. 72) and the error model of what is stored (threshold_error_model, on the dequantized
// blocks). The result has no xi and no responses; its body force stays B~ = W B, in float64.
// Throws gf::UsageError for quantize_bits not 0, 8 or 16, for ε < 0 or not finite, for R outside
// [0, 1) and for near_field_rings < 0.
formats::SparseGreensFile threshold_wavelet_model(const formats::WaveletGreensFile& wavelet,
                                                  const SparseModelOptions& options);

// The dense GFs of an open gf-greens file, or of a gf-wavelet-greens file transformed back
// (Ξ = W^-1 Ξ~, B = W^-1 B~, responses likewise), columns read. Throws gf::Error for any other
// kind, naming the file and `consumer` (the tool that needs dense GFs), or for a damaged file.
formats::GreensFile read_dense_greens(const h5::Reader& reader, const std::string& consumer);

}  // namespace gf
