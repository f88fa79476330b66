// Kelvin kernels and the triangle quadrature of bem_quadrature.h.
#include <gtest/gtest.h>

#include <cmath>

#include "gf/bem/bem_quadrature.h"
#include "gf/bem/kelvin_kernels.h"
#include "gf/core/error.h"
#include "gf/core/material.h"

using namespace gf;

namespace {
const Material steel_like{2.0, 0.3};
}

TEST(KelvinKernels, DisplacementIsSymmetricAndReciprocal) {
  const KelvinKernel k(steel_like);
  const Eigen::Vector3d x(0.1, -0.2, 0.3), y(1.0, 0.5, -0.7);
  const Eigen::Matrix3d u = k.displacement(x, y);
  EXPECT_LT((u - u.transpose()).norm(), 1e-15 * u.norm());
  EXPECT_LT((u - k.displacement(y, x)).norm(), 1e-15 * u.norm());  // depends on r⃗ only through r_i r_j
}

// T must be the traction of the Kelvin displacement field: row i of T(x, y; n) is σ(y) n for the
// field u_j(y) = U_ij(x, y) of a unit force e_i at x. Central differences of U give the strain;
// with step h = 1e-5 at distance ~1 the O(h^2) truncation is ~1e-10 and round-off ~1e-16/h ~ 1e-11,
// so 1e-8 relative is a safe bound. A transposed T (the index-order mistake the spec warns about)
// is off by O(1).
TEST(KelvinKernels, TractionIsTheStressOfTheDisplacementField) {
  const KelvinKernel k(steel_like);
  const double mu = steel_like.shear_modulus(), lambda = steel_like.lame_lambda();
  const Eigen::Vector3d x(0.1, -0.2, 0.3), y(0.9, 0.4, -0.6);
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const double h = 1e-5;
  const Eigen::Matrix3d t = k.traction(x, y, n);
  for (int i = 0; i < 3; ++i) {
    Eigen::Matrix3d grad;  // grad(j, l) = ∂u_j / ∂y_l for force e_i
    for (int l = 0; l < 3; ++l) {
      const Eigen::Vector3d dy = h * Eigen::Vector3d::Unit(l);
      grad.col(l) = (k.displacement(x, y + dy).row(i) - k.displacement(x, y - dy).row(i)).transpose() / (2 * h);
    }
    const Eigen::Matrix3d strain = 0.5 * (grad + grad.transpose());
    const Eigen::Matrix3d stress = lambda * strain.trace() * Eigen::Matrix3d::Identity() + 2 * mu * strain;
    const Eigen::Vector3d traction = stress * n;
    EXPECT_LT((t.row(i).transpose() - traction).norm(), 1e-8 * t.norm()) << "force direction " << i;
  }
}

TEST(KelvinKernels, AccumulateMatchesTheClosedForms) {
  const KelvinKernel k(steel_like);
  const Eigen::Vector3d x(0.1, -0.2, 0.3), y(0.9, 0.4, -0.6), n = Eigen::Vector3d(1, 2, 2) / 3.0;
  Eigen::Matrix3d u = Eigen::Matrix3d::Zero(), t = Eigen::Matrix3d::Zero();
  k.accumulate(x, y, n, 0.5, u, t);
  EXPECT_LT((u - 0.5 * k.displacement(x, y)).norm(), 1e-14 * u.norm());
  EXPECT_LT((t - 0.5 * k.traction(x, y, n)).norm(), 1e-14 * t.norm());
}

TEST(BemQuadrature, GaussLegendreIsExactToDegree2nMinus1) {
  std::vector<double> x, w;
  for (int n : {1, 2, 6, 8, 12}) {
    gauss_legendre_01(n, x, w);
    for (int deg = 0; deg <= 2 * n - 1; ++deg) {
      double s = 0;
      for (int i = 0; i < n; ++i) s += w[i] * std::pow(x[i], deg);
      EXPECT_NEAR(s, 1.0 / (deg + 1), 1e-14) << "n " << n << " degree " << deg;
    }
  }
}

TEST(BemQuadrature, SevenPointRuleIsExactToDegree5) {
  // ∫_T λ0^a λ1^b λ2^c dA / area = 2 a! b! c! / (a + b + c + 2)!
  const TriangleRule& r = seven_point_rule();
  auto fact = [](int v) {
    double f = 1;
    for (int i = 2; i <= v; ++i) f *= i;
    return f;
  };
  for (int a = 0; a <= 5; ++a)
    for (int b = 0; a + b <= 5; ++b)
      for (int c = 0; a + b + c <= 5; ++c) {
        double s = 0;
        for (int q = 0; q < 7; ++q)
          s += r.weight[q] * std::pow(r.barycentric[q][0], a) * std::pow(r.barycentric[q][1], b) *
               std::pow(r.barycentric[q][2], c);
        EXPECT_NEAR(s, 2 * fact(a) * fact(b) * fact(c) / fact(a + b + c + 2), 1e-15);
      }
}

