// Per-node boundary conditions of a switched boundary value problem (docs/algorithms.md §2, §5), and
// the interface of the direct ("reference") solvers that solve one such problem from scratch:
// the ground truth of the capacitance matrix algorithm and the baseline of its benchmarks
// (`gf-simulate --reference`).
//
// Every surface node has exactly one condition:
//   traction             p_j given (pressure units); u_j unknown
//   displacement         u_j given (length units); p_j unknown (the support: u_j = 0)
//   normal_displacement  n_j·u_j given and the tangential traction (I - n_j n_j^T) p_j given
//                        (frictionless contact); the normal traction n_j·p_j and the tangential
//                        displacement unknown
// plus a uniform body force b (force per volume).
#pragma once
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace gf {

enum class NodeCondition : std::uint8_t { traction, displacement, normal_displacement };

struct BoundaryConditions {
  std::vector<NodeCondition> type;  // n, by vertex index
  // n x 3, by vertex: the traction (traction nodes; for normal_displacement nodes the tangential
  // traction, whose normal component is ignored) or the displacement (displacement nodes).
  Eigen::MatrixXd value;
  Eigen::MatrixXd normal;        // n x 3: unit normals n_j of normal_displacement nodes (others ignored)
  Eigen::VectorXd normal_value;  // n: n_j·u_j of normal_displacement nodes (others ignored)
  Eigen::Vector3d body_force = Eigen::Vector3d::Zero();

  // All nodes traction-free, nothing else: n nodes.
  static BoundaryConditions traction_free(std::int64_t n) {
    BoundaryConditions bc;
    bc.type.assign(static_cast<std::size_t>(n), NodeCondition::traction);
    bc.value = Eigen::MatrixXd::Zero(n, 3);
    bc.normal = Eigen::MatrixXd::Zero(n, 3);
    bc.normal_value = Eigen::VectorXd::Zero(n);
    return bc;
  }
};

struct BoundarySolution {
  Eigen::MatrixXd displacement;  // n x 3 by vertex, length units (given values where given)
  Eigen::MatrixXd traction;      // n x 3 by vertex, pressure units (given values where given)
};

// A direct solver of one switched boundary value problem on a fixed discretisation: assembles
// what does not depend on the conditions once, then factors and solves per call.
class ReferenceSolver {
 public:
  virtual ~ReferenceSolver() = default;
  virtual std::int64_t num_nodes() const = 0;
  // Throws gf::Error for conditions of the wrong size, non-unit normals, or a problem without
  // enough displacement conditions to remove rigid motion (a singular system).
  virtual BoundarySolution solve(const BoundaryConditions& bc) const = 0;
};

}  // namespace gf
