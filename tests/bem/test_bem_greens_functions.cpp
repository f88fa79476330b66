// Green's functions of the reference problem (docs/algorithms.md §3-§4): dense LU, the mixed Kelvin
// problem, reciprocity, body force, units, memory prediction and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <random>

#include <Eigen/SparseCore>

#include "bem_fixtures.h"
#include "gf/bem/bem_assembly.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/mesh/shapes.h"

using namespace gf;
using namespace gf::test_bem;

namespace {

const Material unit_material{1.0, 0.3};
constexpr double clamp_z = -0.7;  // the clamped cap of docs/algorithms.md §3-§4

// The clamped sphere (z < -0.7 fixed) at icosphere level 2, 3, 4 (162, 642, 2562 vertices), solved
// once per binary for: every free column, B, and the mixed Kelvin data (exact u on the cap, exact
// p elsewhere) as caller-given specified values.
struct Clamped {
  TriMesh mesh;
  std::vector<std::uint8_t> fixed;
  KelvinField kelvin;
  GreensFunctions gf;
};
const Clamped& clamped(int level) {
  static std::map<int, std::unique_ptr<Clamped>> cache;
  auto& slot = cache[level];
  if (!slot) {
    auto c = std::make_unique<Clamped>();
    c->mesh = make_icosphere(level);
    c->fixed = fix_below(c->mesh, clamp_z);
    c->kelvin = kelvin_field_on_sphere(c->mesh, unit_material, kelvin_source(), kelvin_force());
    GreensRequest request;
    request.specified.resize(3 * c->mesh.num_vertices(), 1);
    for (int j = 0; j < c->mesh.num_vertices(); ++j)
      request.specified.block<3, 1>(3 * j, 0) =
          c->fixed[j] ? c->kelvin.u.segment<3>(3 * j) : c->kelvin.p.segment<3>(3 * j);  // E = 1: p / E = p
    c->gf = compute_greens_functions(c->mesh, c->fixed, unit_material, request);
    std::printf(
        "clamped sphere, %d vertices (%lld fixed): assembly %.2f s, LU %.2f s, solve %.2f s, "
        "cond_1(A) ~ %.3g\n",
        c->mesh.num_vertices(), static_cast<long long>(dofs_where(c->fixed, true).size() / 3),
        c->gf.timings.assembly_seconds, c->gf.timings.factor_seconds, c->gf.timings.solve_seconds, 1.0 / c->gf.rcond_1);
    slot = std::move(c);
  }
  return *slot;
}

Eigen::MatrixXd rows_cols(const Eigen::MatrixXd& X, const std::vector<Eigen::Index>& rows,
                          const std::vector<Eigen::Index>& cols) {
  Eigen::MatrixXd out(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(cols.size()));
  for (std::size_t c = 0; c < cols.size(); ++c)
    for (std::size_t r = 0; r < rows.size(); ++r)
      out(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = X(rows[r], cols[c]);
  return out;
}

std::vector<Eigen::Index> iota(Eigen::Index n) {
  std::vector<Eigen::Index> v(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) v[static_cast<std::size_t>(i)] = i;
  return v;
}

double asymmetry(const Eigen::MatrixXd& S) { return (S - S.transpose()).norm() / S.norm(); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// Dense LU

TEST(DenseLU, SolvesManyRightHandSidesToRoundOff) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  const int n = 300, k = 17;
  Eigen::MatrixXd A = Eigen::MatrixXd::NullaryExpr(n, n, [&] { return normal(rng); });
  const Eigen::MatrixXd X = Eigen::MatrixXd::NullaryExpr(n, k, [&] { return normal(rng); });
  const Eigen::MatrixXd B = A * X;
  const DenseLU lu(A);
  EXPECT_EQ(lu.size(), n);
  const Eigen::MatrixXd Y = lu.solve(B);
  // Backward stable: residual ~ n eps ||A|| ||X||; a random Gaussian matrix has cond ~ 1e3.
  EXPECT_LT((A * Y - B).norm() / (A.norm() * Y.norm()), 1e-14);
  EXPECT_LT((Y - X).norm() / X.norm(), 1e-10);
  EXPECT_GT(lu.rcond_1(), 1e-7);
  EXPECT_LT(lu.rcond_1(), 1.0);
}

TEST(DenseLU, ConditionEstimateOfADiagonalMatrix) {
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(4, 4);
  D.diagonal() << 1, 2, 4, 8;
  EXPECT_NEAR(DenseLU(D).rcond_1(), 1.0 / 8.0, 1e-15);  // dgecon is exact for diagonal matrices
}

TEST(DenseLU, RefusesSingularAndMisshapenInput) {
  Eigen::MatrixXd S = Eigen::MatrixXd::Identity(5, 5);
  S.col(3).setZero();
  EXPECT_THROW(DenseLU{S}, Error);
  EXPECT_THROW(DenseLU{Eigen::MatrixXd(3, 4)}, Error);
  DenseLU empty;
  Eigen::MatrixXd b(5, 1);
  EXPECT_THROW(empty.solve_in_place(b), Error);
  DenseLU lu(Eigen::MatrixXd::Identity(5, 5));
  Eigen::MatrixXd wrong(4, 1);
  EXPECT_THROW(lu.solve_in_place(wrong), Error);
}

// ---------------------------------------------------------------------------------------------
// The mixed Kelvin problem: exact u on the cap z < -0.7, exact p elsewhere; the solve must
// return the exact u at the free vertices up to discretisation error. Spec (prototype): 1.0e-2,
// 3.3e-3, 9.2e-4 at 162, 642, 2562 vertices; the issue asks for <= 0.5% at 2562 and order near 2.
// Bounds: 1.2x the prototype figures, <= 0.5% at 2562, observed order > 1.5 on the last step.
TEST(GreensFunctions, MixedKelvinProblemConvergesAtSecondOrder) {
  const double expected[] = {1.0e-2, 3.3e-3, 9.2e-4};
  double previous = 0;
  for (int level : {2, 3, 4}) {
    const Clamped& c = clamped(level);
    const std::vector<Eigen::Index> free = dofs_where(c.fixed, false);
    const Eigen::VectorXd u = select(c.gf.responses.col(0), free), u_exact = select(c.kelvin.u, free);
    const double err = (u - u_exact).norm() / u_exact.norm();
    const double order = previous > 0 ? std::log2(previous / err) : NAN;
    std::printf("mixed Kelvin problem, %d vertices: free-vertex u error %.3e (order %.2f)\n", c.mesh.num_vertices(),
                err, order);
    EXPECT_LT(err, 1.2 * expected[level - 2]);
    if (level == 4) {
      EXPECT_LT(err, 5e-3);
      EXPECT_GT(order, 1.5);
    }
    previous = err;
  }
}

// Betti reciprocity (docs/algorithms.md §3): M Ξ_ΛpΛp is symmetric up to the interpolation of u, and
// diag(a) Ξ_ΛpΛp up to mass lumping too. Asymmetry ||S - Sᵀ||_F / ||S||_F measures discretisation
// error: the spec's prototype gives 0.84% (lumped) and 0.62% (with M) at 642 vertices, 0.44% and
// 0.30% at 2562. Bounds: <= 1% at 2562 for both, and falling with refinement.
TEST(GreensFunctions, ReciprocityAsymmetryIsSmallAndFalls) {
  double previous_lumped = 1, previous_mass = 1;
  for (int level : {3, 4}) {
    const Clamped& c = clamped(level);
    const int n = c.mesh.num_vertices();
    const std::vector<Eigen::Index> free = dofs_where(c.fixed, false);
    const Eigen::MatrixXd xi_ff = rows_cols(c.gf.xi, free, iota(c.gf.xi.cols()));  // columns: free nodes
    // The free-node columns are the free dofs in ascending order, as the rows.
    ASSERT_EQ(xi_ff.rows(), xi_ff.cols());
    const Eigen::MatrixXd M = mass_matrix(c.mesh);
    const Eigen::VectorXd a = M.rowwise().sum();
    std::vector<Eigen::Triplet<double>> trip;
    for (std::size_t r = 0; r < free.size(); ++r)
      for (std::size_t s = 0; s < free.size(); ++s) {
        if (free[r] % 3 != free[s] % 3) continue;
        const double m = M(free[r] / 3, free[s] / 3);
        if (m != 0) trip.emplace_back(static_cast<int>(r), static_cast<int>(s), m);
      }
    Eigen::SparseMatrix<double> M_ff(xi_ff.rows(), xi_ff.rows());
    M_ff.setFromTriplets(trip.begin(), trip.end());
    Eigen::VectorXd a_ff(xi_ff.rows());
    for (std::size_t r = 0; r < free.size(); ++r) a_ff[static_cast<Eigen::Index>(r)] = a[free[r] / 3];
    const double lumped = asymmetry(a_ff.asDiagonal() * xi_ff);
    const double mass = asymmetry(Eigen::MatrixXd(M_ff * xi_ff));
    std::printf("reciprocity asymmetry, %d vertices: lumped %.3f%%, with M %.3f%%\n", n, 100 * lumped, 100 * mass);
    EXPECT_LT(lumped, previous_lumped);
    EXPECT_LT(mass, previous_mass);
    if (level == 4) {
      EXPECT_LT(lumped, 0.01);
      EXPECT_LT(mass, 0.01);
    }
    previous_lumped = lumped;
    previous_mass = mass;
  }
}

// The stored Ξ (E-scaled units) must reproduce the physical BEM equations H u = G p of a material
// with E != 1 once converted with physical_factor: this ties the A/R assembly to G/H and checks
// the unit convention. Round-off level: cond(A) ~ 1e2 here, so 1e-11.
TEST(GreensFunctions, ScaledColumnsSatisfyThePhysicalBemEquations) {
  const TriMesh mesh = make_icosphere(1);
  const Material steel{210e9, 0.28};
  const std::vector<std::uint8_t> fixed = fix_below(mesh, -0.5);
  GreensRequest request;
  request.body_force = false;
  const GreensFunctions g = compute_greens_functions(mesh, fixed, steel, request);
  const BemMatrices bem = assemble_bem_matrices(mesh, steel);
  const int n = mesh.num_vertices();
  ASSERT_EQ(static_cast<std::size_t>(g.xi.cols()), 3 * g.column_nodes.size());
  for (std::size_t c = 0; c < g.column_nodes.size(); ++c)
    for (int axis = 0; axis < 3; ++axis) {
      const int j = g.column_nodes[c];
      Eigen::VectorXd u = Eigen::VectorXd::Zero(3 * n), p = Eigen::VectorXd::Zero(3 * n);
      p[3 * j + axis] = 1.0;  // a unit physical traction at free node j
      for (int i = 0; i < n; ++i) {
        const auto col = g.xi.block<3, 1>(3 * i, 3 * static_cast<Eigen::Index>(c) + axis);
        if (fixed[i])
          p.segment<3>(3 * i) = physical_factor(true, true, steel.youngs_modulus) * col;
        else
          u.segment<3>(3 * i) = physical_factor(false, true, steel.youngs_modulus) * col;
      }
      const Eigen::VectorXd gp = bem.G * p;
      EXPECT_LT((bem.H * u - gp).norm(), 1e-11 * gp.norm()) << "column " << j << " axis " << axis;
    }
}

// Equilibrium: the support reactions of a unit traction at free node k balance its force a_k e:
// Σ_{fixed i} a_i p_i + a_k e = 0. Collocation does not enforce it exactly; the imbalance is a
// discretisation error (like the reciprocity asymmetry). Bound 2% of a_k at 642 vertices.
TEST(GreensFunctions, SupportReactionsBalanceAUnitTraction) {
  const Clamped& c = clamped(3);
  const Eigen::VectorXd a = nodal_areas_of(c.mesh);
  double worst = 0;
  for (std::size_t col = 0; col < c.gf.column_nodes.size(); col += 37) {
    const int k = c.gf.column_nodes[col];
    for (int axis = 0; axis < 3; ++axis) {
      Eigen::Vector3d total = a[k] * Eigen::Vector3d::Unit(axis);
      for (int i = 0; i < c.mesh.num_vertices(); ++i)
        if (c.fixed[i]) total += a[i] * c.gf.xi.block<3, 1>(3 * i, 3 * static_cast<Eigen::Index>(col) + axis);
      worst = std::max(worst, total.norm() / a[k]);
    }
  }
  std::printf("unit-traction equilibrium at 642 vertices: worst imbalance %.3e of the applied force\n", worst);
  EXPECT_LT(worst, 0.02);
}

// ---------------------------------------------------------------------------------------------
// Body force (docs/algorithms.md §4, particular solution)

// With the particular field's own data, the homogeneous part vanishes and v = Ξ vbar_p + B e_c
// must return the particular unknowns exactly (round-off): checks the signs and bookkeeping of B
// against Ξ (all columns).
TEST(BodyForce, ParticularSolutionIsReproducedExactly) {
  const TriMesh mesh = make_icosphere(2);
  const std::vector<std::uint8_t> fixed = fix_below(mesh, clamp_z);
  GreensRequest request;
  request.columns = GreensColumns::all_nodes;
  const GreensFunctions g = compute_greens_functions(mesh, fixed, unit_material, request);
  const BodyForceParticular part = body_force_particular(mesh, fixed, unit_material.poisson_ratio, g.body_force_origin);
  const Eigen::MatrixXd v = g.xi * part.specified + g.body_force;
  const double err = (v - part.unknowns).norm() / part.unknowns.norm();
  std::printf("particular-solution consistency: %.2e\n", err);
  EXPECT_LT(err, 1e-11);  // cond_1(A) ~ 1e2-1e3 times eps
}

// A ball clamped on its whole surface under a constant body force b has the exact solution
// u = (R² - r²) b / (8μ + 2λ) (it satisfies μ∇²u + (λ+μ)∇∇·u + b = 0 and u = 0 on r = R) with
// traction p = -(2α / R) [(λ + μ)(b·x) x + μ R² b], α = 1 / (8μ + 2λ) (its integral is -b·volume).
// B's rows (support tractions) must converge to it; the polyhedron is inscribed in the sphere,
// so the geometric error is O(h²) too. Measured 3.75e-2 and 1.21e-2 (order 1.6, the order at
// which this BEM's traction unknowns converge: the Dirichlet cap of the mixed Kelvin problem
// gives 2.95e-2 and 1.01e-2). Bounds: 1.2x those, and an observed order > 1.4.
TEST(BodyForce, ClampedBallMatchesTheExactSolution) {
  const double mu = unit_material.shear_modulus(), lambda = unit_material.lame_lambda();
  const double alpha = 1.0 / (8 * mu + 2 * lambda);
  double previous = 1;
  for (int level : {2, 3}) {
    const TriMesh mesh = make_icosphere(level);
    const std::vector<std::uint8_t> all_fixed(static_cast<std::size_t>(mesh.num_vertices()), 1);
    GreensRequest request;
    request.columns = GreensColumns::none;
    const GreensFunctions g = compute_greens_functions(mesh, all_fixed, unit_material, request);
    double err2 = 0, ref2 = 0;
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3d b = Eigen::Vector3d::Unit(c);
      for (int j = 0; j < mesh.num_vertices(); ++j) {
        const Eigen::Vector3d x = mesh.V.row(j).transpose();
        const Eigen::Vector3d p = -2 * alpha * ((lambda + mu) * b.dot(x) * x + mu * b);
        err2 += (g.body_force.block<3, 1>(3 * j, c) - p).squaredNorm();
        ref2 += p.squaredNorm();
      }
    }
    const double err = std::sqrt(err2 / ref2);
    std::printf("clamped ball under body force, %d vertices: support traction error %.3e\n", mesh.num_vertices(), err);
    EXPECT_LT(err, level == 2 ? 4.5e-2 : 1.5e-2);
    if (level == 3) {
      EXPECT_GT(std::log2(previous / err), 1.4);
    }
    previous = err;
  }
}

// The same exact field under mixed conditions (cap clamped, exact traction elsewhere): with
// u = 0 on the cap, v = Ξ_free p̄ + B e_c must give u ≈ 0 at the free vertices (relative to the
// displacements B itself predicts) and the exact traction on the cap.
// Traction data must be the polyhedron's own nodal traction σ n̄ (mean face normals, as in B's
// particular solution), not σ n_sphere: the cap reaction is a small difference of large numbers
// (for b = e_x about -0.3 out of a body force of 4.2), and the O(h²) systematic difference between
// |n̄| and 1 over the free surface, carried by the cap, gives 53% (162 vertices) and 11% (642)
// cap-traction errors with sphere normals against 12% and 2.7% with n̄.
// Measured (n̄ data, relative to the cap traction, worst axis): 1.16e-1 at 162, 2.7e-2 at 642
// (order 2.1); free u 3.8e-3 and 1.15e-3 of B's. Bounds: 1.2x those.
TEST(BodyForce, MixedBallProblemMatchesTheExactSolution) {
  const double mu = unit_material.shear_modulus(), lambda = unit_material.lame_lambda();
  const double alpha = 1.0 / (8 * mu + 2 * lambda);
  for (int level : {2, 3}) {
    const Clamped& cl = clamped(level);
    const int n = cl.mesh.num_vertices();
    const MatrixX3d normals = mean_face_normals(cl.mesh);
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3d b = Eigen::Vector3d::Unit(c);
      Eigen::VectorXd p_free(cl.gf.xi.cols()), p_exact(3 * n);
      for (int j = 0; j < n; ++j) {
        const Eigen::Vector3d x = cl.mesh.V.row(j).transpose();
        const Eigen::Matrix3d stress = -2 * alpha * lambda * b.dot(x) * Eigen::Matrix3d::Identity() -
                                       2 * alpha * mu * (b * x.transpose() + x * b.transpose());
        p_exact.segment<3>(3 * j) = stress * normals.row(j).transpose();
      }
      for (std::size_t k = 0; k < cl.gf.column_nodes.size(); ++k)
        p_free.segment<3>(3 * static_cast<Eigen::Index>(k)) = p_exact.segment<3>(3 * cl.gf.column_nodes[k]);
      const Eigen::VectorXd v = cl.gf.xi * p_free + cl.gf.body_force.col(c);
      const std::vector<Eigen::Index> free = dofs_where(cl.fixed, false), fixed = dofs_where(cl.fixed, true);
      const double u_err = select(v, free).norm() / select(cl.gf.body_force.col(c), free).norm();
      const double p_err = (select(v, fixed) - select(p_exact, fixed)).norm() / select(p_exact, fixed).norm();
      std::printf("mixed ball under body force %d, %d vertices: free u %.3e (of B's), cap traction %.3e\n", c, n, u_err,
                  p_err);
      EXPECT_LT(u_err, level == 2 ? 4.6e-3 : 1.4e-3);
      EXPECT_LT(p_err, level == 2 ? 0.14 : 0.033);
    }
  }
}