// Weakly singular integral with a closed form: over the right triangle (0,0), (a,0), (a,b) seen from
// its corner at the origin, ∫ dA / r = a asinh(b / a) (polar coordinates, ρ(θ) = a / cos θ), and
// tr U = (10 - 12ν) / (16 π μ (1 - ν) r). Summing the three hat integrals gives ∫ U. The Duffy
// integrand in s is polynomial, so the error is the angular Gauss error: at 8 points on a good
// triangle ~1e-12; the fan splitting keeps needles (b/a = 20 or 1/20) within ~1e-10 (measured
// 1.5e-10 at b/a = 20), far below the 1e-4 near-field error that dominates the quadrature.
TEST(BemQuadrature, DuffyIntegratesTheWeakSingularityOfU) {
  const Material m{1.0, 0.3};
  const KelvinKernel k(m);
  const TriangleQuadrature quad;
  const double c = (10 - 12 * m.poisson_ratio) / (16 * KelvinKernel::pi * m.shear_modulus() * (1 - m.poisson_ratio));
  for (double b : {1.0, 0.05, 20.0}) {
    const double a = 1.0;
    const BemTriangle tri =
        make_bem_triangle(Eigen::Vector3d::Zero(), Eigen::Vector3d(a, 0, 0), Eigen::Vector3d(a, b, 0));
    TriangleIntegrals ti;
    quad.singular(k, tri, 0, ti);
    const double trace = (ti.u[0] + ti.u[1] + ti.u[2]).trace();
    const double exact = c * a * std::asinh(b / a);
    std::printf("Duffy, b/a = %g: relative error %.2e\n", b, std::abs(trace / exact - 1.0));
    EXPECT_NEAR(trace / exact, 1.0, 1e-9) << "b/a = " << b;
  }
}

// On a flat triangle touching x, T φ_k (k != corner) has ∂r/∂n = 0 and only the in-plane
// antisymmetric part remains: its integral has zero normal-normal and zero in-plane symmetric part.
TEST(BemQuadrature, SingularTractionOnAFlatTriangleIsAntisymmetricInPlane) {
  const KelvinKernel k(Material{1.0, 0.3});
  const TriangleQuadrature quad;
  const BemTriangle tri =
      make_bem_triangle(Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 0.1, 0), Eigen::Vector3d(0.2, 0.9, 0));
  TriangleIntegrals ti;
  quad.singular(k, tri, 0, ti);
  EXPECT_EQ(ti.t[0].norm(), 0.0);  // the principal-value corner is never formed
  for (int c = 1; c < 3; ++c) {
    EXPECT_LT((ti.t[c] + ti.t[c].transpose()).norm(), 1e-14 * ti.t[c].norm());
    EXPECT_GT(ti.t[c].norm(), 0.0);
  }
}

// The near-field subdivision must agree with a brute-force reference (the 7-point rule on a
// 4^7-piece uniform subdivision) for a point at 0.2 diameters above a triangle, where the plain
// 7-point rule is visibly wrong. Tolerance: the spec expects ~6e-6 from the near rule.
TEST(BemQuadrature, NearSubdivisionConverges) {
  const KelvinKernel k(Material{1.0, 0.3});
  const BemTriangle tri =
      make_bem_triangle(Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0.4, 0.9, 0));
  const Eigen::Vector3d x(0.5, 0.3, 0.2);
  BemQuadrature ref_opts;
  ref_opts.near_factor = 1e9;  // always split, down to the depth cap: uniform 4^7 pieces
  ref_opts.max_near_depth = 7;
  TriangleIntegrals ref, near, plain;
  TriangleQuadrature(ref_opts).near(k, x, tri, ref);
  const TriangleQuadrature quad;
  quad.near(k, x, tri, near);
  quad.regular(k, x, tri, plain);
  double err_near = 0, err_plain = 0, scale = 0;
  for (int c = 0; c < 3; ++c) {
    err_near += (near.u[c] - ref.u[c]).squaredNorm() + (near.t[c] - ref.t[c]).squaredNorm();
    err_plain += (plain.u[c] - ref.u[c]).squaredNorm() + (plain.t[c] - ref.t[c]).squaredNorm();
    scale += ref.u[c].squaredNorm() + ref.t[c].squaredNorm();
  }
  const double rel_near = std::sqrt(err_near / scale), rel_plain = std::sqrt(err_plain / scale);
  std::printf("near-field rule: relative error %.2e (plain 7-point %.2e)\n", rel_near, rel_plain);
  EXPECT_LT(rel_near, 1e-4);
  EXPECT_GT(rel_plain, 10 * rel_near);
}

TEST(Material, RejectsBadValues) {
  EXPECT_NO_THROW(validate_material(Material{1e9, 0.3}));
  EXPECT_NO_THROW(validate_material(Material{1.0, -0.9}));
  for (const Material& m : {Material{0.0, 0.3}, Material{-1.0, 0.3}, Material{NAN, 0.3}, Material{1.0, 0.5},
                            Material{1.0, -1.0}, Material{1.0, 0.7}, Material{1.0, NAN}}) {
    try {
      validate_material(m, "--material");
      ADD_FAILURE() << "accepted E " << m.youngs_modulus << " nu " << m.poisson_ratio;
    } catch (const UsageError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("--material"), std::string::npos) << msg;
      EXPECT_TRUE(msg.find("Young") != std::string::npos || msg.find("Poisson") != std::string::npos) << msg;
    }
  }
}
