// Kelvin fundamental solutions of 3-D isotropic elastostatics (docs/algorithms.md §4).
//
// Source point x, field point y on a surface with unit normal n at y, r⃗ = y - x, r = |r⃗|,
// r_i = r⃗_i / r, ∂r/∂n = r_k n_k, μ = E / (2 (1 + ν)):
//   U_ij = [(3 - 4ν) δ_ij + r_i r_j] / (16 π μ (1 - ν) r)
//   T_ij = -[∂r/∂n ((1 - 2ν) δ_ij + 3 r_i r_j) - (1 - 2ν)(r_i n_j - r_j n_i)] / (8 π (1 - ν) r²)
// U_ij: displacement component j at y due to a unit force e_i at x (U is symmetric).
// T_ij: traction component j at y (on the plane with normal n) due to a unit force e_i at x; in
// the boundary integral equation it multiplies u_j (docs/algorithms.md §4, implementation notes).
// Units: U in length / force (1 / (pressure · length)), T in 1 / area.
#pragma once
#include <Eigen/Core>

#include "gf/core/material.h"

namespace gf {

class KelvinKernel {
 public:
  explicit KelvinKernel(const Material& m)
      : nu_(m.poisson_ratio),
        u_scale_(1.0 / (16.0 * pi * m.shear_modulus() * (1.0 - m.poisson_ratio))),
        t_scale_(1.0 / (8.0 * pi * (1.0 - m.poisson_ratio))) {}

  double poisson_ratio() const { return nu_; }

  // U(x, y).
  Eigen::Matrix3d displacement(const Eigen::Vector3d& x, const Eigen::Vector3d& y) const {
    const Eigen::Vector3d d = y - x;
    const double r = d.norm();
    const Eigen::Vector3d e = d / r;
    return (u_scale_ / r) * ((3.0 - 4.0 * nu_) * Eigen::Matrix3d::Identity() + e * e.transpose());
  }

  // T(x, y; n).
  Eigen::Matrix3d traction(const Eigen::Vector3d& x, const Eigen::Vector3d& y, const Eigen::Vector3d& n) const {
    const Eigen::Vector3d d = y - x;
    const double r2 = d.squaredNorm();
    const Eigen::Vector3d e = d / std::sqrt(r2);
    const double drdn = e.dot(n);
    const double a = 1.0 - 2.0 * nu_;
    const Eigen::Matrix3d ee = e * e.transpose();
    const Eigen::Matrix3d en = e * n.transpose();  // (en)_ij = r_i n_j
    return (-t_scale_ / r2) * (drdn * (a * Eigen::Matrix3d::Identity() + 3.0 * ee) - a * (en - en.transpose()));
  }

  // Both kernels at once, each multiplied by `weight`, added into u and t (the quadrature inner
  // loop: written out by hand so that it stays a few dozen flops).
  void accumulate(const Eigen::Vector3d& x, const Eigen::Vector3d& y, const Eigen::Vector3d& n, double weight,
                  Eigen::Matrix3d& u, Eigen::Matrix3d& t) const {
    const double d0 = y[0] - x[0], d1 = y[1] - x[1], d2 = y[2] - x[2];
    const double r2 = d0 * d0 + d1 * d1 + d2 * d2;
    const double rinv = 1.0 / std::sqrt(r2);
    const double e[3] = {d0 * rinv, d1 * rinv, d2 * rinv};
    const double drdn = e[0] * n[0] + e[1] * n[1] + e[2] * n[2];
    const double a = 1.0 - 2.0 * nu_;
    const double cu = weight * u_scale_ * rinv;
    const double ct = -weight * t_scale_ * rinv * rinv;
    const double diag_u = cu * (3.0 - 4.0 * nu_);
    const double diag_t = ct * drdn * a;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const double ee = e[i] * e[j];
        u(i, j) += cu * ee;
        t(i, j) += ct * (3.0 * drdn * ee - a * (e[i] * n[j] - e[j] * n[i]));
      }
    for (int i = 0; i < 3; ++i) {
      u(i, i) += diag_u;
      t(i, i) += diag_t;
    }
  }

  static constexpr double pi = 3.14159265358979323846;

 private:
  double nu_;
  double u_scale_;  // 1 / (16 π μ (1 - ν))
  double t_scale_;  // 1 / (8 π (1 - ν))
};

}  // namespace gf
