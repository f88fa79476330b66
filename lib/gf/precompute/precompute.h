// Precomputing a model (gf-precompute): the Green's functions of the reference problem of a
// gf-mesh file's finest mesh and support (docs/algorithms.md §2-4), by the collocation BEM (one dense
// LU, one solve per GF column; paper §3-4) or the FEM on a TetGen mesh of the interior (one sparse
// Cholesky, multi-right-hand-side solves; docs/algorithms.md §4 last paragraph), as the content of a
// gf-greens file: rows in domain order, E-scaled units, the discretisation record
// (gf/precompute/discretisation.h). With a level l < L, only the hierarchical columns of level l
// (docs/algorithms.md §10, paper §7.3).
//
// The memory is planned before anything is allocated: the solver's own prediction, plus the row
// reorder buffer and HDF5's conversion buffers; the run is refused above the limit.
#pragma once
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "formats/mesh_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/bem/bem_hmatrix.h"
#include "gf/core/greens_functions.h"
#include "gf/core/material.h"
#include "gf/fem/fem_greens_functions.h"
#include "gf/fem/fem_materials.h"
#include "gf/fem/tet_mesh.h"
#include "gf/models/compressed_models.h"
#include "gf/models/sampled_errors.h"
#include "gf/wavelets/hierarchical_greens.h"

