// The direct BEM solver of switched boundary value problems (docs/algorithms.md §5 "Exactness test";
// `gf-simulate --reference`): the ground truth of the capacitance matrix algorithm. It assembles
// the collocation matrices G and H once (bem_assembly.h, E-scaled units: G with E = 1), then for
// each set of boundary conditions (boundary_conditions.h) builds and LU-factors A x = b from
// H u = G p with every node's condition:
//   traction             u_j unknown (A block column H_:j), p_j given
//   displacement         p_j unknown (-G_:j), u_j given
//   normal_displacement  in the local frame (n_j, t1_j, t2_j): the normal traction n·p_j
//                        (-G_:j n_j) and the tangential displacements t·u_j (H_:j t) unknown;
//                        n·u_j and the tangential traction given
// A uniform body force b uses the particular solution of compute_greens_functions
// (body_force_particular, origin at the vertex centroid): the homogeneous problem is solved for
// the data minus the particular field's data, the particular field is added back (docs/algorithms.md §4),
// so a solve with the support fixed at 0 and a body force reproduces the GF file's B column.
//
// Units are physical, as in boundary_conditions.h: tractions and body forces in the material's
// pressure unit (force / area, force / volume), displacements in mesh length units. Given values
// are returned exactly as given; normals are renormalised after the unit-length check.
//
// Cost: assembly once, 2 (3n)² doubles kept (G, H); each solve forms a 3n x 3n matrix and factors
// it, 2/3 (3n)³ flops (DenseLU, threaded LAPACK).
#pragma once
#include <cstdint>

#include <Eigen/Core>

#include "gf/bem/bem_assembly.h"
#include "gf/core/boundary_conditions.h"
#include "gf/core/material.h"
#include "gf/core/tri_mesh.h"

namespace gf {

// Diagnostics of one solve.
struct BemReferenceStats {
  double rcond_1 = 0;  // LAPACK estimate of 1 / cond_1(A), E-scaled units (as GreensFunctions::rcond_1)
  double form_seconds = 0, factor_seconds = 0, solve_seconds = 0;
};

class BemReferenceSolver : public ReferenceSolver {
 public:
  // Throws gf::UsageError for a bad material, gf::Error for a mesh the BEM cannot use
  // (validate_bem_mesh).
  BemReferenceSolver(const TriMesh& mesh, const Material& material, const BemAssemblyOptions& options = {});

  std::int64_t num_nodes() const override { return n_; }
  const Material& material() const { return material_; }
  double assembly_seconds() const { return assembly_seconds_; }

  // Throws gf::Error for conditions of the wrong size, non-finite values, a normal_displacement
  // node whose normal is not of unit length (within 1e-9), constraints that leave a rigid motion
  // free (fewer than 6 independent rigid-body modes fixed by the displacement and normal
  // conditions: e.g. no displacement node, one node, collinear nodes, or normal conditions only
  // on a sphere), or a numerically singular system (rcond_1(A) below min_rcond()).
  BoundarySolution solve(const BoundaryConditions& bc) const override;
  BoundarySolution solve(const BoundaryConditions& bc, BemReferenceStats& stats) const;

  // Smallest accepted rcond_1(A): below it the solution has lost essentially all its digits.
  static constexpr double min_rcond() { return 1e-13; }
  // Bytes held after construction (G, H) and the extra bytes one solve allocates (A and its
  // factorisation in place, right-hand side).
  static std::int64_t resident_bytes(std::int64_t num_nodes);
  static std::int64_t solve_bytes(std::int64_t num_nodes);

 private:
  TriMesh mesh_;
  Material material_;
  std::int64_t n_ = 0;
  Eigen::MatrixXd G_;             // 3n x 3n, E-scaled (assembled with E = 1): length
  Eigen::MatrixXd H_;             // 3n x 3n, dimensionless
  Eigen::MatrixXd particular_u_;  // 3n x 3: body-force particular displacement per unit b / E (column = axis)
  Eigen::MatrixXd particular_p_;  // 3n x 3: its traction, per unit b / E, in units of E
  double assembly_seconds_ = 0;
};

}  // namespace gf
