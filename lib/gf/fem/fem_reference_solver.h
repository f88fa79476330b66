// The finite element direct solver of one switched boundary value problem (gf/core/boundary_conditions.h):
// the ground truth and the "standard numerical method" baseline of `gf-simulate --reference` on a
// FEM model (docs/algorithms.md §4 last paragraph, §5).
//
// Built once: the tetrahedral mesh, K (physical moduli), the consistent surface load S, the hat
// transfer T and the boundary mass matrix M (gf/fem/fem_assembly.h). Per solve() call:
//   traction nodes             consistent nodal forces of the hat field Σ φ_j p_j (S p);
//   displacement nodes         Dirichlet rows (all three dofs; quadratic: also the mid nodes of
//                              surface edges between two displacement nodes, interpolated);
//   normal_displacement nodes  the node's dofs rotated to (n, t1, t2): the n dof is Dirichlet
//                              (n·u given), the tangential traction enters as consistent forces;
//                              (quadratic: the constraint acts at the vertex nodes only);
//   body force                 consistent load ∫ N_a b dV;
// then K_UU is factored by CHOLMOD (SPD once the constraints remove the rigid motions: checked
// first) and solved. The unknown tractions (full p at displacement nodes, n·p at normal nodes)
// solve the Galerkin system  Σ_k M_ik P_iᵀ P_k q_k = P_iᵀ (Tᵀ r)_i  over the constrained nodes, with
// r = K u - f the reactions and P_k = I (displacement) or n_k (normal): the traction field
// Σ φ_k p_k has exactly the reactions' virtual work against every constrained hat direction.
// Units: physical (lengths of the mesh, pressures as the moduli); n = surface vertices.
#pragma once
#include <cstdint>
#include <memory>
#include <string>

#include "gf/core/boundary_conditions.h"
#include "gf/core/tri_mesh.h"
#include "gf/fem/fem_materials.h"
#include "gf/fem/tet_mesh.h"

namespace gf {

struct FemSolveStatistics {
  std::int64_t dofs = 0, constrained_dofs = 0, factor_nonzeros = 0;
  double assemble_seconds = 0, factor_seconds = 0, solve_seconds = 0;  // of the last solve() call
};

class FemReferenceSolver : public ReferenceSolver {
 public:
  // Tetrahedralises `surface` (gf/fem/tet_mesh.h). Throws as tetrahedralise() and for bad materials.
  FemReferenceSolver(const TriMesh& surface, const TetMeshOptions& tets, MaterialLayout materials,
                     const std::string& name = "surface");
  // On a given mesh (its first nodes the surface vertices).
  FemReferenceSolver(TetMesh mesh, MaterialLayout materials, const std::string& name = "surface");
  ~FemReferenceSolver() override;

  std::int64_t num_nodes() const override { return mesh_.num_surface_vertices; }
  BoundarySolution solve(const BoundaryConditions& bc) const override;

  const TetMesh& mesh() const { return mesh_; }
  const FemSolveStatistics& last_statistics() const { return stats_; }

 private:
  void build(const std::string& name);
  struct Data;
  TetMesh mesh_;
  MaterialLayout materials_;
  std::string name_;
  std::unique_ptr<Data> data_;
  mutable FemSolveStatistics stats_;
};

}  // namespace gf
