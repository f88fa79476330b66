#include "gf/fem/fem_reference_solver.h"

#include <chrono>
#include <cmath>

#include <fmt/core.h>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>

#include "gf/core/error.h"
#include "gf/fem/fem_assembly.h"
#include "gf/fem/fem_dirichlet.h"

namespace gf {

namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
using Sparse = Eigen::SparseMatrix<double>;
}  // namespace

struct FemReferenceSolver::Data {
  Sparse K, S, Tt, M;  // Tt = Tᵀ (n x N)
  Eigen::VectorXd body;
};

FemReferenceSolver::FemReferenceSolver(const TriMesh& surface, const TetMeshOptions& tets, MaterialLayout materials,
                                       const std::string& name)
    : mesh_(tetrahedralise(surface, tets, name)), materials_(std::move(materials)), name_(name) {
  build(name);
}

FemReferenceSolver::FemReferenceSolver(TetMesh mesh, MaterialLayout materials, const std::string& name)
    : mesh_(std::move(mesh)), materials_(std::move(materials)), name_(name) {
  build(name);
}

FemReferenceSolver::~FemReferenceSolver() = default;

void FemReferenceSolver::build(const std::string& name) {
  validate_fem_material(materials_.base, name + " (base material)");
  for (const MaterialRegion& r : materials_.regions)
    validate_fem_material(r.material, name + " (region " + r.region + ")");
  data_ = std::make_unique<Data>();
  std::vector<Matrix6d> D;
  for (int m = 0; m < materials_.num_materials(); ++m) D.push_back(materials_.material(m).elasticity());
  data_->K = assemble_stiffness(mesh_, D, element_materials(mesh_, materials_));
  data_->S = surface_load_matrix(mesh_);
  data_->Tt = surface_vertex_transfer(mesh_).transpose();
  data_->body = body_load_vector(mesh_);
  TriMesh s{mesh_.nodes.topRows(mesh_.num_surface_vertices), mesh_.surface_faces};
  data_->M = boundary_mass_matrix(s);
}

