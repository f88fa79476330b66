// Finite element matrices of linear elastostatics on a tetrahedral mesh (docs/algorithms.md §4, last
// paragraph): the stiffness K, the boundary mass matrix M, the consistent surface and body loads.
//
// Degrees of freedom: node-major, dof 3 a + axis for node a of the TetMesh. Shape functions N_a:
// linear (4-node) or quadratic (10-node, straight-sided) tetrahedra; the stiffness of a quadratic
// tetrahedron by the 4-point rule, exact for straight sides (BᵀDB is quadratic), as CalculiX's
// C3D10. Surface fields in gf are piecewise linear (hat functions φ_j of the surface vertices,
// docs/algorithms.md §2), for the traction p = Σ_j φ_j p_j as for the displacement.
#pragma once
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "gf/core/tri_mesh.h"
#include "gf/fem/fem_materials.h"
#include "gf/fem/tet_mesh.h"

namespace gf {

// Per-tetrahedron material index into `layout` (0 = base), by each tetrahedron's centroid.
std::vector<int> element_materials(const TetMesh& mesh, const MaterialLayout& layout);

// Element stiffness ∫ Bᵀ D B dV of tetrahedron e (12 x 12 or 30 x 30, dofs 3 k + axis for its
// k-th node).
Eigen::MatrixXd element_stiffness(const TetMesh& mesh, int e, const Matrix6d& D);

// K (3N x 3N, both triangles stored, symmetric), tetrahedron e with elasticity
// D[material[e]] * scale. Units: D's pressure unit times length.
Eigen::SparseMatrix<double> assemble_stiffness(const TetMesh& mesh, const std::vector<Matrix6d>& D,
                                               const std::vector<int>& material, double scale = 1.0);

// The boundary mass matrix M_ij = ∫_Γ φ_i φ_j (n x n scalar, surface vertices; length²): per
// triangle of area A, A/6 on the diagonal and A/12 off it. Row sums are the nodal areas a_i.
Eigen::SparseMatrix<double> boundary_mass_matrix(const TriMesh& surface);

// The consistent surface load S_aj = ∫_Γ N_a φ_j (N x n scalar): the nodal force on node a of a
// unit traction hat at surface vertex j is S_aj e_axis. Linear tetrahedra: M padded with zero
// rows; quadratic: on each 6-node face ∫ N_a λ_a = A/30, ∫ N_a λ_b = -A/60, ∫ N_ab λ_a = 2A/15,
// ∫ N_ab λ_c = A/15.
Eigen::SparseMatrix<double> surface_load_matrix(const TetMesh& mesh);

// The surface hats in the node basis: φ_j = Σ_a T_aj N_a on Γ (N x n scalar; linear: the
// identity on the surface vertices; quadratic: 1 at vertex j and ½ at the mid nodes of its
// surface edges). Reactions r (per node) become vertex reactions Tᵀ r = M p (the Galerkin
// projection onto the hats), so M = Tᵀ S.
Eigen::SparseMatrix<double> surface_vertex_transfer(const TetMesh& mesh);

// The consistent body load ∫ N_a dV (N; volume): the nodal forces of a unit body force along
// an axis are this times e_axis. Linear: V/4 per corner; quadratic: -V/20 per corner, V/5 per
// mid-edge node.
Eigen::VectorXd body_load_vector(const TetMesh& mesh);

}  // namespace gf