namespace gf {

enum class PrecomputeMethod { bem, fem };

// The discretisation-error estimate (gf/precompute/error_estimate.h): automatic (every normal run
// with L >= 1 whose level L - 1 can be solved), required (refused where it cannot be made), off.
enum class ErrorEstimateMode { automatic, required, off };

struct PrecomputeOptions {
  Material material{1.0, 0.3};  // the reference E (any pressure unit: the file is E-scaled) and ν
  PrecomputeMethod method = PrecomputeMethod::bem;
  GreensColumns columns = GreensColumns::free_nodes;
  bool body_force = true;  // the body-force (gravity) sensitivity B
  // Given specified-value fields (3n x k, E-scaled, vertex order): their responses are stored too.
  Eigen::MatrixXd specified;
  // 0 <= level < L: only the 3 |K(level) ∩ free| hierarchical columns of that level, in the basis
  // of `filter` (columns must be free_nodes); -1 or L: the nodal columns (the normal run).
  int level = -1;
  HierarchicalFilter filter = HierarchicalFilter::linear;
  bool float32 = false;  // store the GFs in float32
  ErrorEstimateMode error_estimate = ErrorEstimateMode::automatic;
  int threads = 0;  // assembly, LAPACK and solve threads (0: all cores)
  // The BEM's solver: the dense LU, or the hierarchical-matrix H-LU (gf/bem/bem_hmatrix.h; the
  // error estimate's coarse levels use it too). The FEM refuses the latter.
  BemSolver solver = BemSolver::dense_lu;
  HMatrixOptions hmatrix;
  // Refuse a run predicted to need more than this (bytes); none: the machine's available memory.
  std::optional<std::int64_t> max_memory_bytes;
  std::string max_memory_name = "the memory limit";  // how messages name max_memory_bytes (a tool: its flag)
  bool progress = false;                             // progress bars on stderr
  std::string name = "mesh";                         // for messages: the mesh file
  // FEM only: the tetrahedral mesh (an unset max_volume is resolved from the finest mesh's mean
  // edge length, resolve_tet_options(), and the discretisation record holds the bound used and
  // `max_volume_from`); the base material (default: isotropic with `material`) and the regions
  // that override it (later ones win). Moduli in the unit of material.youngs_modulus.
  TetMeshOptions tets;
  std::optional<FemMaterial> base_material;
  std::vector<MaterialRegion> material_regions;
};

struct PrecomputeResult {
  formats::GreensFile greens;      // the gf-greens content, with its discretisation record
  std::int64_t planned_bytes = 0;  // the memory plan made before the run (the FEM also checks its own, with the factor)
  std::optional<FemStatistics> fem;      // the FEM's mesh, factor and timing figures
  double error_estimate_seconds = 0;     // the coarse solves of the error estimate (0: none made)
  std::optional<HMatrixReport> hmatrix;  // the hierarchical-matrix solver's figures (none: dense LU, FEM)
};

// "free", "all", "none" (the gf-greens `columns` attribute; "hierarchical" is for level < L).
std::string to_string(GreensColumns columns);
GreensColumns greens_columns_from_string(const std::string& text);  // throws gf::UsageError

// Computes the GFs of `mesh`'s reference problem (`options.specified` is moved from). Throws
// gf::Error for a mesh without a support, a level outside -1..L, a predicted memory above the
// limit, and as compute_greens_functions() / compute_fem_greens_functions() (gf::UsageError for
// hierarchical columns other than the free ones, bad materials or tetrahedral mesh options), and
// as error_estimate_wanted() for the error estimate (greens.error_estimate when made).
PrecomputeResult precompute(formats::MeshFile mesh, PrecomputeOptions options);

// The streamed compression (gf-precompute --epsilon / --rms-target): the compressed model written
// directly, never the dense GFs. The BEM system is assembled and factored once; then the GF columns
// are solved `batch_columns` block columns at a time (their right-hand sides integrated per batch,
// StreamedGreensFunctions), each batch put in domain order and given to the compression
// (StreamedSparseModel: the paper's rule per batch; the budget over a scratch file). The result is
// the gf-sparse-greens content that gf-precompute | gf-wavelet | gf-threshold (float64 files) makes
// with the same options, bit for bit. Peak memory: the system, one batch and the kept blocks.
// One process's part of a run whose block columns are shared among processes (gf-precompute under
// mpirun, gf/cluster/): what it sends to the first process, which absorbs the parts in rank order.
struct CompressedPart {
  StreamedModelPart model;                // its columns' kept blocks, counts, error terms, near field
  StreamedGreensFunctions::Share solves;  // its solves' rim-change sums, columns and H-LU residual
  std::vector<Eigen::MatrixXd> sampled;   // the drawn columns among its own, ascending (as solved)
};
// The processes of such a run. Every process factors the system itself (the factor must fit on one
// node: dense LU or H-LU) and solves, transforms and thresholds the contiguous block columns of its
// rank (share_of) of every model it makes; the first gathers the others' parts into the models and
// writes them. A rank sends its parts in the order it makes them: precompute_compressed() one part;
// precompute_compressed_hierarchy() level L's, the finest model's (with finest_model), then levels
// L - 1 .. 0, then one with its solves' figures; rank 0 asks for them in the same order, rank by
// rank. The transport is the caller's (MPI in gf::cluster), so that gf::precompute links no MPI. The
// models equal the one-process run's bit for bit; the rim change agrees to round-off (its sums run in
// another order).
struct ProcessShare {
  int rank = 0, ranks = 1;
  std::function<void(CompressedPart&&)> send;  // rank > 0: hands its part to rank 0
  std::function<CompressedPart(int)> receive;  // rank 0: the part of rank r, asked for r = 1 .. ranks - 1 in order
};
// Block columns [first, first + count) of `columns` that rank `rank` of `ranks` solves: whole batches
// of `batch` columns, contiguous, as many batches each as can be, the first ranks taking the
// remainder, so that every rank's batches are the ones a single process solves (a coarse level's
// batch sums its fields over the batch's vertices: other batches would round differently). Throws
// gf::Error unless 0 <= rank < ranks and batch >= 1.
ColumnRange share_of(Eigen::Index columns, int rank, int ranks, Eigen::Index batch = 1);

struct StreamedCompressionOptions {
  StreamedModelOptions model;        // scheme, selection, quantization, near field, scratch directory
  std::int64_t batch_columns = 256;  // GF block columns (3 scalar columns each) solved at a time, >= 1
  // > 0: the finest model's errors measured on this many of its free block columns (SampledErrors,
  // the draw of gf-stats --sample with `sample_seed`, so the same figures as gf-stats --sample against
  // the dense GFs): the drawn columns are kept as solved (memory: 72 n bytes each) and compared with
  // the model once it is selected. For models whose dense GFs are never written.
  std::int64_t sample_columns = 0;
  std::uint64_t sample_seed = 1;
  // precompute_compressed_hierarchy(): also the finest level's compressed model as
  // precompute_compressed() writes it (near field, error model), from the same solves.
  bool finest_model = false;
  // This process's share of a run over several processes (none: all of it). The paper's rule only
  // (the budget's cut is global). On ranks > 0 the result has no model.
  const ProcessShare* share = nullptr;
};
struct CompressedPrecomputeResult {
  formats::SparseGreensFile sparse;
  std::int64_t planned_bytes = 0;  // the memory plan, the kept blocks aside
  GreensTimings timings;           // assembly (A and every batch's right-hand sides), LU, solves
  double compression_seconds = 0;  // reordering, transform, selection, near field, quantization, error model
  double error_estimate_seconds = 0;
  std::optional<HMatrixReport> hmatrix;
  std::optional<SampledErrors> sampled;  // with sample_columns > 0
};
// Throws as precompute(); gf::Error for a batch below 1, a negative sample, a method other than the BEM, a level below
// the finest, no GF columns, caller right-hand sides (a compressed model keeps no responses), and
// for a scratch file its directory cannot hold or a write to it that fails.
CompressedPrecomputeResult precompute_compressed(formats::MeshFile mesh, PrecomputeOptions options,
                                                 const StreamedCompressionOptions& compression);
// The hierarchy of every constraint level written the same way (gf-precompute --hierarchy): the
// gf-hier-greens content that gf-hier makes of the dense finest GFs with the same options, without
// ever holding them. Level L's columns are solved as above; each coarser level's Ξ[l] is solved
// directly as the responses to its hierarchical traction fields (docs/algorithms.md §10, paper
// §7.3), a batch of fields at a time (StreamedGreensFunctions::solve_fields), instead of
// Ξ[l+1] H_l: equal to it to round-off (the thresholds see the same columns to about 1e-9, so the
// kept sets agree up to blocks at the cut). Every level is thresholded as gf-hier does (no near
// field). One factorisation serves every level; the solves add about a third to level L's.
struct CompressedHierarchyResult {
  formats::HierGreensFile hierarchy;
  std::int64_t planned_bytes = 0;
  GreensTimings timings;
  double compression_seconds = 0;
  double error_estimate_seconds = 0;
  std::optional<HMatrixReport> hmatrix;
  // With finest_model: the finest level's model, equal to precompute_compressed()'s for the same
  // options (its timings are the whole run's); its `sampled` with sample_columns > 0.
  std::optional<CompressedPrecomputeResult> finest;
};
// Throws as precompute_compressed(), and gf::Error for columns other than the free ones and for a
// sample without finest_model (the sample measures the finest model).
CompressedHierarchyResult precompute_compressed_hierarchy(formats::MeshFile mesh, PrecomputeOptions options,
                                                          const StreamedCompressionOptions& compression);

// The streamed run's figures as one JSON object (--timings-json): vertices, free, gf_columns,
// assembly/factor/solve/compression seconds, predicted_bytes, kept_blocks, error_estimate_seconds,
// peak_resident_bytes (the process's peak so far: the run's, when called at its end);
// with a sample then gf-stats --sample's figures with the prefix sampled_: sampled_columns,
// sampled_population, sampled_seed, sampled_rms_error, sampled_rms_ci95_low, sampled_rms_ci95_high,
// sampled_max_error_lower_bound, sampled_max_quantile;
// with the hierarchical-matrix solver then hmatrix_epsilon, hmatrix_dense_entries,
// hmatrix_assembled_entries, hmatrix_factor_entries, hmatrix_entries_seconds, solved_columns,
// max_residual (as precompute_timings_json()).
std::string compressed_timings_json(const CompressedPrecomputeResult& result);

// The run's figures as one JSON object (gf-precompute --timings-json): vertices, free, gf_columns,
// assembly/factor/solve seconds, predicted_bytes; FEM runs first "method": "fem", tetrahedra,
// nodes, factor_nonzeros, factor_peak_bytes and mesh_seconds; error_estimate_seconds (the coarse
// solves, 0 without an estimate), peak_resident_bytes; the hierarchical-matrix solver's figures as above. Times in
// seconds.
std::string precompute_timings_json(const PrecomputeResult& result);

// The specified-value fields of an HDF5 file's dataset /specified, shape (k, 3n) (gf-precompute
// --rhs), as 3n x k, and the file's SHA-256. Throws gf::Error naming `path` for another shape.
struct SpecifiedFields {
  Eigen::MatrixXd fields;
  std::string sha256;
};
SpecifiedFields read_specified_fields(const std::string& path, std::int64_t num_vertices);

}  // namespace gf
