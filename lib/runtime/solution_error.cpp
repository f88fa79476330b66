#include "gf/runtime/solution_error.h"

#include <algorithm>
#include <cmath>

namespace gf {

SolutionErrorModel::SolutionErrorModel(const GreensOperator& op) : op_(op) {}

void SolutionErrorModel::reserve(std::int64_t scalars) {
  if (A_.rows() >= scalars) return;
  A_.resize(scalars, 3);
  Y_.resize(scalars, 3);
  sigma2_.resize(scalars);
}

void SolutionErrorModel::refresh(const CapacitanceMatrix& C) {
  const std::int64_t m = C.scalar_size();
  if (A_.rows() < m) reserve(std::max<std::int64_t>(m, 2 * A_.rows()));
  const double spread = 1.0 / (9.0 * static_cast<double>(std::max<std::int64_t>(op_.num_free(), 1)));
  const auto& cs = C.constraints();
  for (std::size_t i = 0; i < cs.size(); ++i) {
    const Constraint& c = cs[i];
    const std::int64_t o = C.offset(i);
    const double e = op_.column_error(c.vertex, c.level);
    const double area = op_.phi_integral(c.vertex, c.level);
    if (c.normal_only) {
      A_.row(o) = area * c.normal.transpose();
      sigma2_[o] = e * e * spread;
    } else {
      A_.block<3, 3>(o, 0) = area * Eigen::Matrix3d::Identity();
      sigma2_.segment<3>(o).setConstant(e * e * spread);
    }
  }
  const auto inv = C.inverse();
  Y_.topRows(m).noalias() = inv.transpose() * A_.topRows(m);
  y_frobenius_ = Y_.topRows(m).norm();
  inverse_frobenius_ = inv.norm();
  version_ = C.version();
  matrix_ = &C;
}

SolutionErrorEstimate SolutionErrorModel::estimate(const CapacitanceMatrix& C,
                                                   const Eigen::Ref<const Eigen::VectorXd>& g) {
  SolutionErrorEstimate r;
  const std::int64_t m = C.scalar_size();
  if (!active() || m == 0) return r;
  if (matrix_ != &C || version_ != C.version()) refresh(C);
  double noise = 0;
  for (std::int64_t q = 0; q < m; ++q) noise += sigma2_[q] * g[q] * g[q];
  noise = std::sqrt(noise);
  const Eigen::Vector3d force = A_.topRows(m).transpose() * g.head(m);
  const double fn = force.norm(), gn = g.head(m).norm();
  r.force = fn > 0 ? y_frobenius_ * noise / fn : (noise > 0 ? INFINITY : 0.0);
  r.traction = gn > 0 ? inverse_frobenius_ * noise / gn : 0.0;
  return r;
}

}  // namespace gf
