// Green's functions of the reference boundary value problem by the finite element method
// (docs/algorithms.md §3, §4 last paragraph; paper: "the GF data abstraction"), in exactly the
// meaning, units and layout of the BEM's (gf/core/greens_functions.h): v = Ξ vbar + B β, E-scaled.
//
// The interior of the surface is tetrahedralised keeping the surface (gf/fem/tet_mesh.h); the
// stiffness K (gf/fem/fem_assembly.h, moduli divided by the reference E) has Dirichlet rows at the
// fixed surface vertices (and, for quadratic tetrahedra, at the mid nodes of surface edges
// between two fixed vertices; their prescribed value is the linear interpolation of the vertex
// values, as for the hat functions). K_UU is factored once by CHOLMOD, and every column is a
// multi-right-hand-side solve:
//   free column (j, axis): the unit traction hat φ_j e_axis, applied as its consistent nodal
//     forces f_a = (∫ N_a φ_j) e_axis (on linear tetrahedra f = M e_j e_axis);
//   fixed column (j, axis) (columns = all): the unit displacement of vertex j along axis;
//   body-force column c: the consistent load ∫ N_a dV e_c of a unit body force along c.
// Rows (all surface vertices, vertex order, 3 i + axis): the displacement at free vertices; at
// fixed vertices the support traction p solving M_ff p_f = (Tᵀ r)_f, with r = K u - f the
// reactions, T the hats in the node basis and M the boundary mass matrix (so that the traction
// field Σ φ_i p_i has exactly the reactions' virtual work against every hat).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "gf/core/greens_functions.h"
#include "gf/core/material.h"
#include "gf/core/tri_mesh.h"
#include "gf/fem/fem_materials.h"
#include "gf/fem/tet_mesh.h"

namespace gf {

struct FemGreensOptions {
  TetMeshOptions tets;
  // Physical moduli per region. Default: the base material is the reference material passed to
  // compute_fem_greens_functions() (set use_reference_as_base = false to use layout.base).
  MaterialLayout materials;
  bool use_reference_as_base = true;
  int block_columns = 32;  // right-hand sides per CHOLMOD solve
  int blas_threads = 0;    // factorisation threads (0 = OpenBLAS default)
  int solve_threads = 0;   // column blocks solved concurrently, one BLAS thread each (0 = all cores)
  std::int64_t max_memory_bytes =
      0;                         // > 0: refuse (gf::Error) once the factor is known and the predicted total exceeds it
  std::string name = "surface";  // for messages (the mesh file)
  std::string progress_label;    // non-empty: a progress bar over the columns (on a terminal)
};

struct FemStatistics {
  int order = 1, tets = 0, nodes = 0, surface_vertices = 0;
  std::int64_t dofs = 0, constrained_dofs = 0;
  TetQuality quality;
  std::vector<std::int64_t> tets_per_material;     // index as MaterialLayout::material
  std::vector<std::string> material_descriptions;  // "base: isotropic E=.. nu=..", "sphere:..: ..."
  std::int64_t stiffness_nonzeros = 0;             // of K_UU's lower triangle as given to CHOLMOD
  std::int64_t factor_nonzeros = 0;                // nnz(L)
  double factor_flops = 0;
  std::int64_t factor_peak_bytes = 0;  // CHOLMOD's peak memory
  std::string ordering;                // CHOLMOD's fill-reducing ordering
  double mesh_seconds = 0;             // TetGen (included in GreensTimings::assembly_seconds)
  std::int64_t predicted_bytes = 0;    // factor + outputs + block workspace
};

struct FemGreensFunctions {
  GreensFunctions gfs;  // xi, column_nodes, body_force (origin: the vertex centroid, unused by the FEM), responses;
                        // rcond_1: 1 / cond_1(K_UU), the Hager-Higham estimate (SparseCholesky::rcond())
  FemStatistics stats;
};

// "fem-linear-tet" or "fem-quadratic-tet" (the gf-greens method attribute).
std::string fem_method_name(int order);

// Throws gf::UsageError for bad options or materials, gf::Error for a bad support (as the BEM),
// a surface TetGen cannot mesh (its message), or a predicted memory above max_memory_bytes.
FemGreensFunctions compute_fem_greens_functions(const TriMesh& surface, const std::vector<std::uint8_t>& fixed,
                                                const Material& reference, const GreensRequest& request = {},
                                                const FemGreensOptions& options = {});
// The same on a given tetrahedral mesh (its first nodes the surface vertices; options.tets unused).
FemGreensFunctions compute_fem_greens_functions(const TetMesh& mesh, const std::vector<std::uint8_t>& fixed,
                                                const Material& reference, const GreensRequest& request = {},
                                                const FemGreensOptions& options = {});

// The constrained nodes of a support on a tetrahedral mesh: fixed surface vertices and (order 2)
// mid nodes of surface edges between two fixed vertices. Per node.
std::vector<std::uint8_t> fem_constrained_nodes(const TetMesh& mesh, const std::vector<std::uint8_t>& fixed);

}  // namespace gf
