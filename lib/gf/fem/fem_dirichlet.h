// Linear systems K u = f with prescribed values on a set D of degrees of freedom, by elimination
// (docs/algorithms.md §4, last paragraph: "stiffness K, Dirichlet rows at Λu"): the free block
// K_UU u_U = f_U - K_UD ū_D is factored once (CHOLMOD, K_UU is SPD when D removes the rigid
// motions), and each solve also returns the reactions r_D = (K u - f)_D, the nodal forces the
// constraints exert.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "gf/fem/fem_cholesky.h"

namespace gf {

class DirichletSolver {
 public:
  // K: symmetric (both triangles stored). constrained: one flag per row of K. Throws gf::Error
  // naming `what` when K_UU is not positive definite (e.g. rigid motions not removed).
  DirichletSolver(const Eigen::SparseMatrix<double>& K, const std::vector<std::uint8_t>& constrained,
                  const char* what = "stiffness");

  Eigen::Index num_dofs() const { return static_cast<Eigen::Index>(index_.size()); }
  // Constrained dofs, ascending: row r of `ubar` and `reactions` is dof constrained_dofs()[r].
  const std::vector<Eigen::Index>& constrained_dofs() const { return d_dofs_; }
  const std::vector<Eigen::Index>& free_dofs() const { return u_dofs_; }
  const SparseCholesky& cholesky() const { return *chol_; }

  // f: num_dofs() x k loads (entries at constrained dofs only enter the reactions); ubar:
  // |D| x k prescribed values (or empty: zero). Outputs u (num_dofs() x k, prescribed values
  // included) and reactions (|D| x k).
  void solve(const Eigen::MatrixXd& f, const Eigen::MatrixXd& ubar, Eigen::MatrixXd& u,
             Eigen::MatrixXd& reactions) const;

 private:
  std::vector<Eigen::Index> index_;  // dof -> position in U or in D
  std::vector<Eigen::Index> u_dofs_, d_dofs_;
  Eigen::SparseMatrix<double> k_du_, k_dd_;  // |D| x |U|, |D| x |D|
  std::unique_ptr<SparseCholesky> chol_;
};

}  // namespace gf