// A sphere standing on its clamped cap under its own weight (b = -e_z): it sags (the top moves
// down, and so do the free vertices on average) and the support carries the weight: Σ a_i p_i =
// +volume e_z. The lumped particular traction makes this exact for the particular part; the
// homogeneous part balances up to discretisation error (bound 1%).
TEST(BodyForce, SphereUnderItsOwnWeightSagsAndIsCarriedBySupport) {
  const Clamped& c = clamped(3);
  const int n = c.mesh.num_vertices();
  const Eigen::VectorXd gravity = -c.gf.body_force.col(2);
  int top = 0;
  double mean_uz = 0;
  int free_count = 0;
  for (int j = 0; j < n; ++j) {
    if (c.mesh.V(j, 2) > c.mesh.V(top, 2)) top = j;
    if (!c.fixed[j]) mean_uz += gravity[3 * j + 2], ++free_count;
  }
  mean_uz /= free_count;
  EXPECT_LT(gravity[3 * top + 2], 0.0);
  EXPECT_LT(mean_uz, 0.0);
  EXPECT_LT(std::abs(gravity[3 * top + 0]) + std::abs(gravity[3 * top + 1]), 0.05 * std::abs(gravity[3 * top + 2]));
  const Eigen::VectorXd a = nodal_areas_of(c.mesh);
  Eigen::Vector3d reaction = Eigen::Vector3d::Zero();
  for (int j = 0; j < n; ++j)
    if (c.fixed[j]) reaction += a[j] * gravity.segment<3>(3 * j);
  double volume = 0;
  for (int f = 0; f < c.mesh.num_faces(); ++f)
    volume += c.mesh.V.row(c.mesh.F(f, 0)).dot(c.mesh.V.row(c.mesh.F(f, 1)).cross(c.mesh.V.row(c.mesh.F(f, 2)))) / 6;
  std::printf(
      "sphere under own weight, 642 vertices: top u_z %.4e, mean free u_z %.4e, reaction (%.4f %.4f %.4f), "
      "volume %.4f\n",
      gravity[3 * top + 2], mean_uz, reaction[0], reaction[1], reaction[2], volume);
  EXPECT_LT((reaction - volume * Eigen::Vector3d::UnitZ()).norm(), 0.01 * volume);
}

