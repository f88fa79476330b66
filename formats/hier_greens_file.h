// The gf-hier-greens file (formats/gf-hier-greens.md): the hierarchical Green's functions Ξ[l] of
// every constraint level l = 0..top (top = L for a finest input, the finest level included), each
// stored like a gf-sparse-greens file's columns (wavelet transformed per domain, Ξ~[l] = W Ξ[l],
// block thresholded at ε, float32 or quantized), or, with dense storage, untransformed in float64
// (for exactness tests of the hierarchical CMA). With each level: its column vertices K(l) ∩ Λp
// and the integrals ∫φ[l,k] of its hierarchical basis functions (docs/algorithms.md §10).
//
// Column q of level l belongs to the level-l free vertex column_vertices[q], and
// column_vertices = the first count(l) free vertices (ascending), so a vertex v's column index is
// its free-domain local index (Support::free_domain() position) at every level it belongs to.
// Rows are all vertices in domain order (free, then fixed), as in gf-greens. Values E-scaled.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/wavelets/hierarchical_greens.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf::formats {

inline constexpr const char* hier_greens_format = "gf-hier-greens";
inline constexpr std::int64_t hier_greens_format_version = 1;

struct HierLevel {
  int level = 0;
  std::vector<std::int32_t> column_vertices;  // c_l = |K(l) ∩ Λp|, ascending
  Eigen::VectorXd phi_integral;               // c_l: ∫φ[l,k] (length², finest nodal areas)
  // Sparse storage (dense == false): the kept blocks of Ξ~[l] = W Ξ[l] per domain (dequantized
  // when quantized), with ε and per-level stats; `counts` = kept / dense blocks of the free-free
  // block (n_free x c_l) and of the fixed rows.
  SparseGreens sparse;
  QuantizedGreens quantized;  // with quantize_bits 8 or 16
  GreensFigures counts;
  // Dense storage (dense == true): Ξ[l] itself, 3n x 3c_l, untransformed, float64.
  Eigen::MatrixXd xi;
};

struct HierGreensFile {
  // /mesh, /support, /material, /greens as in gf-sparse-greens: no xi, no responses;
  // body_force = B~ = W B (float64) in BOTH storages; column_vertices and level = the top level's.
  GreensFile greens;
  WaveletScheme scheme = WaveletScheme::lifted_linear;  // W (rows)
  LiftingIntegrals integrals = LiftingIntegrals::refinable;
  HierarchicalFilter filter = HierarchicalFilter::linear;  // H_l (columns)
  bool dense = false;  // storage: dense float64 Ξ[l] instead of thresholded W Ξ[l]
  double epsilon = 0;  // sparse storage, paper selection: ε (budget: 0; each level holds its own cut)
  Selection selection = Selection::paper;  // sparse storage
  double rms_target = 0;                   // sparse storage, budget selection: R of every level
  int quantize_bits = 0;                   // sparse storage: 0 (float32 blocks), 8 or 16
  int top_level = 0;                       // the finest level stored (L for a finest input)
  std::vector<HierLevel> levels;           // levels[l] for l = 0..top_level

  const HierLevel& at(int l) const;  // throws gf::Error naming the range for a level not stored
};

// Made from dense GFs by build_hierarchical_model() (gf/models/hierarchical_model.h), which
// also has the per-level views and figures.

// The library transform of the file's rows and its hierarchical basis (mesh, support, scheme, filter).
DomainWavelets domain_wavelets(const HierGreensFile& h);
HierarchicalBasis hierarchical_basis(const HierGreensFile& h);

void write_hier_greens_file(const std::string& path, const HierGreensFile& h, h5::Provenance provenance);
HierGreensFile read_hier_greens_file(const std::string& path);
// From an open file; refuses other kinds with a message that the file holds no hierarchy.
HierGreensFile read_hier_greens(const h5::Reader& r);

}  // namespace gf::formats
