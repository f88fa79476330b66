// The finite element backend (docs/algorithms.md §4 last paragraph): TetGen meshes that keep
// the surface, the element matrices (rigid modes, patch test, consistent loads), the FEM Green's
// functions in the BEM's meaning (reciprocity, equilibrium, E-scaling, materials), the FEM
// reference solver against the GF columns, and bad input. Small meshes only (42-162 vertices).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>
#include <string>

#include <Eigen/Dense>

#include "fem_fixtures.h"
#include "gf/core/error.h"
#include "gf/fem/fem_assembly.h"
#include "gf/fem/fem_greens_functions.h"
#include "gf/fem/fem_materials.h"
#include "gf/fem/fem_reference_solver.h"
#include "gf/fem/tet_mesh.h"
#include "gf/mesh/multires_mesh.h"
#include "gf/mesh/shapes.h"

using namespace gf;
using namespace gf::test_fem;

namespace {

Eigen::Matrix<double, Eigen::Dynamic, 6> rigid_modes(const MatrixX3d& X, int nodes) {
  Eigen::Matrix<double, Eigen::Dynamic, 6> R = Eigen::Matrix<double, Eigen::Dynamic, 6>::Zero(3 * nodes, 6);
  for (int a = 0; a < nodes; ++a) {
    const Eigen::Vector3d x = X.row(a).transpose();
    for (int k = 0; k < 3; ++k) {
      R.block<3, 1>(3 * a, k) = Eigen::Vector3d::Unit(k);
      R.block<3, 1>(3 * a, 3 + k) = Eigen::Vector3d::Unit(k).cross(x);
    }
  }
  return R;
}

const TetMesh& linear_mesh() {
  static const TetMesh m = tetrahedralise(sphere(2).surface, TetMeshOptions{1.5, 0.01, 1}, "icosphere2");
  return m;
}
const TetMesh& quadratic_mesh() {
  static const TetMesh m = make_quadratic(linear_mesh());
  return m;
}

}  // namespace

// ------------------------------------------------------------------------------------------------
// Tetrahedral meshes

TEST(FemTetMesh, KeepsTheSurfaceAndFillsTheVolume) {
  const Sphere s = sphere(2);
  const TetMesh& m = linear_mesh();
  ASSERT_EQ(m.num_surface_vertices, s.surface.num_vertices());
  EXPECT_EQ(m.nodes.topRows(m.num_surface_vertices), s.surface.V);  // bit for bit, same order
  EXPECT_EQ(m.surface_faces, s.surface.F);
  const TetQuality q = tet_quality(m);
  // The tetrahedra fill the polyhedron exactly: their volumes sum to its enclosed volume.
  EXPECT_NEAR(q.total_volume, enclosed_volume(s.surface), 1e-12 * q.total_volume);
  EXPECT_GT(q.min_volume, 0);
  EXPECT_LE(q.max_volume, 0.01 * (1 + 1e-12));            // TetGen's -a bound
  EXPECT_GT(m.num_corner_nodes, m.num_surface_vertices);  // interior Steiner points
  std::printf("162-vertex sphere: %d tetrahedra, %d nodes; radius-edge <= %.3f, min dihedral %.2f deg\n", m.num_tets(),
              m.num_nodes(), q.max_radius_edge_ratio, q.min_dihedral_degrees);
  // Boundary faces (used by one tetrahedron) are exactly the surface triangles.
  std::map<std::array<int, 3>, int> count;
  const int face_of[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  for (int e = 0; e < m.num_tets(); ++e)
    for (const auto& f : face_of) {
      std::array<int, 3> t{m.tets(e, f[0]), m.tets(e, f[1]), m.tets(e, f[2])};
      std::sort(t.begin(), t.end());
      ++count[t];
    }
  int boundary = 0;
  for (const auto& [t, c] : count) boundary += c == 1;
  EXPECT_EQ(boundary, s.surface.num_faces());
  // A smaller volume bound gives more tetrahedra; the same input gives the same mesh.
  const TetMesh finer = tetrahedralise(s.surface, TetMeshOptions{1.5, 0.002, 1});
  EXPECT_GT(finer.num_tets(), 2 * m.num_tets());
  const TetMesh again = tetrahedralise(s.surface, TetMeshOptions{1.5, 0.01, 1});
  EXPECT_EQ(again.tets, m.tets);
  EXPECT_EQ(again.nodes, m.nodes);
}

TEST(FemTetMesh, QuadraticNodesAreEdgeMidpoints) {
  const TetMesh& l = linear_mesh();
  const TetMesh& q = quadratic_mesh();
  ASSERT_EQ(q.nodes_per_tet(), 10);
  EXPECT_EQ(q.num_corner_nodes, l.num_nodes());
  // Euler for a ball: V - E + F - T = 1, so E = V + F - T - 1 with F = (4T + boundary faces) / 2.
  const auto faces = (4 * l.num_tets() + l.surface_faces.rows()) / 2;
  EXPECT_EQ(q.num_nodes() - l.num_nodes(), l.num_nodes() + faces - l.num_tets() - 1);
  const int edge[6][2] = {{0, 1}, {1, 2}, {2, 0}, {0, 3}, {1, 3}, {2, 3}};
  for (int e = 0; e < q.num_tets(); ++e)
    for (int k = 0; k < 6; ++k)
      ASSERT_LT((q.nodes.row(q.tets(e, 4 + k)) -
                 0.5 * (q.nodes.row(q.tets(e, edge[k][0])) + q.nodes.row(q.tets(e, edge[k][1]))))
                    .norm(),
                1e-15);
  for (int f = 0; f < q.surface_faces.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int mid = q.surface_face_mid[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)];
      EXPECT_LT(
          (q.nodes.row(mid) - 0.5 * (q.nodes.row(q.surface_faces(f, k)) + q.nodes.row(q.surface_faces(f, (k + 1) % 3))))
              .norm(),
          1e-15);
    }
}

