// Green's functions of the reference boundary value problem by collocation BEM
// (algorithms.md §3, §4; paper eq. 7, 10): v = Ξ vbar + B β.
//
// Inputs: a closed triangle mesh (lengths in model units), per-vertex fixed flags (Λu = fixed,
// Λp = free), a material. Output, in E-SCALED UNITS: every traction and body force is divided by
// Young's modulus E, displacements stay in length units. In these units A, R, Ξ and B depend
// only on the geometry and ν (not on E), and the blocks of Ξ are O(1) (G alone scales like 1/E,
// algorithms.md §4 "Units"); thresholds, float32 storage and cond(A) are judged on them.
//   Ξ block (row node i, column node j), scaled -> physical:
//     i free  (u_i), j free  (p_j):  Ξ / E   length / pressure  (displacement per unit traction)
//     i fixed (p_i), j free  (p_j):  Ξ       dimensionless      (support traction per unit traction)
//     i free  (u_i), j fixed (u_j):  Ξ       dimensionless
//     i fixed (p_i), j fixed (u_j):  Ξ · E   pressure / length
//   B (columns: body force b = β, force per volume, along x, y, z), scaled -> physical:
//     free rows (u):  B / E  length / (force / volume);  fixed rows (p):  B  length.
// physical_factor() gives these factors. Rows are always all nodes, node-major (3 i + axis).
#pragma once
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "gf/bem_assembly.h"
#include "gf/material.h"
#include "gf/tri_mesh.h"

namespace gf {

enum class GreenColumns {
  none,        // no Ξ columns (only B and/or responses to `specified`)
  free_nodes,  // ξ_j for every free node j, ascending (the paper's precomputed GFs; default)
  all_nodes,   // ξ_j for every node
};

struct GreenRequest {
  GreenColumns columns = GreenColumns::free_nodes;
  bool body_force = true;     // compute B (3 columns: unit body force along x, y, z)
  Eigen::MatrixXd specified;  // 3n x k specified values vbar (scaled units; e.g. hierarchical
                              // traction fields): responses = Ξ_all vbar, without forming Ξ_all
};

struct GreenOptions {
  BemAssemblyOptions assembly;  // quadrature, assembly threads, progress
  int blas_threads = 0;         // LU / solve threads (0 = OpenBLAS default)
};

struct GreenTimings {
  double assembly_seconds = 0, factor_seconds = 0, solve_seconds = 0;
};

struct GreenFunctions {
  Material material;                       // E converts to physical units, see above
  Eigen::MatrixXd xi;                      // 3n x 3c, block column c = ξ of node column_nodes[c]
  std::vector<std::int32_t> column_nodes;
  Eigen::MatrixXd body_force;              // 3n x 3 (B), or empty
  Eigen::Vector3d body_force_origin = Eigen::Vector3d::Zero();  // origin of the particular solution
  Eigen::MatrixXd responses;               // 3n x k, or empty
  double rcond_1 = 0;                      // LAPACK estimate of 1 / cond_1(A), scaled units
  GreenTimings timings;
};

// Throws gf::UsageError for a bad material, gf::Error for a bad mesh (validate_bem_mesh), a
// support of the wrong size or fixing no vertex (rigid motions would make A singular), or a
// `specified` matrix of the wrong height. A support fixing every vertex is allowed (no free
// columns; B then holds the support tractions of a clamped body).
GreenFunctions compute_green_functions(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed,
                                       const Material& material, const GreenRequest& request = {},
                                       const GreenOptions& options = {});

// Memory the computation allocates, predicted before it allocates anything (so a tool can refuse
// above a limit). The output matrices are the right-hand sides solved in place.
struct GreenMemory {
  std::int64_t system_bytes = 0;     // A, factored in place, and its pivots
  std::int64_t rhs_bytes = 0;        // R's requested columns, R·specified, B: become the output
  std::int64_t workspace_bytes = 0;  // per-thread assembly rows, particular solution data
  std::int64_t input_bytes = 0;      // the caller's `specified` matrix
  std::int64_t total() const { return system_bytes + rhs_bytes + workspace_bytes + input_bytes; }
};
GreenMemory predict_green_memory(std::int64_t num_vertices, std::int64_t num_fixed, GreenColumns columns,
                                 std::int64_t num_specified, bool body_force, const GreenOptions& options = {});

// Scaled -> physical factor of one entry of Ξ or B (see the table above): E^row_is_traction /
// E^column_is_traction. Row i is a traction when i is fixed; a column is a traction when it is a
// free node's column or a body-force column.
double physical_factor(bool row_is_traction, bool column_is_traction, double youngs_modulus);

// The particular solution for a constant body force (algorithms.md §4), scaled units (b / E):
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
Eigen::Vector3d vertex_centroid(const TriMesh& mesh);

}  // namespace gf
