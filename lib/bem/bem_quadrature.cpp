#include "gf/bem/bem_quadrature.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "gf/core/error.h"

namespace gf {

namespace {

// One kernel evaluation spread over the three hat functions. `skip` is a corner whose T part is
// not wanted (the principal-value corner of a touching triangle), or -1.
inline void add_point(const KelvinKernel& k, const Eigen::Vector3d& x, const Eigen::Vector3d& y,
                      const Eigen::Vector3d& n, double w, const double hat[3], int skip, TriangleIntegrals& out) {
  Eigen::Matrix3d ku = Eigen::Matrix3d::Zero(), kt = Eigen::Matrix3d::Zero();
  k.accumulate(x, y, n, w, ku, kt);
  for (int c = 0; c < 3; ++c) {
    out.u[c].noalias() += hat[c] * ku;
    if (c != skip) out.t[c].noalias() += hat[c] * kt;
  }
}

}  // namespace

const TriangleRule& seven_point_rule() {
  // Radon's degree-5 rule: the centroid and two orbits (1 - 2a, a, a) with a = (6 -+ sqrt 15) / 21,
  // weights 9/40 and (155 -+ sqrt 15) / 1200.
  static const TriangleRule rule = [] {
    TriangleRule r;
    const double s15 = std::sqrt(15.0);
    const double a[2] = {(6.0 - s15) / 21.0, (6.0 + s15) / 21.0};
    const double w[2] = {(155.0 - s15) / 1200.0, (155.0 + s15) / 1200.0};
    r.barycentric[0] = Eigen::Vector3d::Constant(1.0 / 3.0);
    r.weight[0] = 9.0 / 40.0;
    int i = 1;
    for (int o = 0; o < 2; ++o)
      for (int c = 0; c < 3; ++c, ++i) {
        r.barycentric[i] = Eigen::Vector3d::Constant(a[o]);
        r.barycentric[i][c] = 1.0 - 2.0 * a[o];
        r.weight[i] = w[o];
      }
    return r;
  }();
  return rule;
}

namespace {
// The Legendre polynomial P_n and its derivative at z, by the three-term recurrence.
struct Legendre {
  double p, dp;
};
Legendre legendre(int n, double z) {
  double p0 = 1.0, p1 = z;
  for (int j = 2; j <= n; ++j) {
    const double p2 = ((2.0 * j - 1.0) * z * p1 - (j - 1.0) * p0) / j;
    p0 = p1;
    p1 = p2;
  }
  return {p1, n * (z * p1 - p0) / (z * z - 1.0)};
}
}  // namespace

void gauss_legendre_01(int n, std::vector<double>& nodes, std::vector<double>& weights) {
  if (n < 1) throw Error("gauss_legendre_01: need at least one point");
  nodes.assign(n, 0.0);
  weights.assign(n, 0.0);
  // Newton on P_n from the classical cosine guesses.
  for (int i = 0; i < n; ++i) {
    double z = std::cos(KelvinKernel::pi * (i + 0.75) / (n + 0.5));
    for (int it = 0; it < 100; ++it) {
      const Legendre v = legendre(n, z);
      const double dz = v.p / v.dp;
      z -= dz;
      if (std::abs(dz) < 1e-16) break;
    }
    const double dp = legendre(n, z).dp;           // at the converged root, for the weight
    nodes[i] = 0.5 * (1.0 - z);                    // map [-1, 1] -> [0, 1]
    weights[i] = 1.0 / ((1.0 - z * z) * dp * dp);  // 2 / ((1 - z^2) P'^2), halved for [0, 1]
  }
}

BemTriangle make_bem_triangle(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2) {
  BemTriangle t;
  t.p = {p0, p1, p2};
  const Eigen::Vector3d c = (p1 - p0).cross(p2 - p0);
  const double twice_area = c.norm();
  t.area = 0.5 * twice_area;
  t.normal = c / twice_area;
  t.centroid = (p0 + p1 + p2) / 3.0;
  t.diameter = std::max({(p1 - p0).norm(), (p2 - p1).norm(), (p0 - p2).norm()});
  const TriangleRule& rule = seven_point_rule();
  for (int q = 0; q < 7; ++q) {
    const Eigen::Vector3d& b = rule.barycentric[q];
    t.far_points[q] = b[0] * p0 + b[1] * p1 + b[2] * p2;
  }
  return t;
}

TriangleQuadrature::TriangleQuadrature(const BemQuadrature& options) : options_(options) {
  if (options_.duffy_points < 2) throw Error("BEM quadrature: need at least 2 Duffy points per direction");
  if (options_.near_factor < 0 || options_.max_near_depth < 0 || options_.skinny_ratio <= 0 ||
      options_.max_fan_pieces < 1)
    throw Error("BEM quadrature: invalid options");
  gauss_legendre_01(options_.duffy_points, gauss_nodes_, gauss_weights_);
}

void TriangleQuadrature::integrate(const KelvinKernel& k, const Eigen::Vector3d& x, const BemTriangle& tri, int corner,
                                   TriangleIntegrals& out) const {
  if (corner >= 0)
    singular(k, tri, corner, out);
  else if (is_near(x, tri))
    near(k, x, tri, out);
  else
    regular(k, x, tri, out);
}

void TriangleQuadrature::regular(const KelvinKernel& k, const Eigen::Vector3d& x, const BemTriangle& tri,
                                 TriangleIntegrals& out) const {
  out.set_zero();
  const TriangleRule& rule = seven_point_rule();
  for (int q = 0; q < 7; ++q) {
    const Eigen::Vector3d& b = rule.barycentric[q];
    const double hat[3] = {b[0], b[1], b[2]};
    add_point(k, x, tri.far_points[q], tri.normal, rule.weight[q] * tri.area, hat, -1, out);
  }
}

void TriangleQuadrature::near(const KelvinKernel& k, const Eigen::Vector3d& x, const BemTriangle& tri,
                              TriangleIntegrals& out) const {
  out.set_zero();
  const std::array<Eigen::Vector3d, 3> bary = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                               Eigen::Vector3d::UnitZ()};
  near_piece(k, x, tri, bary, 0, out);
}