TEST(FemTetMesh, SelfIntersectingSurfaceGetsTetGensMessage) {
  // A torus whose tube radius exceeds its major radius passes through itself near the axis.
  const TriMesh torus = make_torus(0.5, 0.7, 24, 12);
  try {
    tetrahedralise(torus, TetMeshOptions{}, "crossed.obj");
    FAIL() << "TetGen meshed a self-intersecting surface";
  } catch (const UsageError& e) {
    FAIL() << e.what();
  } catch (const Error& e) {
    const std::string what = e.what();
    std::printf("%s\n", what.c_str());
    EXPECT_NE(what.find("crossed.obj: TetGen cannot tetrahedralise the surface"), std::string::npos) << what;
    EXPECT_NE(what.find("self-intersect"), std::string::npos) << what;
  }
  EXPECT_THROW(tetrahedralise(sphere(1).surface, TetMeshOptions{0.9, 0, 1}), UsageError);
  EXPECT_THROW(tetrahedralise(sphere(1).surface, TetMeshOptions{1.5, -1, 1}), UsageError);
  EXPECT_THROW(tetrahedralise(sphere(1).surface, TetMeshOptions{1.5, 0, 3}), UsageError);
}

// ------------------------------------------------------------------------------------------------
// Element matrices and loads

TEST(FemAssembly, ElementStiffnessIsSymmetricWithTheSixRigidModesAsNullSpace) {
  const Matrix6d D = isotropic_material(2.0, 0.3).elasticity();
  FemMaterial ortho;
  ortho.orthotropic = true;
  ortho.ex = 3, ortho.ey = 1, ortho.ez = 0.5, ortho.nu_xy = 0.2, ortho.nu_xz = 0.3, ortho.nu_yz = 0.25;
  ortho.g_xy = 0.8, ortho.g_xz = 0.4, ortho.g_yz = 0.3;
  for (const TetMesh* m : {&linear_mesh(), &quadratic_mesh()})
    for (const Matrix6d& Dm : {D, ortho.elasticity()}) {
      const int e = m->num_tets() / 2, k = m->nodes_per_tet();
      const Eigen::MatrixXd Ke = element_stiffness(*m, e, Dm);
      EXPECT_LT(asymmetry(Ke), 1e-14);
      MatrixX3d X(k, 3);
      for (int a = 0; a < k; ++a) X.row(a) = m->nodes.row(m->tets(e, a));
      EXPECT_LT((Ke * rigid_modes(X, k)).cwiseAbs().maxCoeff(), 1e-12 * Ke.cwiseAbs().maxCoeff());
      const Eigen::VectorXd ev = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Ke).eigenvalues();
      EXPECT_LT(std::abs(ev[5]), 1e-12 * ev.maxCoeff());
      EXPECT_GT(ev[6], 1e-6 * ev.maxCoeff()) << "order " << m->order;  // no spurious zero-energy modes
    }
}

