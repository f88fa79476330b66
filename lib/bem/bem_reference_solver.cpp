#include "gf/bem/bem_reference_solver.h"

#include <chrono>
#include <cmath>
#include <vector>

#include <fmt/core.h>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "gf/bem/bem_greens_functions.h"
#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/core/log.h"

namespace gf {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

constexpr double kUnitNormalTolerance = 1e-9;
// A rigid-body mode counts as fixed when its singular value in the constraint map exceeds this
// fraction of the largest (exactly free modes sit at round-off, ~1e-16).
constexpr double kRigidModeTolerance = 1e-8;

// Completes the unit normal n to a right-handed orthonormal frame (n, t1, t2).
void tangent_frame(const Eigen::Vector3d& n, Eigen::Vector3d& t1, Eigen::Vector3d& t2) {
  Eigen::Index k = 0;
  n.cwiseAbs().minCoeff(&k);
  const Eigen::Vector3d a = Eigen::Vector3d::Unit(k);
  t1 = (a - a.dot(n) * n).normalized();
  t2 = n.cross(t1);
}

const char* type_name(NodeCondition t) {
  switch (t) {
    case NodeCondition::traction:
      return "traction";
    case NodeCondition::displacement:
      return "displacement";
    case NodeCondition::normal_displacement:
      return "normal_displacement";
  }
  return "?";
}

// Checks sizes and values; returns the renormalised normals (rows of normal_displacement nodes).
MatrixX3d validate_conditions(const BoundaryConditions& bc, std::int64_t n) {
  if (static_cast<std::int64_t>(bc.type.size()) != n)
    throw Error(fmt::format("boundary conditions: {} node types for {} vertices", bc.type.size(), n));
  if (bc.value.rows() != n || bc.value.cols() != 3)
    throw Error(fmt::format("boundary conditions: value is {} x {}, expected {} x 3 (one row per vertex)",
                            bc.value.rows(), bc.value.cols(), n));
  if (bc.normal.rows() != n || bc.normal.cols() != 3)
    throw Error(fmt::format("boundary conditions: normal is {} x {}, expected {} x 3 (one row per vertex)",
                            bc.normal.rows(), bc.normal.cols(), n));
  if (bc.normal_value.size() != n)
    throw Error(
        fmt::format("boundary conditions: {} normal displacement values for {} vertices", bc.normal_value.size(), n));
  if (!bc.body_force.allFinite()) throw Error("boundary conditions: the body force is not finite");
  for (std::int64_t j = 0; j < n; ++j) {
    const NodeCondition t = bc.type[static_cast<std::size_t>(j)];
    if (t != NodeCondition::traction && t != NodeCondition::displacement && t != NodeCondition::normal_displacement)
      throw Error(
          fmt::format("boundary conditions: vertex {} has an unknown condition type {}", j, static_cast<int>(t)));
    if (!bc.value.row(j).allFinite())
      throw Error(fmt::format("boundary conditions: the {} value of vertex {} is not finite", type_name(t), j));
  }
  MatrixX3d normals = MatrixX3d::Zero(n, 3);
  for (std::int64_t j = 0; j < n; ++j) {
    if (bc.type[static_cast<std::size_t>(j)] != NodeCondition::normal_displacement) continue;
    const Eigen::Vector3d nj = bc.normal.row(j).transpose();
    const double len = nj.norm();
    if (!std::isfinite(len) || std::abs(len - 1.0) > kUnitNormalTolerance)
      throw Error(
          fmt::format("boundary conditions: the normal ({}, {}, {}) of normal_displacement vertex {} has "
                      "length {}, expected a unit vector (within {:g})",
                      nj.x(), nj.y(), nj.z(), j, len, kUnitNormalTolerance));
    if (!std::isfinite(bc.normal_value[j]))
      throw Error(fmt::format("boundary conditions: the normal displacement of vertex {} is not finite", j));
    normals.row(j) = (nj / len).transpose();
  }
  return normals;
}

// The displacement and normal conditions must fix all six rigid-body motions
// r(x) = t + ω × (x - c): otherwise the continuous problem has a null space and the BEM system is
// singular up to the discretisation error (translations exactly, by the rigid-body condition on H).
void check_rigid_motions(const TriMesh& mesh, const BoundaryConditions& bc, const MatrixX3d& normals) {
  const std::int64_t n = mesh.num_vertices();
  std::int64_t num_disp = 0, num_normal = 0;
  for (NodeCondition t : bc.type) {
    num_disp += t == NodeCondition::displacement;
    num_normal += t == NodeCondition::normal_displacement;
  }
  if (num_disp + num_normal == 0)
    throw Error(
        "boundary conditions: no vertex has a displacement or normal_displacement condition; the rigid "
        "motions of the body are free and the BEM system is singular (prescribe the displacement of a "
        "support)");
  const Eigen::Vector3d c = mesh.V.colwise().mean().transpose();
  const double radius = std::max((mesh.V.rowwise() - c.transpose()).rowwise().norm().maxCoeff(), 1e-300);
  Eigen::MatrixXd M(3 * num_disp + num_normal, 6);  // constrained values per mode (rotations scaled by radius)
  Eigen::Index r = 0;
  for (std::int64_t j = 0; j < n; ++j) {
    const NodeCondition t = bc.type[static_cast<std::size_t>(j)];
    if (t == NodeCondition::traction) continue;
    const Eigen::Vector3d x = (mesh.V.row(j).transpose() - c) / radius;
    Eigen::Matrix<double, 3, 6> J;
    J.leftCols<3>().setIdentity();
    J.rightCols<3>() << 0, x.z(), -x.y(), -x.z(), 0, x.x(), x.y(), -x.x(), 0;  // ω ↦ ω × x
    if (t == NodeCondition::displacement) {
      M.middleRows<3>(r) = J;
      r += 3;
    } else {
      M.row(r++) = normals.row(j) * J;
    }
  }
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues();
  int rank = 0;
  for (Eigen::Index k = 0; k < sv.size(); ++k) rank += sv[k] > kRigidModeTolerance * sv[0];
  if (rank < 6)
    throw Error(
        fmt::format("boundary conditions: the {} displacement and {} normal_displacement vertices leave {} of "
                    "the 6 rigid-body motions free (e.g. a rotation about the line through collinear fixed "
                    "vertices, or about the axis of a body of revolution with normal conditions only); the "
                    "BEM system is singular. Prescribe the displacement of at least three non-collinear "
                    "vertices",
                    num_disp, num_normal, 6 - rank));
}

}  // namespace

