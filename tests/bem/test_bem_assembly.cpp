// Collocation BEM matrices G and H (docs/algorithms.md §4): rigid-body tests and the Kelvin residual.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <cmath>
#include <cstdio>
#include <map>
#include <memory>

#include "bem_fixtures.h"
#include "gf/bem/bem_assembly.h"
#include "gf/core/error.h"
#include "gf/mesh/shapes.h"

using namespace gf;
using namespace gf::test_bem;

namespace {

const Material unit_material{1.0, 0.3};  // the prototype's E = 1, ν = 0.3

// Icosphere levels 2, 3, 4: 162, 642, 2562 vertices; assembled once per test binary.
struct Assembled {
  TriMesh mesh;
  BemMatrices m;
};
const Assembled& assembled(int level) {
  static std::map<int, std::unique_ptr<Assembled>> cache;
  auto& slot = cache[level];
  if (!slot) {
    slot = std::make_unique<Assembled>();
    slot->mesh = make_icosphere(level);
    slot->m = assemble_bem_matrices(slot->mesh, unit_material);
  }
  return *slot;
}

// ||H u|| relative to || |H| |u| ||: the size of the terms that must cancel row by row.
double cancellation_residual(const Eigen::MatrixXd& H, const Eigen::VectorXd& u) {
  return (H * u).norm() / (H.cwiseAbs() * u.cwiseAbs()).norm();
}

}  // namespace

// A rigid translation with zero traction solves the problem; H_ii = -Σ Ĥ_ij makes every row of H
// annihilate it by construction, so only summation round-off remains (~1e-16 x the row sum).
TEST(BemAssembly, TranslationsAreAnnihilatedToRoundOff) {
  for (int level : {2, 3}) {
    const Assembled& a = assembled(level);
    const int n = a.mesh.num_vertices();
    for (int axis = 0; axis < 3; ++axis) {
      Eigen::VectorXd u = Eigen::VectorXd::Zero(3 * n);
      for (int j = 0; j < n; ++j) u[3 * j + axis] = 1.0;
      const double r = cancellation_residual(a.m.H, u);
      std::printf("level %d (%d vertices), translation %d: residual %.2e\n", level, n, axis, r);
      EXPECT_LT(r, 1e-13);
    }
  }
}

// A rigid rotation u = w x r also has zero traction, but nothing in the construction enforces
// H (w x r) = 0: the residual measures the quadrature error of Ĥ directly (and is O(1) with T
// transposed). The spec expects ~1e-9 with good quadrature; the bound is 1e-6.
TEST(BemAssembly, RotationsAreAnnihilatedToQuadratureAccuracy) {
  for (int level : {2, 3}) {
    const Assembled& a = assembled(level);
    const int n = a.mesh.num_vertices();
    for (const Eigen::Vector3d& w :
         {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0.2, -0.4, 1)}) {
      Eigen::VectorXd u(3 * n);
      for (int j = 0; j < n; ++j) u.segment<3>(3 * j) = w.cross(Eigen::Vector3d(a.mesh.V.row(j)));
      const double r = cancellation_residual(a.m.H, u);
      std::printf("level %d (%d vertices), rotation (%g, %g, %g): residual %.2e\n", level, n, w[0], w[1], w[2], r);
      EXPECT_LT(r, 1e-6);
    }
  }
}

// The Kelvin field of a point force 0.6 R outside the sphere is an exact solution: the residual
// ||Hu - Gp|| / ||Gp|| measures the discretisation error (piecewise-linear u and p on the
// polyhedron). Spec (prototype of the same method): 1.9e-2, 6.8e-3, 2.0e-3 at 162, 642, 2562
// vertices, order -> 2. Bounds: 1.2x those figures (the quadrature error, ~1e-6 by the rotation
// test, is negligible; 20% leaves room for a different but equally valid load), and an observed
// order > 1.5 on the last step.
TEST(BemAssembly, KelvinResidualConvergesAtSecondOrder) {
  const double expected[] = {1.9e-2, 6.8e-3, 2.0e-3};
  double previous = 0;
  for (int level : {2, 3, 4}) {
    const Assembled& a = assembled(level);
    const KelvinField ex = kelvin_field_on_sphere(a.mesh, unit_material, kelvin_source(), kelvin_force());
    const Eigen::VectorXd gp = a.m.G * ex.p;
    const double r = (a.m.H * ex.u - gp).norm() / gp.norm();
    const double order = previous > 0 ? std::log2(previous / r) : NAN;
    std::printf("Kelvin residual at %d vertices: %.3e (order %.2f)\n", a.mesh.num_vertices(), r, order);
    EXPECT_LT(r, 1.2 * expected[level - 2]);
    if (level == 4) {
      EXPECT_GT(order, 1.5);
    }
    previous = r;
  }
}

// G as a whole is not symmetric (collocation), but its diagonal blocks G_ii = ∫ U(x_i, y) φ_i(y) dΓ
// are: U is symmetric positive definite at every y (eigenvalues (3 - 4ν) / r and (4 - 4ν) / r times
// a positive constant) and φ_i >= 0, so every quadrature sum is SPD up to round-off.
TEST(BemAssembly, DiagonalBlocksOfGAreSymmetricPositiveDefinite) {
  const Assembled& a = assembled(2);
  for (int i = 0; i < a.mesh.num_vertices(); ++i) {
    const Eigen::Matrix3d g = a.m.G.block<3, 3>(3 * i, 3 * i);
    EXPECT_LT((g - g.transpose()).norm(), 1e-12 * g.norm());
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(g).eigenvalues().minCoeff(), 0.0);
  }
}

TEST(BemAssembly, RejectsDegenerateTriangles) {
  TriMesh mesh = make_icosphere(1);
  // Move vertex F(0,0) onto the midpoint of its opposite edge: triangle 0 gets zero area.
  const int a = mesh.F(0, 0), b = mesh.F(0, 1), c = mesh.F(0, 2);
  mesh.V.row(a) = 0.5 * (mesh.V.row(b) + mesh.V.row(c));
  try {
    validate_bem_mesh(mesh, "flat.obj");
    FAIL() << "accepted a degenerate triangle";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("flat.obj"), std::string::npos) << msg;
    EXPECT_NE(msg.find("degenerate"), std::string::npos) << msg;
  }
  EXPECT_THROW(assemble_bem_matrices(mesh, unit_material), Error);
}

TEST(BemAssembly, RejectsOpenSurfacesAndBadIndices) {
  TriMesh open = make_icosphere(1);
  open.F.conservativeResize(open.F.rows() - 1, 3);
  EXPECT_THROW(validate_bem_mesh(open, "open.obj"), Error);
  TriMesh bad = make_icosphere(1);
  bad.F(3, 1) = 1000;
  EXPECT_THROW(validate_bem_mesh(bad, "bad.obj"), Error);
}

TEST(BemAssembly, ThreadCountDoesNotChangeTheResult) {
  const TriMesh mesh = make_icosphere(1);
  BemAssemblyOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const BemMatrices a = assemble_bem_matrices(mesh, unit_material, one);
  const BemMatrices b = assemble_bem_matrices(mesh, unit_material, two);
  EXPECT_EQ((a.G - b.G).cwiseAbs().maxCoeff(), 0.0);  // rows are independent: bitwise identical
  EXPECT_EQ((a.H - b.H).cwiseAbs().maxCoeff(), 0.0);
}