// A linear displacement field is reproduced exactly: K u equals the consistent nodal forces of
// the constant stress's face tractions σ n on the surface, and zero inside (the patch test).
TEST(FemAssembly, PatchTestLinearFieldsAreExact) {
  Eigen::Matrix3d G;
  G << 0.3, -0.1, 0.2, 0.05, -0.2, 0.1, 0.15, 0.07, 0.4;
  FemMaterial ortho;
  ortho.orthotropic = true;
  ortho.ex = 3, ortho.ey = 1, ortho.ez = 0.5, ortho.nu_xy = 0.2, ortho.nu_xz = 0.3, ortho.nu_yz = 0.25;
  ortho.g_xy = 0.8, ortho.g_xz = 0.4, ortho.g_yz = 0.3;
  for (const TetMesh* m : {&linear_mesh(), &quadratic_mesh()})
    for (const FemMaterial& mat : {isotropic_material(5.0, 0.35), ortho}) {
      const Matrix6d D = mat.elasticity();
      const Eigen::SparseMatrix<double> K =
          assemble_stiffness(*m, {D}, std::vector<int>(static_cast<std::size_t>(m->num_tets()), 0));
      Eigen::VectorXd u(3 * m->num_nodes());
      for (int a = 0; a < m->num_nodes(); ++a)
        u.segment<3>(3 * a) = G * m->nodes.row(a).transpose() + Eigen::Vector3d(0.1, -0.2, 0.3);
      const Eigen::Matrix3d eps = 0.5 * (G + G.transpose());
      Eigen::Matrix<double, 6, 1> ev;
      ev << eps(0, 0), eps(1, 1), eps(2, 2), 2 * eps(1, 2), 2 * eps(2, 0), 2 * eps(0, 1);
      const Eigen::Matrix<double, 6, 1> sv = D * ev;
      Eigen::Matrix3d sigma;
      sigma << sv[0], sv[5], sv[4], sv[5], sv[1], sv[3], sv[4], sv[3], sv[2];
      // Expected nodal forces: per face, ∫ N_a (σ n) dA: linear A/3 per corner; quadratic 0 per
      // corner and A/3 per mid node.
      Eigen::VectorXd f = Eigen::VectorXd::Zero(3 * m->num_nodes());
      for (int t = 0; t < m->surface_faces.rows(); ++t) {
        const Eigen::Vector3d p0 = m->nodes.row(m->surface_faces(t, 0)), p1 = m->nodes.row(m->surface_faces(t, 1)),
                              p2 = m->nodes.row(m->surface_faces(t, 2));
        const Eigen::Vector3d an = 0.5 * (p1 - p0).cross(p2 - p0);  // area times unit normal
        for (int k = 0; k < 3; ++k) {
          const int a = m->order == 1 ? m->surface_faces(t, k)
                                      : m->surface_face_mid[static_cast<std::size_t>(t)][static_cast<std::size_t>(k)];
          f.segment<3>(3 * a) += sigma * an / 3.0;
        }
      }
      EXPECT_LT((K * u - f).cwiseAbs().maxCoeff(), 1e-12 * f.cwiseAbs().maxCoeff()) << "order " << m->order;
    }
}

TEST(FemAssembly, ConsistentLoadsSumToAreasAndVolume) {
  const Sphere s = sphere(2);
  const Eigen::VectorXd area = nodal_areas(s.surface.V, s.surface.F, s.surface.num_vertices());
  const Eigen::SparseMatrix<double> M = boundary_mass_matrix(s.surface);
  EXPECT_LT((Eigen::MatrixXd(M) * Eigen::VectorXd::Ones(M.cols()) - area).cwiseAbs().maxCoeff(), 1e-15);
  for (const TetMesh* m : {&linear_mesh(), &quadratic_mesh()}) {
    const Eigen::SparseMatrix<double> S = surface_load_matrix(*m), T = surface_vertex_transfer(*m);
    // Each hat's nodal forces sum to its area; the hats in the node basis give back M = Tᵀ S.
    const Eigen::VectorXd colsum = Eigen::RowVectorXd::Ones(S.rows()) * S;
    EXPECT_LT((colsum - area).cwiseAbs().maxCoeff(), 1e-15) << "order " << m->order;
    EXPECT_LT(Eigen::MatrixXd(Eigen::SparseMatrix<double>(T.transpose() * S) - M).cwiseAbs().maxCoeff(), 1e-15);
    // The hats sum to one on the surface (partition of unity in the node basis).
    const Eigen::VectorXd tsum = T * Eigen::VectorXd::Ones(T.cols());
    for (int a = 0; a < m->num_nodes(); ++a)
      ASSERT_NEAR(tsum[a], a < m->num_surface_vertices || (m->order == 2 && tsum[a] != 0) ? 1.0 : 0.0, 1e-15);
    EXPECT_NEAR(body_load_vector(*m).sum(), enclosed_volume(s.surface), 1e-13);
  }
}