BemReferenceSolver::BemReferenceSolver(const TriMesh& mesh, const Material& material, const BemAssemblyOptions& options)
    : mesh_(mesh), material_(material), n_(mesh.num_vertices()) {
  validate_material(material);
  const auto t0 = std::chrono::steady_clock::now();
  // E-scaled units (as assemble_rbvp): tractions in units of E, so G is assembled with E = 1.
  BemMatrices bem = assemble_bem_matrices(mesh, Material{1.0, material.poisson_ratio}, options);
  G_ = std::move(bem.G);
  H_ = std::move(bem.H);
  // The particular solution at every node, both fields (fixed flags only choose which is "data").
  const std::vector<std::uint8_t> none(static_cast<std::size_t>(n_), 0);
  BodyForceParticular particular = body_force_particular(mesh, none, material.poisson_ratio, vertex_centroid(mesh));
  particular_p_ = std::move(particular.specified);
  particular_u_ = std::move(particular.unknowns);
  assembly_seconds_ = seconds_since(t0);
  detail("BEM reference solver: {} vertices, assembly {:.2f} s", n_, assembly_seconds_);
}

BoundarySolution BemReferenceSolver::solve(const BoundaryConditions& bc) const {
  BemReferenceStats stats;
  return solve(bc, stats);
}

