// Summaries for gf-stats: any gf file's sizes and counts (vertices, faces, the per-level domain
// sizes of paper Table I, GF columns, the dense free-free GF size in float32), a sparse file's
// kept blocks and compression, its errors against the dense GF (eq. 70-72), and sweep tables
// (Fig. 14-15) as text, JSON and CSV.
#pragma once
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/mesh/multires_mesh.h"
#include "gf/mesh/support.h"
#include "gf/models/sampled_errors.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf::h5 {
class Reader;
}

namespace gf {

struct ModelStats {
  std::string file, format, writer;
  std::int64_t file_bytes = -1;  // -1: unknown (stdin)
  // Mesh and domains (every gf kind carries the mesh).
  int levels = 0;
  std::int64_t vertices = 0, faces = 0;
  std::vector<std::int64_t> level_count;  // n_l, cumulative
  bool has_support = false;
  std::int64_t num_free = 0, num_fixed = 0;
  std::vector<std::int64_t> free_level_count, fixed_level_count;  // cumulative, l = 0..L
  // GF kinds.
  std::int64_t block_columns = 0;  // GF block columns stored (0: not a GF file)
  std::string precision;           // of the dense columns
  bool body_force = false;
  // The conditioning check of the reference problem (formats/gf-greens.md): 1 / cond_1 of the
  // factored system (NaN: not a GF file) and the change when the support's rim is freed (NaN:
  // not stored).
  double rcond_1 = std::numeric_limits<double>::quiet_NaN();
  double rim_change = std::numeric_limits<double>::quiet_NaN();
  std::int64_t rim_vertices = 0;
  std::string scheme;  // wavelet and sparse kinds
  // The discretisation-error estimate the GF file carries (gf-precompute), if any.
  std::optional<formats::GreensErrorEstimate> error_estimate;
  // Sparse kind.
  bool sparse = false;
  double epsilon = 0;
  std::string selection = "paper";  // the rule of a sparse or hierarchy file ("paper" or "budget")
  double rms_target = 0;            // budget: R
  int quantize_bits = 0;
  std::int64_t nnz = 0;   // all kept blocks (free and fixed rows)
  GreensFigures figures;  // counts; errors when compared against a dense GF
  std::string against;    // the dense file compared against, if any
  std::int64_t against_bytes = -1;
  // Sampled errors against the dense file (--sample K): instead of the whole comparison.
  using Sampled = SampledErrors;  // gf/models/sampled_errors.h
  std::optional<Sampled> sampled;
  // A gf-greens file against another solve of the same model (a gf-greens file; gf-precompute
  // --solver hmatrix against the dense LU, say): relative Frobenius differences
  // ||Ξ - Ξ_ref||_F / ||Ξ_ref||_F over the free rows of the free columns (the free-free block), over
  // the fixed rows (support tractions), and of B (NaN without it).
  struct Difference {
    double free_free = 0, fixed_rows = 0, body_force = 0;
  };
  std::optional<Difference> difference;
  // Hierarchy kind (gf-hier-greens): one entry per stored level l = 0..top, its hierarchical GF
  // columns' figures (the free-free block: free rows x the level's columns; eq. 70-72).
  struct HierLevel {
    int level = 0;
    std::int64_t columns = 0;
    double phi_integral_sum = 0;  // Σ_k ∫φ[l,k] (length²)
    GreensFigures figures;
  };
  std::vector<HierLevel> hier_levels;  // empty: not a hierarchy
  std::string hier_filter, hier_storage;
};

// The summary of an open gf file of any kind (gf-mesh, gf-greens, gf-wavelet-greens,
// gf-sparse-greens, gf-hier-greens). With `against` for a gf-sparse-greens or gf-hier-greens
// file: the errors (eq. 70-71) against the dense GFs of that file, a gf-greens file or a
// gf-wavelet-greens file read as dense (read_dense_greens); for a gf-greens file: the Difference
// from that file's GFs (both held in memory). Throws gf::Error naming the file for
// another kind, an `against` file of another kind or of another model, or a damaged file.
ModelStats collect_stats(const h5::Reader& file, const std::string& against = "");

// The errors of a gf-sparse-greens model (eq. 70-71, free-free block) on `columns` of its free block
// columns drawn at random (seeded: the same draw every run) and read alone from `dense` (a
// gf-greens file, or a gf-wavelet-greens file transformed back column by column), so that memory
// stays at one column: the error statistics of a model whose dense GFs do not fit in memory. The draw
// and the estimators are gf/models/sampled_errors.h's (as gf-precompute --sample-errors measures
// them). Throws gf::Error for a `dense` file of another kind or model and gf::UsageError for
// `columns` < 1 (more than C takes all C).
ModelStats::Sampled sample_errors(const formats::SparseGreensFile& model, const h5::Reader& dense, std::int64_t columns,
                                  std::uint64_t seed);
// collect_stats() of a gf-sparse-greens file with sampled errors against `against`.
ModelStats collect_sampled_stats(const h5::Reader& file, const std::string& against, std::int64_t columns,
                                 std::uint64_t seed);

// The threshold sweep of a gf-greens file (Fig. 14-15): every scheme at every ε. Throws gf::Error
// naming the file for another kind.
std::vector<SweepRow> sweep_greens_file(const h5::Reader& file, const std::vector<WaveletScheme>& schemes,
                                        const std::vector<double>& epsilons);
// The same with the budget selection too (gf/wavelets/coefficient_selection.h): the paper's rule at
// every ε of `epsilons`, then the budget at every R of `rms_targets` and beside it the paper's rule
// at the ε whose RMS is R, per scheme (sweep_selections_in_place: one copy of the GFs in memory).
std::vector<SweepRow> sweep_greens_file(const h5::Reader& file, const std::vector<WaveletScheme>& schemes,
                                        const std::vector<double>& epsilons, const std::vector<double>& rms_targets);

// The size of the file at `path` in bytes; -1 for "-" (stdin) or a file that cannot be measured.
std::int64_t file_size_or_unknown(const std::string& path);

// Fills the mesh and domain fields.
void set_mesh_stats(ModelStats& s, const MultiresMesh& mesh, const Support* support);
// Dense free-free GF in float32: 9 * 4 * n_free^2 bytes (the paper's Table I "size" column).
double dense_free_free_float32_bytes(const ModelStats& s);

// The Difference of `g` from `reference`, two solves of one model. Throws gf::Error when they are
// not of the same mesh, support and columns (`name` and `reference_name` in the message).
ModelStats::Difference greens_difference(const formats::GreensFile& g, const formats::GreensFile& reference,
                                         const std::string& name, const std::string& reference_name);

// The text summary; a file with an error estimate prints it after the compression errors (or
// after the GF columns when there are none), so the two errors are read together.
std::string stats_text(const ModelStats& s);
// One JSON object (one line); keys in formats/gf-sparse-greens.md ("gf-stats --json"), and
// "error_estimate" (formats/gf-greens.md "Error estimate") or null.
std::string stats_json(const ModelStats& s);

// Sweep tables: one row per (scheme, selection, ε or R), free-free figures plus the fixed rows'
// errors; the CSV's last two columns are `selection` and `rms_target` (budget rows: R; paper rows
// matched to a budget's R: that R; other paper rows: empty).
std::string sweep_csv(const std::vector<SweepRow>& rows);
std::string sweep_json(const std::vector<SweepRow>& rows);

}  // namespace gf