// ------------------------------------------------------------------------------------------------
// Green's functions

namespace {
const Material reference{1.0, 0.3};

FemGreensFunctions gfs_on(const TetMesh& m, const std::vector<std::uint8_t>& fixed, const Material& mat = reference,
                          GreensColumns columns = GreensColumns::free_nodes, const FemGreensOptions& opt = {}) {
  GreensRequest r;
  r.columns = columns;
  return compute_fem_greens_functions(m, fixed, mat, r, opt);
}
}  // namespace

// Betti with consistent loads: (M Ξ_ff)_ij = ∫ φ_i u^(j) = Sᵀ K⁻¹ S, symmetric to round-off on
// linear tetrahedra (where the surface rows are all of u on Γ).
TEST(FemGreensFunctions, ReciprocityMXiIsSymmetricToRoundOff) {
  const Sphere s = sphere(2);
  const FemGreensFunctions g = gfs_on(linear_mesh(), s.fixed);
  const auto rows = free_dofs(s.fixed);
  const Eigen::Index k = static_cast<Eigen::Index>(rows.size());
  ASSERT_EQ(g.gfs.xi.cols(), k);
  Eigen::MatrixXd xff(k, k);
  for (Eigen::Index r = 0; r < k; ++r) xff.row(r) = g.gfs.xi.row(rows[static_cast<std::size_t>(r)]);
  // M restricted to the free vertices, block-expanded over the three axes.
  const Eigen::MatrixXd M = Eigen::MatrixXd(boundary_mass_matrix(s.surface));
  Eigen::MatrixXd Mf = Eigen::MatrixXd::Zero(k, k);
  for (Eigen::Index a = 0; a < k; ++a)
    for (Eigen::Index b = 0; b < k; ++b)
      if (a % 3 == b % 3) Mf(a, b) = M(rows[static_cast<std::size_t>(a)] / 3, rows[static_cast<std::size_t>(b)] / 3);
  const double asym = asymmetry(Mf * xff), lumped = asymmetry(xff);
  std::printf("linear tets, 162 vertices: asymmetry of M Xi_ff %.2e (Xi_ff alone %.2e)\n", asym, lumped);
  EXPECT_LT(asym, 1e-11);
  EXPECT_GT(lumped, 1e-4);  // without M the symmetry is only up to mass lumping
}