BoundarySolution BemReferenceSolver::solve(const BoundaryConditions& bc, BemReferenceStats& stats) const {
  const MatrixX3d normals = validate_conditions(bc, n_);
  check_rigid_motions(mesh_, bc, normals);
  const double E = material_.youngs_modulus;
  const Eigen::Index m = 3 * n_;

  auto t0 = std::chrono::steady_clock::now();
  // Homogeneous problem for v - v_p (scaled units): the particular field of β = b / E.
  const Eigen::Vector3d beta = bc.body_force / E;
  const Eigen::VectorXd up = particular_u_ * beta, pp = particular_p_ * beta;
  // A's block column j maps node j's local unknowns (below) to H u - G p; uk, pk hold the given
  // parts of u_h and p_h, so that A x = G pk - H uk.
  Eigen::MatrixXd A(m, m);
  Eigen::VectorXd uk = Eigen::VectorXd::Zero(m), pk = Eigen::VectorXd::Zero(m);
  std::vector<Eigen::Matrix3d> frames(static_cast<std::size_t>(n_));  // normal nodes: columns n, t1, t2
  for (std::int64_t j = 0; j < n_; ++j) {
    const Eigen::Index c = 3 * j;
    const Eigen::Vector3d value = bc.value.row(j).transpose();
    switch (bc.type[static_cast<std::size_t>(j)]) {
      case NodeCondition::traction:  // unknowns u_j
        A.middleCols<3>(c) = H_.middleCols<3>(c);
        pk.segment<3>(c) = value / E - pp.segment<3>(c);
        break;
      case NodeCondition::displacement:  // unknowns p_j / E
        A.middleCols<3>(c) = -G_.middleCols<3>(c);
        uk.segment<3>(c) = value - up.segment<3>(c);
        break;
      case NodeCondition::normal_displacement: {  // unknowns n·p_j / E, t1·u_j, t2·u_j
        const Eigen::Vector3d nj = normals.row(j).transpose();
        Eigen::Vector3d t1, t2;
        tangent_frame(nj, t1, t2);
        Eigen::Matrix3d& R = frames[static_cast<std::size_t>(j)];
        R << nj, t1, t2;
        A.col(c) = -(G_.middleCols<3>(c) * nj);
        A.middleCols<2>(c + 1) = H_.middleCols<3>(c) * R.rightCols<2>();
        const Eigen::Vector3d p_h = value / E - pp.segment<3>(c);
        pk.segment<3>(c) = p_h - nj.dot(p_h) * nj;
        uk.segment<3>(c) = (bc.normal_value[j] - nj.dot(up.segment<3>(c))) * nj;
        break;
      }
    }
  }
  Eigen::MatrixXd rhs = G_ * pk;
  rhs.noalias() -= H_ * uk;
  stats.form_seconds = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  DenseLU lu;
  try {
    lu.factor(std::move(A));
  } catch (const Error& e) {
    throw Error(fmt::format("boundary conditions: the switched BEM system cannot be solved ({})", e.what()));
  }
  stats.rcond_1 = lu.rcond_1();
  stats.factor_seconds = seconds_since(t0);
  if (!(stats.rcond_1 >= min_rcond()))
    throw Error(
        fmt::format("boundary conditions: the switched BEM system is numerically singular (rcond_1 {:.3g} "
                    "< {:g}); the conditions do not determine the solution",
                    stats.rcond_1, min_rcond()));

  t0 = std::chrono::steady_clock::now();
  lu.solve_in_place(rhs);
  const Eigen::VectorXd x = rhs.col(0);
  BoundarySolution out{Eigen::MatrixXd(n_, 3), Eigen::MatrixXd(n_, 3)};
  for (std::int64_t j = 0; j < n_; ++j) {
    const Eigen::Index c = 3 * j;
    const Eigen::Vector3d xj = x.segment<3>(c);
    switch (bc.type[static_cast<std::size_t>(j)]) {
      case NodeCondition::traction:
        out.displacement.row(j) = (xj + up.segment<3>(c)).transpose();
        out.traction.row(j) = bc.value.row(j);
        break;
      case NodeCondition::displacement:
        out.displacement.row(j) = bc.value.row(j);
        out.traction.row(j) = (E * (xj + pp.segment<3>(c))).transpose();
        break;
      case NodeCondition::normal_displacement: {
        const Eigen::Matrix3d& R = frames[static_cast<std::size_t>(j)];
        const Eigen::Vector3d nj = R.col(0), t1 = R.col(1), t2 = R.col(2);
        const Eigen::Vector3d u_j = up.segment<3>(c), p_j = pp.segment<3>(c);
        const Eigen::Vector3d value = bc.value.row(j).transpose();
        out.displacement.row(j) =
            (bc.normal_value[j] * nj + (xj[1] + t1.dot(u_j)) * t1 + (xj[2] + t2.dot(u_j)) * t2).transpose();
        out.traction.row(j) = (value - nj.dot(value) * nj + E * (xj[0] + nj.dot(p_j)) * nj).transpose();
        break;
      }
    }
  }
  stats.solve_seconds = seconds_since(t0);
  detail("BEM reference solve: {} vertices, rcond_1(A) {:.3g}; form {:.3f} s, LU {:.3f} s, solve {:.3f} s", n_,
         stats.rcond_1, stats.form_seconds, stats.factor_seconds, stats.solve_seconds);
  return out;
}

std::int64_t BemReferenceSolver::resident_bytes(std::int64_t num_nodes) {
  const std::int64_t m = 3 * num_nodes, d = sizeof(double);
  return 2 * m * m * d + 2 * m * 3 * d;
}

std::int64_t BemReferenceSolver::solve_bytes(std::int64_t num_nodes) {
  const std::int64_t m = 3 * num_nodes, d = sizeof(double);
  return DenseLU::bytes(m) + 5 * m * d + num_nodes * 9 * d + num_nodes * 3 * d;
}

}  // namespace gf
