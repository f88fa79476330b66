#include "gf/fem/fem_dirichlet.h"

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

DirichletSolver::DirichletSolver(const Eigen::SparseMatrix<double>& K, const std::vector<std::uint8_t>& constrained,
                                 const char* what) {
  const Eigen::Index n = K.rows();
  if (K.cols() != n || static_cast<Eigen::Index>(constrained.size()) != n)
    throw Error(
        fmt::format("{}: {} x {} matrix with {} constraint flags", what, K.rows(), K.cols(), constrained.size()));
  index_.resize(static_cast<std::size_t>(n));
  for (Eigen::Index d = 0; d < n; ++d) {
    auto& list = constrained[static_cast<std::size_t>(d)] ? d_dofs_ : u_dofs_;
    index_[static_cast<std::size_t>(d)] = static_cast<Eigen::Index>(list.size());
    list.push_back(d);
  }
  std::vector<Eigen::Triplet<double>> tuu, tdu, tdd;
  for (Eigen::Index j = 0; j < K.outerSize(); ++j) {
    const bool jc = constrained[static_cast<std::size_t>(j)];
    const Eigen::Index jj = index_[static_cast<std::size_t>(j)];
    for (Eigen::SparseMatrix<double>::InnerIterator it(K, j); it; ++it) {
      const bool ic = constrained[static_cast<std::size_t>(it.row())];
      const Eigen::Index ii = index_[static_cast<std::size_t>(it.row())];
      if (!ic && !jc) {
        if (it.row() >= j) tuu.emplace_back(ii, jj, it.value());  // lower triangle for CHOLMOD
      } else if (ic && !jc) {
        tdu.emplace_back(ii, jj, it.value());
      } else if (ic && jc) {
        tdd.emplace_back(ii, jj, it.value());
      }
    }
  }
  const Eigen::Index nu = static_cast<Eigen::Index>(u_dofs_.size()), nd = static_cast<Eigen::Index>(d_dofs_.size());
  Eigen::SparseMatrix<double> kuu(nu, nu);
  kuu.setFromTriplets(tuu.begin(), tuu.end());
  tuu.clear();
  tuu.shrink_to_fit();
  k_du_.resize(nd, nu);
  k_du_.setFromTriplets(tdu.begin(), tdu.end());
  k_dd_.resize(nd, nd);
  k_dd_.setFromTriplets(tdd.begin(), tdd.end());
  chol_ = std::make_unique<SparseCholesky>(kuu, what);
}

void DirichletSolver::solve(const Eigen::MatrixXd& f, const Eigen::MatrixXd& ubar, Eigen::MatrixXd& u,
                            Eigen::MatrixXd& reactions) const {
  const Eigen::Index n = num_dofs(), k = f.cols();
  const Eigen::Index nu = static_cast<Eigen::Index>(u_dofs_.size()), nd = static_cast<Eigen::Index>(d_dofs_.size());
  if (f.rows() != n) throw Error(fmt::format("Dirichlet solve: {} load rows, expected {}", f.rows(), n));
  const bool have_ubar = ubar.size() > 0;
  if (have_ubar && (ubar.rows() != nd || ubar.cols() != k))
    throw Error(
        fmt::format("Dirichlet solve: prescribed values {} x {}, expected {} x {}", ubar.rows(), ubar.cols(), nd, k));
  Eigen::MatrixXd x(nu, k), fd(nd, k);
  for (Eigen::Index r = 0; r < nu; ++r) x.row(r) = f.row(u_dofs_[static_cast<std::size_t>(r)]);
  for (Eigen::Index r = 0; r < nd; ++r) fd.row(r) = f.row(d_dofs_[static_cast<std::size_t>(r)]);
  if (have_ubar) x.noalias() -= k_du_.transpose() * ubar;
  chol_->solve_in_place(x);
  reactions.noalias() = k_du_ * x;
  if (have_ubar) reactions.noalias() += k_dd_ * ubar;
  reactions -= fd;
  u.setZero(n, k);
  for (Eigen::Index r = 0; r < nu; ++r) u.row(u_dofs_[static_cast<std::size_t>(r)]) = x.row(r);
  if (have_ubar)
    for (Eigen::Index r = 0; r < nd; ++r) u.row(d_dofs_[static_cast<std::size_t>(r)]) = ubar.row(r);
}

}  // namespace gf