// Every column is in equilibrium: the support tractions' vertex forces M_ff p_f (the reactions,
// projected on the fixed hats) balance the unit traction hat, Σ = -a_j e_axis, and its moment
// (exact: the reactions of K u = f balance f, and Σ_i x_i φ_i = x on the flat surface); B's balance
// -V e_c. The hat field Σ_fixed φ_i p_i itself carries a slightly different total, Σ_i a_i p_i:
// M_ff leaves out the mass its hats share with free neighbours (printed; O(h) at the junction).
TEST(FemGreensFunctions, SupportReactionsBalanceTheLoads) {
  const Sphere s = sphere(2);
  const Eigen::VectorXd area = nodal_areas(s.surface.V, s.surface.F, s.surface.num_vertices());
  const Eigen::MatrixXd M = Eigen::MatrixXd(boundary_mass_matrix(s.surface));
  const double volume = enclosed_volume(s.surface);
  const int n = s.surface.num_vertices();
  Eigen::MatrixXd Mff = M;
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < n; ++k)
      if (!s.fixed[static_cast<std::size_t>(i)] || !s.fixed[static_cast<std::size_t>(k)]) Mff(i, k) = 0;
  for (const TetMesh* m : {&linear_mesh(), &quadratic_mesh()}) {
    GreensRequest r;
    const FemGreensFunctions g = compute_fem_greens_functions(*m, s.fixed, reference, r);
    double worst_force = 0, worst_moment = 0, worst_hat_total = 0;
    for (Eigen::Index c = 0; c < g.gfs.xi.cols() + 3; ++c) {
      const bool body = c >= g.gfs.xi.cols();
      const Eigen::VectorXd col =
          body ? Eigen::VectorXd(g.gfs.body_force.col(c - g.gfs.xi.cols())) : Eigen::VectorXd(g.gfs.xi.col(c));
      Eigen::MatrixXd p = Eigen::MatrixXd::Zero(n, 3);
      for (int i = 0; i < n; ++i)
        if (s.fixed[static_cast<std::size_t>(i)]) p.row(i) = col.segment<3>(3 * i).transpose();
      const Eigen::MatrixXd rp = Mff * p;
      Eigen::Vector3d force = Eigen::Vector3d::Zero(), moment = Eigen::Vector3d::Zero(),
                      hat_total = Eigen::Vector3d::Zero();
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector3d ri = rp.row(i).transpose();
        force += ri;
        moment += Eigen::Vector3d(s.surface.V.row(i)).cross(ri);
        hat_total += area[i] * Eigen::Vector3d(p.row(i).transpose());
      }
      Eigen::Vector3d load_force, load_moment = Eigen::Vector3d::Zero();
      if (body) {
        load_force = volume * Eigen::Vector3d::Unit(c - g.gfs.xi.cols());
        load_moment =
            volume * Eigen::Vector3d::Zero();  // the centroid of a sphere: moment about 0 vanishes only approximately
      } else {
        const int j = g.gfs.column_nodes[static_cast<std::size_t>(c / 3)];
        load_force = area[j] * Eigen::Vector3d::Unit(c % 3);
        for (int i = 0; i < n; ++i)
          load_moment += M(i, j) * Eigen::Vector3d(s.surface.V.row(i)).cross(Eigen::Vector3d::Unit(c % 3));
        worst_moment = std::max(worst_moment, (moment + load_moment).norm() / area[j]);
      }
      worst_force = std::max(worst_force, (force + load_force).norm() / load_force.norm());
      worst_hat_total = std::max(worst_hat_total, (hat_total + load_force).norm() / load_force.norm());
    }
    std::printf(
        "order %d: worst force imbalance %.2e, moment imbalance %.2e; hat-field total differs by up to %.1f%%\n",
        m->order, worst_force, worst_moment, 100 * worst_hat_total);
    EXPECT_LT(worst_force, 1e-10);
    EXPECT_LT(worst_moment, 1e-10);
  }
}

// E-scaled units: the numbers do not depend on E; a uniform region material E2 everywhere is the
// homogeneous body of modulus E2 (displacements scaled by E / E2, support tractions unchanged).
TEST(FemGreensFunctions, EScalingAndUniformRegions) {
  const Sphere s = sphere(1);
  const TetMesh m = tetrahedralise(s.surface, TetMeshOptions{1.5, 0.05, 1});
  const FemGreensFunctions g1 = gfs_on(m, s.fixed);
  const FemGreensFunctions g7 = gfs_on(m, s.fixed, Material{7.0, 0.3});
  EXPECT_LT((g1.gfs.xi - g7.gfs.xi).cwiseAbs().maxCoeff(), 1e-12 * g1.gfs.xi.cwiseAbs().maxCoeff());
  EXPECT_LT((g1.gfs.body_force - g7.gfs.body_force).cwiseAbs().maxCoeff(),
            1e-12 * g1.gfs.body_force.cwiseAbs().maxCoeff());
  FemGreensOptions opt;
  opt.materials.regions.push_back(parse_material_rule("all=4,0.3", "test"));
  const FemGreensFunctions g4 = gfs_on(m, s.fixed, reference, GreensColumns::free_nodes, opt);
  EXPECT_EQ(g4.stats.tets_per_material[1], m.num_tets());
  for (int i = 0; i < s.surface.num_vertices(); ++i) {
    const double factor = s.fixed[static_cast<std::size_t>(i)] ? 1.0 : 0.25;
    EXPECT_LT((g4.gfs.xi.middleRows(3 * i, 3) - factor * g1.gfs.xi.middleRows(3 * i, 3)).cwiseAbs().maxCoeff(),
              1e-12 * g1.gfs.xi.cwiseAbs().maxCoeff());
  }
}

