// Green's functions of the reference boundary value problem by collocation BEM
// (docs/algorithms.md §3, §4; paper eq. 7, 10): v = Ξ vbar + B β. The result's units and block
// layout are those of gf/core/greens_functions.h.
//
// Inputs: a closed triangle mesh (lengths in model units), per-vertex fixed flags (Λu = fixed,
// Λp = free), a material.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "gf/bem/bem_assembly.h"
#include "gf/bem/bem_hmatrix.h"
#include "gf/core/dense_lu.h"
#include "gf/core/greens_functions.h"
#include "gf/core/material.h"
#include "gf/core/support_sensitivity.h"
#include "gf/core/tri_mesh.h"

namespace gf {

struct GreensOptions {
  BemAssemblyOptions assembly;  // quadrature, assembly threads, progress
  int blas_threads = 0;         // LU / solve threads (0 = OpenBLAS default)
  // The dense LU (LAPACK), or the hierarchical-matrix H-LU (bem_hmatrix.h) with its options: A is
  // then never dense, and the result carries its HMatrixReport (rcond_1 is not estimated: NaN).
  BemSolver solver = BemSolver::dense_lu;
  HMatrixOptions hmatrix;
};

// Throws gf::UsageError for a bad material, gf::Error for a bad mesh (validate_bem_mesh), a
// support of the wrong size or fixing no vertex (rigid motions would make A singular), or a
// `specified` matrix of the wrong height; with the hierarchical-matrix solver, as HMatrixLU and for
// a solve whose sampled residual exceeds the options' bound. A support fixing every vertex is allowed (no free
// columns; B then holds the support tractions of a clamped body).
GreensFunctions compute_greens_functions(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed,
                                         const Material& material, const GreensRequest& request = {},
                                         const GreensOptions& options = {});

// Memory the computation allocates, predicted before it allocates anything (so a tool can refuse
// above a limit). The output matrices are the right-hand sides solved in place.
struct GreensMemory {
  std::int64_t system_bytes = 0;     // A, factored in place, and its pivots (H-matrix solver: A's diagonal
                                     // blocks and the residual rows; the H-matrix is reported, not predicted)
  std::int64_t rhs_bytes = 0;        // R's requested columns, R·specified, B: become the output
  std::int64_t workspace_bytes = 0;  // per-thread assembly rows, particular solution data
  std::int64_t input_bytes = 0;      // the caller's `specified` matrix
  std::int64_t total() const { return system_bytes + rhs_bytes + workspace_bytes + input_bytes; }
};
GreensMemory predict_greens_memory(std::int64_t num_vertices, std::int64_t num_fixed, GreensColumns columns,
                                   std::int64_t num_specified, bool body_force, const GreensOptions& options = {});

// compute_greens_functions() one batch of GF columns at a time (gf-precompute's streamed
// compression): the system A is assembled and factored once, with the body force, the specified
// fields and the conditioning check's rim columns; then each solve() integrates the batch's block
// columns of R alone (assemble_r_columns) and solves them. Only A and one batch are in memory.
// Every value equals compute_greens_functions()'s (the same integrals, the same LU); the rim change
// sums the same terms batch by batch (round-off apart). Throws as compute_greens_functions().
class BemFactor;  // the factored A: dense LU or H-LU (bem_greens_functions.cpp)

class StreamedGreensFunctions {
 public:
  StreamedGreensFunctions(const TriMesh& mesh, std::vector<std::uint8_t> fixed, const Material& material,
                          const GreensRequest& request, const GreensOptions& options = {});
  ~StreamedGreensFunctions();
  StreamedGreensFunctions(const StreamedGreensFunctions&) = delete;
  StreamedGreensFunctions& operator=(const StreamedGreensFunctions&) = delete;

  // The vertices of the block columns, ascending (request.columns).
  const std::vector<std::int32_t>& column_nodes() const { return out_.column_nodes; }
  Eigen::Index block_columns() const { return static_cast<Eigen::Index>(out_.column_nodes.size()); }
  // Block columns [first, first + count) of Ξ: 3n x 3 count, vertex-ordered rows, E-scaled. Throws
  // gf::Error for a range outside [0, block_columns()).
  Eigen::MatrixXd solve(Eigen::Index first, Eigen::Index count);
  // A^-1 R S for specified fields that vanish outside `nodes` (assemble_r_products;
  // `fields_at_nodes` 3|nodes| x k): 3n x k, vertex-ordered rows. The responses to a batch of
  // hierarchical traction fields (docs/algorithms.md §10), equal to compute_greens_functions()'s
  // responses to them to round-off.
  Eigen::MatrixXd solve_fields(const std::vector<std::int32_t>& nodes,
                               const Eigen::Ref<const Eigen::MatrixXd>& fields_at_nodes);
  // The result without xi: B, the responses, rcond_1 and, once every block column has been solved
  // exactly once, the rim change (NaN otherwise); timings: assembly (A's and the batches' column
  // integrals), factor, solve (the batches' and the others' solves).
  GreensFunctions finish();

  // When processes share the block columns (MPI ranks, each solving its own with its own factor):
  // what this process's solve() calls add to finish()'s figures, and another process's, merged here,
  // so that finish() gives the figures of all the solves (the rim change, the H-LU's solved
  // right-hand sides and largest sampled residual).
  struct Share {
    RimReleaseChange::Sums rim;         // zero when there is no rim check
    Eigen::Index solved_columns = 0;    // block columns solved by solve()
    std::int64_t right_hand_sides = 0;  // scalar columns solved by solve() and solve_fields()
    double hmatrix_max_residual = 0;    // the largest sampled residual of the H-LU's solves (0: dense)
  };
  Share share() const;
  void merge_share(const Share& other);

 private:
  TriMesh mesh_;
  std::vector<std::uint8_t> fixed_;
  GreensOptions options_;
  std::unique_ptr<BemFactor> factor_;
  GreensFunctions out_;
  std::vector<Eigen::Index> free_columns_;  // block columns whose node is free (the rim change's loads)
  std::unique_ptr<RimReleaseChange> rim_change_;
  Eigen::Index solved_ = 0;
  std::int64_t right_hand_sides_ = 0;  // of solve() and solve_fields()
};

// Memory StreamedGreensFunctions allocates with batches of `batch_columns` block columns: A (factored
// in place), the body force, specified and rim columns, one batch's right-hand sides, the rows of
// assembly. Bytes. With the hierarchical-matrix solver, A's H-matrix is not counted (its size is
// known once it is assembled; HMatrixReport), only the rows of the residual check.
std::int64_t predict_streamed_greens_memory(std::int64_t num_vertices, std::int64_t num_rim, std::int64_t num_specified,
                                            bool body_force, std::int64_t batch_columns,
                                            const GreensOptions& options = {});

// The particular solution for a constant body force (docs/algorithms.md §4), scaled units (b / E):
//   σp = -(b·x) I,  up = -(1 - 2ν) [(b·x) x - ½ |x|² b],  pp = -(b·x) n̄
// with x measured from `origin` and n̄_j the area-weighted mean of the flat face normals around
// vertex j (not renormalised: then Σ_j a_j pp_j is exactly ∫ pp over the polyhedron, -b·volume).
// Column c is for b = e_c. `specified`: up at fixed nodes, pp at free nodes (the data of the
// particular field); `unknowns`: pp at fixed nodes, up at free nodes. Both 3n x 3.
struct BodyForceParticular {
  Eigen::MatrixXd specified;
  Eigen::MatrixXd unknowns;
};
BodyForceParticular body_force_particular(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed,
                                          double poisson_ratio, const Eigen::Vector3d& origin);

}  // namespace gf