namespace {
bool is_normal(const BoundaryConditions& bc, Eigen::Index i) {
  return bc.type[static_cast<std::size_t>(i)] == NodeCondition::normal_displacement;
}

// Sizes and finiteness of the conditions on n surface nodes; returns whether any node has a
// normal_displacement condition.
bool check_condition_sizes(const BoundaryConditions& bc, int n, const std::string& name) {
  if (bc.type.size() != static_cast<std::size_t>(n) || bc.value.rows() != n || bc.value.cols() != 3)
    throw Error(fmt::format("{}: boundary conditions for {} nodes ({} x {} values), the model has {} surface nodes",
                            name, bc.type.size(), bc.value.rows(), bc.value.cols(), n));
  bool any_normal = false;
  for (auto t : bc.type) any_normal = any_normal || t == NodeCondition::normal_displacement;
  if (any_normal && (bc.normal.rows() != n || bc.normal.cols() != 3 || bc.normal_value.size() != n))
    throw Error(
        fmt::format("{}: normal_displacement conditions need n x 3 normals and n normal values (n = {})", name, n));
  if (!bc.value.allFinite() || !bc.body_force.allFinite())
    throw Error(fmt::format("{}: a boundary value or the body force is not finite", name));
  return any_normal;
}

// Constrained directions per node (P_i): displacement 3, normal 1, traction 0; and the rigid
// motion check: the constraints applied to the 6 rigid modes must have rank 6. Returns the unit
// normal of every normal_displacement node (zero elsewhere).
std::vector<Eigen::Vector3d> check_rigid_modes(const TetMesh& mesh, const BoundaryConditions& bc,
                                               const std::string& name) {
  const int n = mesh.num_surface_vertices;
  const Eigen::Vector3d centre = mesh.nodes.topRows(n).colwise().mean().transpose();
  const double size =
      std::max(1e-300, (mesh.nodes.topRows(n).rowwise() - centre.transpose()).rowwise().norm().maxCoeff());
  Eigen::Matrix<double, 6, 6> G = Eigen::Matrix<double, 6, 6>::Zero();
  std::vector<Eigen::Vector3d> normal(static_cast<std::size_t>(n), Eigen::Vector3d::Zero());
  for (int i = 0; i < n; ++i) {
    const NodeCondition t = bc.type[static_cast<std::size_t>(i)];
    if (t == NodeCondition::traction) continue;
    const Eigen::Vector3d x = (mesh.nodes.row(i).transpose() - centre) / size;
    Eigen::Matrix<double, 3, 6> R;  // rigid modes at x: translations, rotations e_k × x
    for (int k = 0; k < 3; ++k) {
      R.col(k) = Eigen::Vector3d::Unit(k);
      R.col(3 + k) = Eigen::Vector3d::Unit(k).cross(x);
    }
    if (t == NodeCondition::displacement) {
      G += R.transpose() * R;
    } else {
      const Eigen::Vector3d nv = bc.normal.row(i).transpose();
      if (!nv.allFinite() || std::abs(nv.norm() - 1) > 1e-6)
        throw Error(
            fmt::format("{}: the normal of node {} has length {} (unit normals are required)", name, i, nv.norm()));
      if (!std::isfinite(bc.normal_value[i]))
        throw Error(fmt::format("{}: the normal value of node {} is not finite", name, i));
      normal[static_cast<std::size_t>(i)] = nv.normalized();
      const Eigen::Matrix<double, 1, 6> g = nv.transpose() * R;
      G += g.transpose() * g;
    }
  }
  const Eigen::Matrix<double, 6, 1> eig = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>(G).eigenvalues();
  if (!(eig[0] > 1e-9 * std::max(eig[5], 1e-300)))
    throw Error(
        fmt::format("{}: the displacement conditions do not remove every rigid motion (the constrained "
                    "directions span only {} of the 6 rigid modes): the problem is singular",
                    name, (eig.array() > 1e-9 * std::max(eig[5], 1e-300)).count()));
  return normal;
}

// Node frames: normal nodes rotated to (n, t1, t2), u = Q ũ; `frame` gets each surface node's
// rotation (identity but at normal nodes). Returns Qᵀ K Q.
Sparse stiffness_in_node_frames(const Sparse& K, const BoundaryConditions& bc,
                                const std::vector<Eigen::Vector3d>& normal, int N,
                                std::vector<Eigen::Matrix3d>& frame) {
  const int n = static_cast<int>(frame.size());
  std::vector<Eigen::Triplet<double>> q;
  for (int a = 0; a < N; ++a) {
    if (a < n && is_normal(bc, a)) {
      const Eigen::Vector3d nv = normal[static_cast<std::size_t>(a)];
      const Eigen::Vector3d helper = std::abs(nv[0]) < 0.6 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
      const Eigen::Vector3d t1 = nv.cross(helper).normalized(), t2 = nv.cross(t1);
      Eigen::Matrix3d R;
      R << nv, t1, t2;
      frame[static_cast<std::size_t>(a)] = R;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) q.emplace_back(3 * a + r, 3 * a + c, R(r, c));
    } else {
      for (int c = 0; c < 3; ++c) q.emplace_back(3 * a + c, 3 * a + c, 1.0);
    }
  }
  Sparse Q(3 * N, 3 * N);
  Q.setFromTriplets(q.begin(), q.end());
  return Sparse(Q.transpose() * K * Q);
}

