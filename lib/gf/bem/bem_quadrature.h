// Quadrature of the Kelvin kernels times the linear hat functions over one flat triangle, for
// collocation BEM (docs/algorithms.md §4, "Integration").
//
// For a collocation point x and a triangle t with corners p0, p1, p2 (barycentrics λ_k = hat
// function φ_k restricted to t), computes
//   u[k] = ∫_t U(x, y) φ_k(y) dΓy,   t[k] = ∫_t T(x, y) φ_k(y) dΓy   (3x3 blocks, k = 0, 1, 2)
// with the triangle's flat normal in T. Three regimes:
//   - x is corner c of t (found by vertex index by the caller): Duffy transform collapsing the
//     square onto corner c, Gauss–Legendre on the square (the 1/r of U and the O(1/r) of T φ_k,
//     k != c, become smooth); triangles whose opposite edge is long against their height are
//     split into fans so the angular integrand stays resolved. t[c] is the principal-value part,
//     which collocation with the rigid-body condition never needs: it is returned as zero.
//   - x closer than near_factor diameters to the centroid: 1->4 subdivision until every piece is
//     that far from x, then the 7-point rule on each piece.
//   - otherwise the 7-point degree-5 rule.
// Units: as the kernels (U per unit force in length/force, T in 1/area) times area.
#pragma once
#include <array>
#include <vector>

#include <Eigen/Core>

#include "gf/bem/kelvin_kernels.h"

namespace gf {

struct BemQuadrature {
  int duffy_points = 8;       // Gauss–Legendre points per direction of the Duffy square (spec: >= 6)
  double skinny_ratio = 1.5;  // split a touching triangle's opposite edge into pieces <= this x height
  int max_fan_pieces = 64;    // cap on those pieces (needle triangles)
  double near_factor = 2.0;   // subdivide when |x - centroid| < near_factor * diameter
  int max_near_depth = 6;     // 1->4 levels at most (4^6 pieces)
};

// A triangle's geometry, computed once per assembly and shared by all collocation rows.
struct BemTriangle {
  std::array<Eigen::Vector3d, 3> p;
  Eigen::Vector3d normal;  // unit, (p1 - p0) x (p2 - p0) direction (outward for CCW faces)
  double area = 0;
  Eigen::Vector3d centroid;
  double diameter = 0;                        // longest edge
  std::array<Eigen::Vector3d, 7> far_points;  // 7-point rule nodes (barycentrics: seven_point_rule())
};
BemTriangle make_bem_triangle(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2);

struct TriangleIntegrals {
  std::array<Eigen::Matrix3d, 3> u;
  std::array<Eigen::Matrix3d, 3> t;
  void set_zero() {
    for (int k = 0; k < 3; ++k) {
      u[k].setZero();
      t[k].setZero();
    }
  }
};

// The 7-point degree-5 rule on a triangle (Radon's rule): barycentric coordinates and weights
// summing to 1 (multiply by the area).
struct TriangleRule {
  std::array<Eigen::Vector3d, 7> barycentric;
  std::array<double, 7> weight;
};
const TriangleRule& seven_point_rule();

// Gauss–Legendre nodes and weights on [0, 1] (weights sum to 1), n >= 1.
void gauss_legendre_01(int n, std::vector<double>& nodes, std::vector<double>& weights);

class TriangleQuadrature {
 public:
  explicit TriangleQuadrature(const BemQuadrature& options = {});
  const BemQuadrature& options() const { return options_; }

  // Dispatch: `corner` is the local index (0..2) of the collocation vertex in the triangle, or -1.
  // Overwrites `out`.
  void integrate(const KelvinKernel& k, const Eigen::Vector3d& x, const BemTriangle& tri, int corner,
                 TriangleIntegrals& out) const;

  // The three regimes, each overwriting `out` (exposed for tests).
  void regular(const KelvinKernel& k, const Eigen::Vector3d& x, const BemTriangle& tri, TriangleIntegrals& out) const;
  void near(const KelvinKernel& k, const Eigen::Vector3d& x, const BemTriangle& tri, TriangleIntegrals& out) const;
  void singular(const KelvinKernel& k, const BemTriangle& tri, int corner, TriangleIntegrals& out) const;

  bool is_near(const Eigen::Vector3d& x, const BemTriangle& tri) const {
    const double lim = options_.near_factor * tri.diameter;
    return (x - tri.centroid).squaredNorm() < lim * lim;
  }

 private:
  void near_piece(const KelvinKernel& k, const Eigen::Vector3d& x, const BemTriangle& tri,
                  const std::array<Eigen::Vector3d, 3>& bary, int depth, TriangleIntegrals& out) const;
  BemQuadrature options_;
  std::vector<double> gauss_nodes_, gauss_weights_;
};

}  // namespace gf