// A stiff core makes the body stiffer (every free self-displacement u_j·e under its own load
// smaller, the energy argument), and the core is counted.
TEST(FemGreensFunctions, StiffCoreStiffensTheBody) {
  const Sphere s = sphere(2);
  FemGreensOptions opt;
  opt.materials.regions.push_back(parse_material_rule("sphere:0,0,0,0.6=50,0.3", "test"));
  const FemGreensFunctions soft = gfs_on(linear_mesh(), s.fixed);
  const FemGreensFunctions hard = gfs_on(linear_mesh(), s.fixed, reference, GreensColumns::free_nodes, opt);
  EXPECT_GT(hard.stats.tets_per_material[1], 20);
  EXPECT_GT(hard.stats.tets_per_material[0], 20);
  double ratio_max = 0;
  for (std::size_t c = 0; c < 3 * soft.gfs.column_nodes.size(); ++c) {
    const Eigen::Index row = 3 * soft.gfs.column_nodes[c / 3] + static_cast<Eigen::Index>(c % 3);
    ASSERT_GT(soft.gfs.xi(row, static_cast<Eigen::Index>(c)), 0);
    const double ratio =
        hard.gfs.xi(row, static_cast<Eigen::Index>(c)) / soft.gfs.xi(row, static_cast<Eigen::Index>(c));
    EXPECT_LT(ratio, 1.0 + 1e-12);
    ratio_max = std::max(ratio_max, ratio);
  }
  std::printf("stiff core: self-displacements at most %.3f of the homogeneous body's\n", ratio_max);
}

// Responses to given specified values are Ξ_all vbar (the columns are responses to unit values).
TEST(FemGreensFunctions, ResponsesAreCombinationsOfAllColumns) {
  const Sphere s = sphere(1);
  const TetMesh m = make_quadratic(tetrahedralise(s.surface, TetMeshOptions{1.5, 0.05, 1}));
  GreensRequest r;
  r.columns = GreensColumns::all_nodes;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  r.specified = Eigen::MatrixXd::NullaryExpr(3 * s.surface.num_vertices(), 2, [&] { return u(rng); });
  const FemGreensFunctions g = compute_fem_greens_functions(m, s.fixed, reference, r);
  ASSERT_EQ(g.gfs.xi.cols(), 3 * s.surface.num_vertices());
  const Eigen::MatrixXd combo = g.gfs.xi * r.specified;
  EXPECT_LT((combo - g.gfs.responses).cwiseAbs().maxCoeff(), 1e-10 * combo.cwiseAbs().maxCoeff());
  // A fixed column with unit displacement reproduces it: translating all fixed vertices rigidly
  // translates the body with no stress (Σ over the fixed columns of one axis).
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(3 * s.surface.num_vertices());
  for (int i = 0; i < s.surface.num_vertices(); ++i)
    if (s.fixed[static_cast<std::size_t>(i)]) sum += g.gfs.xi.col(3 * i + 1);
  for (int i = 0; i < s.surface.num_vertices(); ++i) {
    const Eigen::Vector3d expect =
        s.fixed[static_cast<std::size_t>(i)] ? Eigen::Vector3d(0, 0, 0) : Eigen::Vector3d(0, 1, 0);
    EXPECT_LT((sum.segment<3>(3 * i) - expect).norm(), 1e-10) << "vertex " << i;
  }
}

// ------------------------------------------------------------------------------------------------
// Reference solver

namespace {
BoundaryConditions rbvp_conditions(const Sphere& s, const Eigen::MatrixXd& traction, const Eigen::Vector3d& body) {
  BoundaryConditions bc = BoundaryConditions::traction_free(s.surface.num_vertices());
  for (int i = 0; i < s.surface.num_vertices(); ++i)
    if (s.fixed[static_cast<std::size_t>(i)])
      bc.type[static_cast<std::size_t>(i)] = NodeCondition::displacement;
    else
      bc.value.row(i) = traction.row(i);
  bc.body_force = body;
  return bc;
}
}  // namespace

