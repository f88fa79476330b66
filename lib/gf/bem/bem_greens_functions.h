// Green's functions of the reference boundary value problem by collocation BEM
// (docs/algorithms.md §3, §4; paper eq. 7, 10): v = Ξ vbar + B β. The result's units and block
// layout are those of gf/core/greens_functions.h.
//
// Inputs: a closed triangle mesh (lengths in model units), per-vertex fixed flags (Λu = fixed,
// Λp = free), a material.
#pragma once
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "gf/bem/bem_assembly.h"
#include "gf/core/greens_functions.h"
#include "gf/core/material.h"
#include "gf/core/tri_mesh.h"

namespace gf {

struct GreensOptions {
  BemAssemblyOptions assembly;  // quadrature, assembly threads, progress
  int blas_threads = 0;         // LU / solve threads (0 = OpenBLAS default)
};

// Throws gf::UsageError for a bad material, gf::Error for a bad mesh (validate_bem_mesh), a
// support of the wrong size or fixing no vertex (rigid motions would make A singular), or a
// `specified` matrix of the wrong height. A support fixing every vertex is allowed (no free
// columns; B then holds the support tractions of a clamped body).
GreensFunctions compute_greens_functions(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed,
                                         const Material& material, const GreensRequest& request = {},
                                         const GreensOptions& options = {});

// Memory the computation allocates, predicted before it allocates anything (so a tool can refuse
// above a limit). The output matrices are the right-hand sides solved in place.
struct GreensMemory {
  std::int64_t system_bytes = 0;     // A, factored in place, and its pivots
  std::int64_t rhs_bytes = 0;        // R's requested columns, R·specified, B: become the output
  std::int64_t workspace_bytes = 0;  // per-thread assembly rows, particular solution data
  std::int64_t input_bytes = 0;      // the caller's `specified` matrix
  std::int64_t total() const { return system_bytes + rhs_bytes + workspace_bytes + input_bytes; }
};
GreensMemory predict_greens_memory(std::int64_t num_vertices, std::int64_t num_fixed, GreensColumns columns,
                                   std::int64_t num_specified, bool body_force, const GreensOptions& options = {});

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