// Loads (3N, global frame): the known traction field (traction nodes: p; normal nodes: the
// tangential part) through the consistent surface load S, and the body force through ∫ N_a dV.
Eigen::VectorXd known_loads(const BoundaryConditions& bc, const std::vector<Eigen::Vector3d>& normal, const Sparse& S,
                            const Eigen::VectorXd& body, int N) {
  const int n = static_cast<int>(normal.size());
  Eigen::VectorXd f = Eigen::VectorXd::Zero(3 * N);
  for (int j = 0; j < n; ++j) {
    const NodeCondition t = bc.type[static_cast<std::size_t>(j)];
    if (t == NodeCondition::displacement) continue;
    Eigen::Vector3d p = bc.value.row(j).transpose();
    if (t == NodeCondition::normal_displacement)
      p -= normal[static_cast<std::size_t>(j)] * normal[static_cast<std::size_t>(j)].dot(p);
    if (p.isZero(0)) continue;
    for (Sparse::InnerIterator it(S, j); it; ++it) f.segment<3>(3 * it.row()) += it.value() * p;
  }
  if (!bc.body_force.isZero(0))
    for (int a = 0; a < N; ++a) f.segment<3>(3 * a) += body[a] * bc.body_force;
  return f;
}

// Constrained dofs (per dof, 3N): displacement nodes (and, quadratic, mid nodes of edges between
// two), the n dof of normal nodes.
std::vector<std::uint8_t> constrained_dof_flags(const TetMesh& mesh, const BoundaryConditions& bc) {
  const int n = mesh.num_surface_vertices, N = mesh.num_nodes();
  std::vector<std::uint8_t> disp_fixed(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i)
    disp_fixed[static_cast<std::size_t>(i)] = bc.type[static_cast<std::size_t>(i)] == NodeCondition::displacement;
  std::vector<std::uint8_t> flag(static_cast<std::size_t>(3 * N), 0);
  std::vector<std::uint8_t> node_fixed(static_cast<std::size_t>(N), 0);
  for (int i = 0; i < n; ++i) node_fixed[static_cast<std::size_t>(i)] = disp_fixed[static_cast<std::size_t>(i)];
  if (mesh.order == 2)
    for (int fc = 0; fc < mesh.surface_faces.rows(); ++fc)
      for (int e = 0; e < 3; ++e)
        if (disp_fixed[static_cast<std::size_t>(mesh.surface_faces(fc, e))] &&
            disp_fixed[static_cast<std::size_t>(mesh.surface_faces(fc, (e + 1) % 3))])
          node_fixed[static_cast<std::size_t>(
              mesh.surface_face_mid[static_cast<std::size_t>(fc)][static_cast<std::size_t>(e)])] = 1;
  for (int a = 0; a < N; ++a)
    for (int c = 0; c < 3; ++c) flag[static_cast<std::size_t>(3 * a + c)] = node_fixed[static_cast<std::size_t>(a)];
  for (int i = 0; i < n; ++i)
    if (is_normal(bc, i)) flag[static_cast<std::size_t>(3 * i)] = 1;
  return flag;
}

// The prescribed value of every constrained dof D[r]: the n dof of a normal node its normal
// value; displacement nodes and mid nodes the hat interpolation of the vertex values.
Eigen::MatrixXd prescribed_values(const std::vector<Eigen::Index>& D, const BoundaryConditions& bc, const Sparse& Tt,
                                  int n) {
  Eigen::MatrixXd ubar(static_cast<Eigen::Index>(D.size()), 1);
  for (std::size_t r = 0; r < D.size(); ++r) {
    const Eigen::Index a = D[r] / 3, ax = D[r] % 3;
    if (a < n && is_normal(bc, a)) {
      ubar(static_cast<Eigen::Index>(r), 0) = bc.normal_value[a];  // the n dof
      continue;
    }
    double v = 0;  // displacement nodes, mid nodes: the hat interpolation of the vertex values
    for (Sparse::InnerIterator it(Tt, a); it; ++it) v += it.value() * bc.value(it.row(), ax);
    ubar(static_cast<Eigen::Index>(r), 0) = v;
  }
  return ubar;
}

