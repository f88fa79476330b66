// The hierarchical model of every constraint level, computed from dense GFs (docs/algorithms.md §10;
// paper §6-7, eq. 57-61): what gf-hier does between reading and writing, and the per-level views
// and figures of the result (formats::HierGreensFile, formats/gf-hier-greens.md).
//
// Ξ[l] = Ξ[l+1] H_l level by level (gf/wavelets/hierarchical_greens.h), then per level either
// Ξ~[l] = W Ξ[l] block thresholded at ε like gf-threshold (§6-7) and optionally quantized, or,
// with dense storage, Ξ[l] itself in float64. Rows are all vertices in domain order; values E-scaled.
#pragma once
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/wavelets/hierarchical_greens.h"
#include "gf/wavelets/surface_wavelets.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf {

struct HierarchicalModelOptions {
  WaveletScheme scheme = WaveletScheme::lifted_linear;  // W of every level's rows
  // H_l. Unset: the filter of a gf-precompute --level input (its basis is already that filter's),
  // linear for a finest-level input.
  std::optional<HierarchicalFilter> filter;
  bool dense = false;  // store every Ξ[l] untransformed in float64; epsilon and quantize_bits unused
  Selection selection = Selection::paper;  // sparse storage: the rule of every level (as gf-threshold's)
  double epsilon = 0;     // sparse storage, paper: ε >= 0 of every level (finest rows ε, each coarser row level half)
  double rms_target = 0;  // sparse storage, budget: R in [0, 1) of every level's free-free block
  int quantize_bits = 0;  // sparse storage: 0 (float32 blocks), 8 or 16
};

// The whole hierarchy, levels 0..top, from the dense GFs `dense` (a gf-greens model: the finest
// level's free columns, top = L, or a gf-precompute --level l file's Ξ[l], top = l; see
// free_level_columns). Sparse storage thresholds W Ξ[l] against the reference maxima of the
// untransformed Ξ[l] (the rule of gf-threshold), or with the budget selection reaches RMS R on each
// level's free rows, checked against that level's Ξ[l]. The result's body force is B~ = W B (float64) in
// both storages. `name` names the input in messages.
// Throws gf::UsageError, for sparse storage, for ε < 0 or not finite, R outside [0, 1) and for
// quantize_bits not 0, 8 or 16; gf::Error for a model without support, for a level input whose filter is not
// options.filter (the two bases would mix), and as free_level_columns does.
formats::HierGreensFile build_hierarchical_model(formats::GreensFile dense, const std::string& name,
                                                 const HierarchicalModelOptions& options);

// The dense free columns of a gf-greens model at its level, 3n x 3 n_free (or 3n x 3 count(l)):
// Ξ[L] = the columns of the free vertices (selected from `all` columns, in free-domain order), or
// a gf-precompute --level file's Ξ[l] as stored. Throws gf::Error (naming `name`) when the file
// holds no GF columns or misses a free vertex's column.
Eigen::MatrixXd free_level_columns(const formats::GreensFile& g, const std::string& name);

// One level as the single-level kinds (for code written for them): sparse storage -> a
// SparseGreensFile (greens.column_vertices / level = the level's); dense storage -> a GreensFile
// with xi = Ξ[l] and body_force = B (untransformed: W^-1 B~). Throw gf::Error for the other
// storage and for a level not stored.
formats::SparseGreensFile level_sparse_file(const formats::HierGreensFile& h, int l);
formats::GreensFile level_greens_file(const formats::HierGreensFile& h, int l);

// Per-level figures (index l = 0..top): the kept / dense block counts, and with `against` (a
// dense gf-greens model of the same mesh and support, at a level >= top) the errors eq. 70-71 of
// each level against Ξ[l] computed from it by the refinement relation with the hierarchy's filter.
// Sparse: W^-1 of the kept blocks; dense: the stored Ξ[l]. Throws gf::Error (naming
// `against_name`) for another model, a level input of another filter or a coarser one.
std::vector<GreensFigures> hierarchy_figures(const formats::HierGreensFile& h,
                                             const formats::GreensFile* against = nullptr,
                                             const std::string& against_name = "");

}  // namespace gf
