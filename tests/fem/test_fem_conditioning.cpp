// The FEM's condition estimate (gf/fem/fem_cholesky.h, gf/core/norm1_estimate.h): Hager/Higham's
// 1-norm estimate of K_UU^-1 with a few solves, against the exact 1-norm condition number.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <fmt/core.h>
#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include "fem_fixtures.h"
#include "gf/core/norm1_estimate.h"
#include "gf/fem/fem_assembly.h"
#include "gf/fem/fem_cholesky.h"
#include "gf/fem/fem_materials.h"
#include "gf/fem/tet_mesh.h"

using namespace gf;
using namespace gf::test_fem;

namespace {

// K_UU: the stiffness of a tetrahedral sphere without the dofs of the nodes below z0.
Eigen::SparseMatrix<double> reduced_stiffness(double z0) {
  const Sphere s = sphere(1);
  const TetMesh mesh = tetrahedralise(s.surface, TetMeshOptions{1.5, 0.05, 1}, "icosphere1");
  const Eigen::SparseMatrix<double> K =
      assemble_stiffness(mesh, {isotropic_material(1.0, 0.3).elasticity()}, std::vector<int>(mesh.tets.rows(), 0));
  std::vector<int> keep;
  for (int a = 0; a < mesh.num_nodes(); ++a)
    if (mesh.nodes(a, 2) >= z0)
      for (int c = 0; c < 3; ++c) keep.push_back(3 * a + c);
  const Eigen::MatrixXd dense = Eigen::MatrixXd(K);
  Eigen::MatrixXd r(keep.size(), keep.size());
  for (std::size_t i = 0; i < keep.size(); ++i)
    for (std::size_t j = 0; j < keep.size(); ++j)
      r(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = dense(keep[i], keep[j]);
  return r.sparseView();
}

double exact_rcond_1(const Eigen::SparseMatrix<double>& A) {
  const Eigen::MatrixXd d(A);
  return 1.0 / (d.cwiseAbs().colwise().sum().maxCoeff() * d.inverse().cwiseAbs().colwise().sum().maxCoeff());
}

}  // namespace

// The estimate of ||K^-1||_1 is a lower bound, so rcond is at least the exact one, and within 3x.
TEST(SparseCholesky, ConditionEstimateIsWithinAFactor3OfTheExact1NormCondition) {
  for (double z0 : {-0.6, 0.9}) {  // a cap, and only the top: a nearly free body
    const Eigen::SparseMatrix<double> K = reduced_stiffness(z0);
    const SparseCholesky chol(K, "K_UU");
    const double exact = exact_rcond_1(K);
    EXPECT_GE(chol.rcond(), exact * (1 - 1e-10)) << "z0 " << z0;
    EXPECT_LE(chol.rcond(), 3 * exact) << "z0 " << z0;
    EXPECT_LE(chol.rcond_solves(), 11);  // dlacn2: at most 5 iterations of 2 products, and one more
    RecordProperty(z0 < 0 ? "cond_cap" : "cond_top", fmt::format("{:.4g}", 1.0 / exact));
  }
}

TEST(Norm1Estimate, IsExactForADiagonalAndZeroForAnEmptyMatrix) {
  const Eigen::VectorXd d = (Eigen::VectorXd(4) << 1, -7, 3, 2).finished();
  const Norm1Estimate e = estimate_norm1(4, [&](Eigen::VectorXd& x, bool) { x = d.cwiseProduct(x); });
  EXPECT_DOUBLE_EQ(e.norm, 7.0);
  EXPECT_GT(e.products, 0);
  EXPECT_EQ(estimate_norm1(0, [](Eigen::VectorXd&, bool) {}).norm, 0.0);
}