// The unknown tractions of the constrained surface nodes: full p at displacement nodes (3 each),
// n·p at normal nodes (1 each), starting at offset[i] (-1: none), nq in all.
struct SupportUnknowns {
  std::vector<int> offset;
  int nq = 0;
};
SupportUnknowns support_unknowns(const BoundaryConditions& bc, int n) {
  SupportUnknowns s;
  s.offset.assign(static_cast<std::size_t>(n), -1);
  for (int i = 0; i < n; ++i) {
    const NodeCondition t = bc.type[static_cast<std::size_t>(i)];
    if (t == NodeCondition::displacement) s.offset[static_cast<std::size_t>(i)] = s.nq, s.nq += 3;
    if (t == NodeCondition::normal_displacement) s.offset[static_cast<std::size_t>(i)] = s.nq, s.nq += 1;
  }
  return s;
}

// Vertex residuals in the constrained directions: ρ_i = P_iᵀ (Tᵀ r)_i. Displacement nodes gather
// their own and their fixed mid nodes' reactions (global frame); normal nodes their n dof.
Eigen::VectorXd vertex_residuals(const std::vector<Eigen::Index>& D, const Eigen::MatrixXd& reactions,
                                 const BoundaryConditions& bc, const Sparse& Tt, const SupportUnknowns& unknowns,
                                 int n) {
  Eigen::VectorXd rho = Eigen::VectorXd::Zero(unknowns.nq);
  for (std::size_t r = 0; r < D.size(); ++r) {
    const Eigen::Index a = D[r] / 3, ax = D[r] % 3;
    if (a < n && is_normal(bc, a)) {
      rho[unknowns.offset[static_cast<std::size_t>(a)]] += reactions(static_cast<Eigen::Index>(r), 0);
      continue;
    }
    for (Sparse::InnerIterator it(Tt, a); it; ++it)
      if (bc.type[static_cast<std::size_t>(it.row())] == NodeCondition::displacement)
        rho[unknowns.offset[static_cast<std::size_t>(it.row())] + ax] +=
            it.value() * reactions(static_cast<Eigen::Index>(r), 0);
  }
  return rho;
}

// The Galerkin system C q = ρ, C_(i)(k) = M_ik P_iᵀ P_k, solved for the unknown tractions q.
Eigen::VectorXd solve_support_tractions(const Sparse& M, const BoundaryConditions& bc,
                                        const std::vector<Eigen::Vector3d>& normal, const SupportUnknowns& unknowns,
                                        const Eigen::VectorXd& rho, const std::string& name) {
  const std::vector<int>& unknown_start = unknowns.offset;
  std::vector<Eigen::Triplet<double>> ct;
  auto P = [&](int i) -> Eigen::MatrixXd {
    if (bc.type[static_cast<std::size_t>(i)] == NodeCondition::displacement) return Eigen::Matrix3d::Identity();
    return normal[static_cast<std::size_t>(i)];
  };
  for (int k = 0; k < M.outerSize(); ++k) {
    if (unknown_start[static_cast<std::size_t>(k)] < 0) continue;
    const Eigen::MatrixXd Pk = P(k);
    for (Sparse::InnerIterator it(M, k); it; ++it) {
      const int i = static_cast<int>(it.row());
      if (unknown_start[static_cast<std::size_t>(i)] < 0) continue;
      const Eigen::MatrixXd block = it.value() * (P(i).transpose() * Pk);
      for (Eigen::Index r = 0; r < block.rows(); ++r)
        for (Eigen::Index c = 0; c < block.cols(); ++c)
          ct.emplace_back(unknown_start[static_cast<std::size_t>(i)] + r,
                          unknown_start[static_cast<std::size_t>(k)] + c, block(r, c));
    }
  }
  Sparse C(unknowns.nq, unknowns.nq);
  C.setFromTriplets(ct.begin(), ct.end());
  Eigen::SimplicialLDLT<Sparse> cs(C);
  if (cs.info() != Eigen::Success) throw Error(fmt::format("{}: the support traction system is singular", name));
  return cs.solve(rho);
}

