// The capacitance matrix algorithm (paper §3.2, eq. 18-20; algorithms.md §5) on dense Green's
// functions: switch a set S of free vertices to prescribed displacements (a poke, a grasp, a
// contact patch) and solve the new boundary value problem exactly, in O(n s) per solve after an
// O(s^3) factorisation of the 3s x 3s capacitance matrix C = -E^T Ξ E, reused while S is unchanged.
//
// Inputs: a gf-greens file's Ξ (columns of the free vertices, rows in domain order, E-scaled).
// Loads and results are in physical units: tractions and body forces in the material's pressure
// unit (force per area, force per volume), displacements in mesh length units.
#pragma once
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/LU>

#include "formats/greens_file.h"

namespace gf {

struct CmaLoads {
  std::vector<std::pair<std::int32_t, Eigen::Vector3d>> tractions;  // (free vertex not in S, traction)
  std::vector<Eigen::Vector3d> prescribed;                          // displacement of each constrained vertex, in S order
  Eigen::Vector3d body_force = Eigen::Vector3d::Zero();             // b, force per volume (e.g. rho g)
};

struct CmaSolution {
  Eigen::MatrixXd displacement;  // n x 3 by vertex: u (fixed vertices: 0; constrained: as prescribed)
  Eigen::MatrixXd traction;      // n x 3 by vertex: p (free vertices: as applied; fixed and constrained: solved)
  Eigen::Vector3d constraint_force = Eigen::Vector3d::Zero();  // Σ_{i in S} a_i p_i: force the constraints exert
};

class DenseCapacitanceSolver {
 public:
  explicit DenseCapacitanceSolver(std::shared_ptr<const formats::GreensFile> greens);

  // S: free vertices switched to prescribed displacement (any order, no repeats). Factors C.
  // Throws gf::Error for a fixed vertex, a vertex without a GF column, or a repeat.
  void set_constrained(const std::vector<std::int32_t>& vertices);
  const std::vector<std::int32_t>& constrained() const { return constrained_; }

  CmaSolution solve(const CmaLoads& loads) const;

 private:
  std::shared_ptr<const formats::GreensFile> g_;
  std::vector<std::int32_t> row_of_vertex_;     // vertex -> row block (domain order)
  std::vector<std::int32_t> column_of_vertex_;  // vertex -> GF block column, -1 if none
  std::vector<std::int32_t> constrained_;
  Eigen::PartialPivLU<Eigen::MatrixXd> capacitance_lu_;  // of C = -E^T Ξ E (E-scaled)
};

}  // namespace gf