// The reference problem solved directly equals the GF combination u = Ξ p + B b (physical units).
TEST(FemReferenceSolver, EqualsTheGreensFunctionColumnsForTheReferenceProblem) {
  const Sphere s = sphere(2);
  const Material mat{3.0, 0.3};
  for (const TetMesh* m : {&linear_mesh(), &quadratic_mesh()}) {
    MaterialLayout layout;
    layout.base = isotropic_material(mat.youngs_modulus, mat.poisson_ratio);
    layout.regions.push_back(parse_material_rule("z>0.3=12,0.4", "test"));
    FemGreensOptions opt;
    opt.materials = layout;
    GreensRequest r;
    const FemGreensFunctions g = compute_fem_greens_functions(*m, s.fixed, mat, r, opt);
    const FemReferenceSolver solver(*m, layout, "sphere");
    const int n = s.surface.num_vertices();
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    const Eigen::MatrixXd p = Eigen::MatrixXd::NullaryExpr(n, 3, [&] { return u(rng); });
    const Eigen::Vector3d b(0.1, -0.3, -2.0);
    const BoundarySolution sol = solver.solve(rbvp_conditions(s, p, b));
    // GF: specified tractions / E (scaled) at the free columns.
    Eigen::VectorXd vbar(3 * g.gfs.column_nodes.size());
    for (std::size_t c = 0; c < g.gfs.column_nodes.size(); ++c)
      vbar.segment<3>(3 * static_cast<Eigen::Index>(c)) = p.row(g.gfs.column_nodes[c]).transpose() / mat.youngs_modulus;
    const Eigen::VectorXd v = g.gfs.xi * vbar + g.gfs.body_force * (b / mat.youngs_modulus);
    double err_u = 0, err_p = 0, max_u = 0, max_p = 0;
    for (int i = 0; i < n; ++i) {
      if (s.fixed[static_cast<std::size_t>(i)]) {
        const Eigen::Vector3d pi = v.segment<3>(3 * i) * mat.youngs_modulus;  // scaled traction -> physical
        err_p = std::max(err_p, (pi - sol.traction.row(i).transpose()).norm());
        max_p = std::max(max_p, pi.norm());
        EXPECT_EQ(sol.displacement.row(i).norm(), 0.0);
      } else {
        err_u = std::max(err_u, (v.segment<3>(3 * i) - sol.displacement.row(i).transpose()).norm());
        max_u = std::max(max_u, v.segment<3>(3 * i).norm());
        EXPECT_EQ(sol.traction.row(i), p.row(i));
      }
    }
    std::printf("order %d: reference solver vs GF columns: displacement %.2e, support traction %.2e (relative)\n",
                m->order, err_u / max_u, err_p / max_p);
    EXPECT_LT(err_u, 1e-10 * max_u);
    EXPECT_LT(err_p, 1e-10 * max_p);
    EXPECT_GT(solver.last_statistics().factor_nonzeros, 0);
  }
}

// Frictionless contact (normal_displacement, zero tangential traction) with one normal n on a
// patch away from the support, linear tetrahedra: the solution u_A also solves the problem with the full displacement
// u_A given on the patch (its equations are a subset), and the patch tractions recovered there
// (M p = reactions, full vectors) are A's normal tractions (the reactions are along n, and M on the
// patch maps multiples of n to multiples of n). So both solves must agree to round-off; and n·u is
// the given value, the tangential traction zero (the normal part of the given value is ignored).
TEST(FemReferenceSolver, NormalDisplacementConditionsAreConsistent) {
  const Sphere s = sphere(2);
  for (const TetMesh* m : {&linear_mesh(), &quadratic_mesh()}) {
    MaterialLayout layout;
    layout.base = isotropic_material(2.0, 0.3);
    const FemReferenceSolver solver(*m, layout);
    const int n = s.surface.num_vertices();
    BoundaryConditions bc = rbvp_conditions(s, Eigen::MatrixXd::Zero(n, 3), Eigen::Vector3d(0, 0.1, -0.5));
    for (int i = 0; i < n; ++i)  // a traction elsewhere, so the patch is not the only load
      if (bc.type[static_cast<std::size_t>(i)] == NodeCondition::traction && s.surface.V(i, 0) > 0.5)
        bc.value(i, 0) = -0.2;
    const Eigen::Vector3d nv = Eigen::Vector3d(0.2, 0, 1).normalized();
    std::vector<int> contact;
    for (int i = 0; i < n; ++i)
      if (s.surface.V(i, 2) > 0.8) {
        contact.push_back(i);
        bc.type[static_cast<std::size_t>(i)] = NodeCondition::normal_displacement;
        bc.normal.row(i) = nv.transpose();
        bc.normal_value[i] = -0.05 * (s.surface.V(i, 2) - 0.7);
        bc.value.row(i) = 0.7 * nv.transpose();  // normal part: ignored
      }
    ASSERT_GT(contact.size(), 5u);
    const BoundarySolution a = solver.solve(bc);
    BoundaryConditions bd = bc;
    for (int i : contact) {
      EXPECT_NEAR(nv.dot(a.displacement.row(i).transpose()), bc.normal_value[i], 1e-14);
      const Eigen::Vector3d p = a.traction.row(i).transpose();
      EXPECT_LT((p - nv * nv.dot(p)).norm(), 1e-14);
      bd.type[static_cast<std::size_t>(i)] = NodeCondition::displacement;
      bd.value.row(i) = a.displacement.row(i);
    }
    // Quadratic tetrahedra: the normal constraint acts at the vertex nodes only, while displacement
    // conditions also fix the mid nodes between two such vertices: different problems; only the
    // conditions themselves are checked.
    if (m->order == 2) continue;
    const BoundarySolution d = solver.solve(bd);
    const double du = (a.displacement - d.displacement).cwiseAbs().maxCoeff() / a.displacement.cwiseAbs().maxCoeff();
    const double dp = (a.traction - d.traction).cwiseAbs().maxCoeff() / a.traction.cwiseAbs().maxCoeff();
    std::printf("order %d: contact vs displacement conditions: displacement %.2e, traction %.2e\n", m->order, du, dp);
    EXPECT_LT(du, 1e-11) << "order " << m->order;
    EXPECT_LT(dp, 1e-11) << "order " << m->order;
  }
}