// ---------------------------------------------------------------------------------------------
// Memory prediction and bad input

TEST(GreensFunctions, MemoryPredictionMatchesTheAllocatedMatrices) {
  const Clamped& c = clamped(2);
  const std::int64_t n = c.mesh.num_vertices(), m = 3 * n;
  const std::int64_t nfixed = static_cast<std::int64_t>(dofs_where(c.fixed, true).size() / 3);
  const GreensMemory mem = predict_greens_memory(n, nfixed, GreensColumns::free_nodes, 1, true);
  EXPECT_EQ(mem.system_bytes, m * m * 8 + m * 4);
  const std::int64_t output = 8 * (c.gf.xi.size() + c.gf.responses.size() + c.gf.body_force.size());
  EXPECT_EQ(mem.rhs_bytes, output);
  EXPECT_EQ(mem.input_bytes, m * 8);
  EXPECT_GT(mem.total(), mem.system_bytes + mem.rhs_bytes);
  EXPECT_LT(mem.workspace_bytes, mem.system_bytes / 10);
  // 2562 vertices, all free columns: ~0.47 GB per dense matrix (docs/algorithms.md §4).
  const GreensMemory big = predict_greens_memory(2562, 400, GreensColumns::all_nodes, 0, false);
  EXPECT_NEAR(static_cast<double>(big.system_bytes), 0.4726e9, 0.001e9);
  EXPECT_EQ(big.rhs_bytes, big.system_bytes - 3 * 2562 * 4);
}