// The surface displacements (u, 3N, global frame) and tractions: given at traction nodes, q at
// displacement nodes, the given tangential part plus q n at normal nodes.
BoundarySolution boundary_solution(const Eigen::MatrixXd& u, const Eigen::VectorXd& q, const BoundaryConditions& bc,
                                   const std::vector<Eigen::Vector3d>& normal, const SupportUnknowns& unknowns) {
  const int n = static_cast<int>(normal.size());
  BoundarySolution out;
  out.displacement.resize(n, 3);
  out.traction.resize(n, 3);
  for (int i = 0; i < n; ++i) {
    out.displacement.row(i) = u.block<3, 1>(3 * i, 0).transpose();
    const NodeCondition t = bc.type[static_cast<std::size_t>(i)];
    if (t == NodeCondition::traction) {
      out.traction.row(i) = bc.value.row(i);
    } else if (t == NodeCondition::displacement) {
      out.traction.row(i) = q.segment<3>(unknowns.offset[static_cast<std::size_t>(i)]).transpose();
    } else {
      const Eigen::Vector3d nv = normal[static_cast<std::size_t>(i)], p = bc.value.row(i).transpose();
      out.traction.row(i) = (p - nv * nv.dot(p) + q[unknowns.offset[static_cast<std::size_t>(i)]] * nv).transpose();
    }
  }
  return out;
}
}  // namespace

BoundarySolution FemReferenceSolver::solve(const BoundaryConditions& bc) const {
  auto t0 = std::chrono::steady_clock::now();
  const int n = mesh_.num_surface_vertices, N = mesh_.num_nodes();
  const bool any_normal = check_condition_sizes(bc, n, name_);
  const std::vector<Eigen::Vector3d> normal = check_rigid_modes(mesh_, bc, name_);
  const Data& d = *data_;
  std::vector<Eigen::Matrix3d> frame(static_cast<std::size_t>(n), Eigen::Matrix3d::Identity());
  const Sparse K = any_normal ? stiffness_in_node_frames(d.K, bc, normal, N, frame) : d.K;
  Eigen::VectorXd f = known_loads(bc, normal, d.S, d.body, N);
  const std::vector<std::uint8_t> flag = constrained_dof_flags(mesh_, bc);
  // Loads in the node frames: f̃ = Qᵀ f.
  for (int i = 0; i < n; ++i)
    if (is_normal(bc, i)) f.segment<3>(3 * i) = frame[static_cast<std::size_t>(i)].transpose() * f.segment<3>(3 * i);
  stats_ = FemSolveStatistics{};
  stats_.assemble_seconds = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  const std::string what = name_ + ": the reduced stiffness matrix";
  const DirichletSolver solver(K, flag, what.c_str());
  stats_.factor_seconds = seconds_since(t0);
  stats_.dofs = 3 * static_cast<std::int64_t>(N);
  stats_.constrained_dofs = static_cast<std::int64_t>(solver.constrained_dofs().size());
  stats_.factor_nonzeros = solver.cholesky().factor_nonzeros();

  t0 = std::chrono::steady_clock::now();
  const auto& D = solver.constrained_dofs();
  Eigen::MatrixXd u, reactions;
  solver.solve(f, prescribed_values(D, bc, d.Tt, n), u, reactions);
  // Back to the global frame.
  for (int i = 0; i < n; ++i)
    if (is_normal(bc, i)) u.block<3, 1>(3 * i, 0) = frame[static_cast<std::size_t>(i)] * u.block<3, 1>(3 * i, 0);
  const SupportUnknowns unknowns = support_unknowns(bc, n);
  const Eigen::VectorXd rho = vertex_residuals(D, reactions, bc, d.Tt, unknowns, n);
  const Eigen::VectorXd q = solve_support_tractions(d.M, bc, normal, unknowns, rho, name_);
  BoundarySolution out = boundary_solution(u, q, bc, normal, unknowns);
  stats_.solve_seconds = seconds_since(t0);
  return out;
}

}  // namespace gf