TEST(FemReferenceSolver, RefusesSingularProblemsAndBadConditions) {
  const Sphere s = sphere(1);
  MaterialLayout layout;
  const FemReferenceSolver solver(s.surface, TetMeshOptions{}, layout, "ball.obj");
  const int n = s.surface.num_vertices();
  auto message = [&](const BoundaryConditions& bc) {
    try {
      solver.solve(bc);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  // All traction: rigid motions are free.
  EXPECT_NE(message(BoundaryConditions::traction_free(n)).find("rigid"), std::string::npos);
  // Normal conditions everywhere on a sphere leave the three rotations free.
  BoundaryConditions bc = BoundaryConditions::traction_free(n);
  for (int i = 0; i < n; ++i) {
    bc.type[static_cast<std::size_t>(i)] = NodeCondition::normal_displacement;
    bc.normal.row(i) = s.surface.V.row(i).normalized();
  }
  EXPECT_NE(message(bc).find("span only 3 of the 6 rigid modes"), std::string::npos) << message(bc);
  bc.normal.row(0) *= 2;
  EXPECT_NE(message(bc).find("unit normals"), std::string::npos);
  BoundaryConditions small = BoundaryConditions::traction_free(n - 1);
  EXPECT_NE(message(small).find("the model has 42 surface nodes"), std::string::npos) << message(small);
}

// ------------------------------------------------------------------------------------------------
// Bad input

TEST(FemMaterials, BadValuesAndRulesGetClearMessages) {
  auto usage = [](auto f) {
    try {
      f();
    } catch (const UsageError& e) {
      return std::string(e.what());
    }
    return std::string("no usage error");
  };
  EXPECT_NE(usage([] { parse_material_rule("sphere:0,0,0,0.5=-1,0.3", "--material-rule"); }).find("Young"),
            std::string::npos);
  EXPECT_NE(usage([] { parse_material_rule("z>0=10,0.5", "--material-rule"); }).find("Poisson"), std::string::npos);
  EXPECT_NE(usage([] { parse_material_rule("z>0", "--material-rule"); }).find("REGION=E,NU"), std::string::npos);
  EXPECT_NE(usage([] { parse_material_rule("cube:1=1,0.3", "--material-rule"); }).find("unknown region 'cube:1'"),
            std::string::npos);
  EXPECT_NE(usage([] { parse_material_rule("sphere:0,0,0=1,0.3", "--material-rule"); }).find("needs 4 numbers"),
            std::string::npos);
  EXPECT_NE(usage([] { parse_material_rule("all=1,x", "--material-rule"); }).find("'x'"), std::string::npos);
  EXPECT_NE(usage([] { parse_orthotropic("1,1,1,0.9,0.9,0.9,1,1,1", "--orthotropic"); }).find("not positive definite"),
            std::string::npos);
  EXPECT_NE(usage([] { parse_orthotropic("1,1,1,0.3,0.3", "--orthotropic"); }).find("9 numbers"), std::string::npos);
  EXPECT_NE(usage([] { parse_orthotropic("1,0,1,0.3,0.3,0.3,1,1,1", "--orthotropic"); }).find("> 0"),
            std::string::npos);
  // Regions: later rules win; "<=" belongs to the region.
  MaterialLayout layout;
  layout.regions.push_back(parse_material_rule("z<=0.5=2,0.3", "r"));
  layout.regions.push_back(parse_material_rule("box:-1,-1,-1,1,1,0=3,0.3", "r"));
  EXPECT_EQ(layout.material_at({0, 0, 0.5}), 1);
  EXPECT_EQ(layout.material_at({0, 0, -0.5}), 2);
  EXPECT_EQ(layout.material_at({0, 0, 0.7}), 0);
  // A support fixing nothing.
  const Sphere s = sphere(1);
  EXPECT_THROW(compute_fem_greens_functions(s.surface, std::vector<std::uint8_t>(42, 0), reference), Error);
}