// A piece of `tri` given by the barycentrics of its corners; the hats stay those of `tri`.
void TriangleQuadrature::near_piece(const KelvinKernel& k, const Eigen::Vector3d& x, const BemTriangle& tri,
                                    const std::array<Eigen::Vector3d, 3>& bary, int depth,
                                    TriangleIntegrals& out) const {
  auto point = [&](const Eigen::Vector3d& b) { return (b[0] * tri.p[0] + b[1] * tri.p[1] + b[2] * tri.p[2]).eval(); };
  const double piece_diameter = tri.diameter / double(1 << depth);  // 1->4 splits halve every edge
  const Eigen::Vector3d centroid = point((bary[0] + bary[1] + bary[2]) / 3.0);
  const double lim = options_.near_factor * piece_diameter;
  if (depth >= options_.max_near_depth || (x - centroid).squaredNorm() >= lim * lim) {
    const double piece_area = tri.area / double(1 << (2 * depth));
    const TriangleRule& rule = seven_point_rule();
    for (int q = 0; q < 7; ++q) {
      const Eigen::Vector3d& c = rule.barycentric[q];
      const Eigen::Vector3d b = c[0] * bary[0] + c[1] * bary[1] + c[2] * bary[2];
      const double hat[3] = {b[0], b[1], b[2]};
      add_point(k, x, point(b), tri.normal, rule.weight[q] * piece_area, hat, -1, out);
    }
    return;
  }
  const Eigen::Vector3d m01 = 0.5 * (bary[0] + bary[1]), m12 = 0.5 * (bary[1] + bary[2]),
                        m20 = 0.5 * (bary[2] + bary[0]);
  near_piece(k, x, tri, {bary[0], m01, m20}, depth + 1, out);
  near_piece(k, x, tri, {m01, bary[1], m12}, depth + 1, out);
  near_piece(k, x, tri, {m20, m12, bary[2]}, depth + 1, out);
  near_piece(k, x, tri, {m12, m20, m01}, depth + 1, out);
}

// Duffy: y = (1 - s) P0 + s Q(τ), Q(τ) = (1 - τ) P1 + τ P2 on a fan piece τ in [τ0, τ1],
// dΓ = s · 2 area(piece) ds dt. The 1/r of U and the O(1/r) of T φ_k (k != corner: ∂r/∂n = 0 on
// the flat triangle, φ_k = O(r)) cancel against the s of the Jacobian.
void TriangleQuadrature::singular(const KelvinKernel& k, const BemTriangle& tri, int corner,
                                  TriangleIntegrals& out) const {
  out.set_zero();
  const int c0 = corner, c1 = (corner + 1) % 3, c2 = (corner + 2) % 3;
  const Eigen::Vector3d& p0 = tri.p[c0];
  const Eigen::Vector3d& p1 = tri.p[c1];
  const Eigen::Vector3d& p2 = tri.p[c2];
  const double base = (p2 - p1).norm();
  const double height = 2.0 * tri.area / base;
  const int pieces =
      std::clamp(static_cast<int>(std::ceil(base / (options_.skinny_ratio * height))), 1, options_.max_fan_pieces);
  const double piece_jacobian = 2.0 * tri.area / pieces;
  const int n = options_.duffy_points;
  for (int piece = 0; piece < pieces; ++piece) {
    const double tau0 = double(piece) / pieces, tau1 = double(piece + 1) / pieces;
    for (int b = 0; b < n; ++b) {
      const double tau = tau0 + gauss_nodes_[b] * (tau1 - tau0);
      const Eigen::Vector3d q = (1.0 - tau) * p1 + tau * p2;
      for (int a = 0; a < n; ++a) {
        const double s = gauss_nodes_[a];
        const Eigen::Vector3d y = (1.0 - s) * p0 + s * q;
        double hat[3];
        hat[c0] = 1.0 - s;
        hat[c1] = s * (1.0 - tau);
        hat[c2] = s * tau;
        add_point(k, p0, y, tri.normal, gauss_weights_[a] * gauss_weights_[b] * s * piece_jacobian, hat, c0, out);
      }
    }
  }
}

}  // namespace gf