TEST(GreensFunctions, RefusesASupportWithoutFixedVertices) {
  const TriMesh mesh = make_icosphere(1);
  const std::vector<std::uint8_t> none(static_cast<std::size_t>(mesh.num_vertices()), 0);
  try {
    compute_greens_functions(mesh, none, unit_material);
    FAIL() << "accepted a support fixing nothing";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no vertex is fixed"), std::string::npos) << e.what();
  }
  EXPECT_THROW(compute_greens_functions(mesh, std::vector<std::uint8_t>(5, 1), unit_material), Error);
}

TEST(GreensFunctions, RefusesBadMaterialsAndShapes) {
  const TriMesh mesh = make_icosphere(1);
  const std::vector<std::uint8_t> fixed = fix_below(mesh, -0.5);
  EXPECT_THROW(compute_greens_functions(mesh, fixed, Material{0.0, 0.3}), UsageError);
  EXPECT_THROW(compute_greens_functions(mesh, fixed, Material{-5.0, 0.3}), UsageError);
  EXPECT_THROW(compute_greens_functions(mesh, fixed, Material{1.0, 0.5}), UsageError);
  EXPECT_THROW(compute_greens_functions(mesh, fixed, Material{1.0, -1.2}), UsageError);
  GreensRequest request;
  request.specified = Eigen::MatrixXd::Zero(7, 2);
  EXPECT_THROW(compute_greens_functions(mesh, fixed, unit_material, request), Error);
  TriMesh flat = mesh;
  flat.V.row(flat.F(0, 0)) = 0.5 * (flat.V.row(flat.F(0, 1)) + flat.V.row(flat.F(0, 2)));
  EXPECT_THROW(compute_greens_functions(flat, fixed, unit_material), Error);
}
