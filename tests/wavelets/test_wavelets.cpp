// Wavelet transforms on surface domains (docs/algorithms.md §6): perfect reconstruction, agreement with
// a direct transcription of §6, the vanishing moment of the lifted schemes, interpolation of the
// unlifted ones, stencil and flop bookkeeping.
//
// Tolerances: the transforms are a few (L <= 3) levels of sums of at most 8 terms with weights
// <= 1 in magnitude and update weights σ <= 1, so each value carries a few ulps per level; 1e-12
// relative (about 5000 ulps) leaves a wide margin while catching any wrong weight or index.
// GCC 12 reports false "may be used uninitialized" warnings inside Eigen's AVX-512 reductions.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/wavelets/surface_wavelets.h"
#include "wavelet_fixtures.h"

using namespace gf;
using namespace gf::test;

namespace {

// §6 transcribed directly, on global vertex numbers and whole-mesh arrays, one level at a time:
// the independent reference for the precomputed stencils (forward transform of one scalar field).
Eigen::VectorXd reference_forward(const MultiresMesh& mm, const std::vector<std::int32_t>& domain, WaveletScheme s,
                                  LiftingIntegrals li, const Eigen::VectorXd& x_local) {
  const std::int64_t n = mm.num_vertices();
  const int L = mm.levels;
  std::vector<char> in(static_cast<std::size_t>(n), 0);
  for (std::int32_t v : domain) in[v] = 1;
  const auto D = [&](std::int32_t v) { return v >= 0 && in[v]; };
  // Prediction weights of each odd vertex in D as (source, weight) lists.
  std::vector<std::vector<std::pair<std::int32_t, double>>> pred(static_cast<std::size_t>(n));
  for (std::int32_t m : domain) {
    if (m < mm.num_base_vertices()) continue;
    const OddStencil& t = mm.stencil(m);
    if (uses_butterfly(s) && t.has_butterfly() && D(t.a) && D(t.b) && D(t.c) && D(t.d) && D(t.e) && D(t.f) && D(t.g) &&
        D(t.h)) {
      pred[m] = {{t.a, 0.5},     {t.b, 0.5},     {t.c, 0.125},   {t.d, 0.125},
                 {t.e, -0.0625}, {t.f, -0.0625}, {t.g, -0.0625}, {t.h, -0.0625}};
    } else {
      const int k = D(t.a) + D(t.b);
      if (D(t.a)) pred[m].push_back({t.a, 1.0 / k});
      if (D(t.b)) pred[m].push_back({t.b, 1.0 / k});
    }
  }
  // I[l][v] on the whole mesh numbering.
  std::vector<Eigen::VectorXd> I(static_cast<std::size_t>(L) + 1);
  if (li == LiftingIntegrals::geometric) {
    for (int l = 0; l <= L; ++l) I[l] = mm.nodal_areas(l);
  } else {
    I[L] = mm.nodal_areas(L);
    for (int l = L - 1; l >= 0; --l) {
      I[l] = I[l + 1].head(mm.level_count[l]);
      for (std::int64_t m = mm.level_count[l]; m < mm.level_count[l + 1]; ++m)
        if (in[m])
          for (auto [p, w] : pred[m]) I[l][p] += w * I[l + 1][m];
    }
  }
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  for (std::size_t j = 0; j < domain.size(); ++j) x[domain[j]] = x_local[static_cast<Eigen::Index>(j)];
  for (int l = L - 1; l >= 0; --l) {
    for (std::int64_t m = mm.level_count[l]; m < mm.level_count[l + 1]; ++m) {
      if (!in[m]) continue;
      double p = 0;
      for (auto [v, w] : pred[m]) p += w * x[v];
      x[m] -= p;
    }
    if (!is_lifted(s)) continue;
    for (std::int64_t m = mm.level_count[l]; m < mm.level_count[l + 1]; ++m) {
      if (!in[m]) continue;
      const OddStencil& t = mm.stencil(m);
      const int k = D(t.a) + D(t.b);
      for (std::int32_t a : {t.a, t.b})
        if (D(a)) x[a] += I[l + 1][m] / (k * I[l][a]) * x[m];
    }
  }
  Eigen::VectorXd out(static_cast<Eigen::Index>(domain.size()));
  for (std::size_t j = 0; j < domain.size(); ++j) out[static_cast<Eigen::Index>(j)] = x[domain[j]];
  return out;
}

double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).norm() / std::max(b.norm(), 1e-300); }

}  // namespace

TEST(Wavelets, DomainsCoverTheRequestedCases) {
  for (const NamedMesh& m : meshes()) {
    const std::vector<Domain> ds = domains(m.mm);
    for (const Domain& d : ds) {
      ASSERT_FALSE(d.v.empty()) << m.name << ": " << d.name;
      const SurfaceWaveletTransform W(m.mm, d.v, WaveletScheme::linear);
      if (d.name == "single base vertex") {
        EXPECT_EQ(W.level_counts()[0], 1) << m.name;
      }
      if (d.name == "no base vertex") {
        EXPECT_EQ(W.level_counts()[0], 0) << m.name;
      }
      if (d.name == "finest level only") {
        EXPECT_EQ(W.level_counts()[m.mm.levels - 1], 0) << m.name;
      }
      if (d.name == "holes" || d.name == "fixed (lowest quarter)" || d.name == "free (above the lowest quarter)") {
        for (int l = 0; l <= m.mm.levels; ++l) {  // a proper subset at every level
          EXPECT_GT(W.new_at_level(l), 0) << m.name << ": " << d.name << " level " << l;
          EXPECT_LT(W.level_counts()[l], m.mm.level_count[l]) << m.name << ": " << d.name << " level " << l;
        }
      }
    }
  }
}

TEST(Wavelets, PerfectReconstruction) {
  for (const NamedMesh& m : meshes())
    for (const Domain& d : domains(m.mm))
      for (WaveletScheme s : all_schemes)
        for (LiftingIntegrals li : {LiftingIntegrals::refinable, LiftingIntegrals::geometric}) {
          if (!is_lifted(s) && li == LiftingIntegrals::geometric) continue;
          const SurfaceWaveletTransform W(m.mm, d.v, s, li);
          EXPECT_EQ(W.integral_fallbacks(), 0);
          const Eigen::MatrixXd X = random_matrix(W.rows(), 3, 11);
          Eigen::MatrixXd Y = X;
          W.forward(Y);
          W.inverse(Y);
          EXPECT_LT(rel(Y, X), 1e-12) << m.name << ", " << d.name << ", " << to_string(s) << ", " << to_string(li);
          Y = X;  // and the other way round
          W.inverse(Y);
          W.forward(Y);
          EXPECT_LT(rel(Y, X), 1e-12) << m.name << ", " << d.name << ", " << to_string(s) << ", " << to_string(li);
        }
}

TEST(Wavelets, MatchesADirectTranscriptionOfTheSpec) {
  for (const NamedMesh& m : meshes())
    for (const Domain& d : domains(m.mm))
      for (WaveletScheme s : all_schemes)
        for (LiftingIntegrals li : {LiftingIntegrals::refinable, LiftingIntegrals::geometric}) {
          const SurfaceWaveletTransform W(m.mm, d.v, s, li);
          const Eigen::MatrixXd X = random_matrix(W.rows(), 1, 5);
          Eigen::MatrixXd Y = X;
          W.forward(Y);
          for (int c = 0; c < 3; ++c) {
            Eigen::VectorXd xc(W.size()), yc(W.size());
            for (Eigen::Index j = 0; j < W.size(); ++j) {
              xc[j] = X(3 * j + c, 0);
              yc[j] = Y(3 * j + c, 0);
            }
            const Eigen::VectorXd ref = reference_forward(m.mm, d.v, s, li, xc);
            EXPECT_LT(rel(yc, ref), 1e-13)
                << m.name << ", " << d.name << ", " << to_string(s) << ", " << to_string(li) << ", component " << c;
          }
        }
}

TEST(Wavelets, MatrixVectorAndRawFormsAgree) {
  const MultiresMesh& mm = meshes()[0].mm;
  const std::vector<std::int32_t> dom = domains(mm)[1].v;
  for (WaveletScheme s : all_schemes) {
    const SurfaceWaveletTransform W(mm, dom, s);
    const Eigen::MatrixXd X = random_matrix(W.rows(), 4, 3);
    Eigen::MatrixXd Y = X;
    W.forward(Y);
    for (Eigen::Index c = 0; c < 4; ++c) {
      Eigen::VectorXd v = X.col(c);
      W.forward(v);  // a VectorXd binds as one column
      EXPECT_EQ((v - Y.col(c)).norm(), 0.0) << to_string(s);
    }
    // Raw form with a stride: block vectors interleaved with padding.
    const std::int64_t stride = W.rows() + 5;
    std::vector<double> raw(static_cast<std::size_t>(4 * stride), 42.0);
    for (Eigen::Index c = 0; c < 4; ++c)
      for (Eigen::Index r = 0; r < W.rows(); ++r) raw[c * stride + r] = X(r, c);
    W.forward(raw.data(), 4, stride);
    for (Eigen::Index c = 0; c < 4; ++c) {
      for (Eigen::Index r = 0; r < W.rows(); ++r) ASSERT_EQ(raw[c * stride + r], Y(r, c));
      for (std::int64_t r = W.rows(); r < stride; ++r) ASSERT_EQ(raw[c * stride + r], 42.0) << "padding untouched";
    }
    // A sub-block of a larger matrix (outer stride) through Ref.
    Eigen::MatrixXd big = Eigen::MatrixXd::Zero(W.rows() + 6, 4);
    big.topRows(W.rows()) = X;
    W.forward(big.topRows(W.rows()));
    EXPECT_EQ((big.topRows(W.rows()) - Y).norm(), 0.0);
    EXPECT_EQ(big.bottomRows(6).norm(), 0.0);
    Eigen::MatrixXd wrong(W.rows() + 3, 1);
    EXPECT_THROW(W.forward(wrong), Error);
  }
}

// The runtime's layout, 4 doubles per vertex: the same field as inverse() gives, to round-off
// (the lifting update is applied by parent there, with FMA contraction left to the compiler),
// and the 4th slot never leaks into the other three.
TEST(Wavelets, PaddedInverseEqualsTheInverseToRoundOff) {
  for (const NamedMesh& m : meshes())
    for (const Domain& d : domains(m.mm))
      for (WaveletScheme s : all_schemes) {
        const SurfaceWaveletTransform W(m.mm, d.v, s);
        const Eigen::MatrixXd X = random_matrix(W.rows(), 1, 17);
        Eigen::VectorXd y = X.col(0);
        W.inverse(y);
        for (double fourth : {0.0, 1e300}) {
          std::vector<double> x4(static_cast<std::size_t>(4 * W.size()), fourth);
          for (Eigen::Index j = 0; j < W.size(); ++j)
            for (int c = 0; c < 3; ++c) x4[static_cast<std::size_t>(4 * j + c)] = X(3 * j + c, 0);
          W.inverse_padded(x4.data());
          Eigen::VectorXd z(W.rows());
          for (Eigen::Index j = 0; j < W.size(); ++j)
            for (int c = 0; c < 3; ++c) z[3 * j + c] = x4[static_cast<std::size_t>(4 * j + c)];
          EXPECT_LT(rel(z, y), 1e-14) << m.name << ", " << d.name << ", " << to_string(s) << ", 4th slot " << fourth;
        }
      }
}

// Σ_{i in D} a_i ψ(i), a_i the finest nodal areas: the integral of the finest-level hat-function
// interpolant of ψ (which vanishes off D's vertices), relative to Σ a_i |ψ(i)|.
double relative_moment(const SurfaceWaveletTransform& W, const Eigen::VectorXd& a, std::int64_t j) {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(W.rows());
  x[3 * j] = 1;
  W.inverse(x);
  double s = 0, t = 0;
  for (std::int64_t i = 0; i < W.size(); ++i) {
    s += a[W.domain()[i]] * x[3 * i];
    t += a[W.domain()[i]] * std::abs(x[3 * i]);
    EXPECT_EQ(x[3 * i + 1], 0.0);  // components never mix
  }
  return s / t;
}

TEST(Wavelets, LiftedWaveletsHaveZeroIntegral) {
  // Refinable integrals (the default) make Σ a_i ψ(i) = 0 exactly: test to round-off. Sums of a
  // few hundred terms of either sign: 1e-13 relative to Σ a |ψ| is ~500 ulps.
  for (const NamedMesh& m : meshes()) {
    const Eigen::VectorXd a = m.mm.nodal_areas(m.mm.levels);
    for (const Domain& d : domains(m.mm))
      for (WaveletScheme s : {WaveletScheme::lifted_linear, WaveletScheme::lifted_butterfly}) {
        const SurfaceWaveletTransform W(m.mm, d.v, s);
        double worst = 0;
        std::int64_t tested = 0;
        for (std::int64_t j = W.level_counts()[0]; j < W.size(); ++j) {
          if (W.parents_in_domain(j) == 0) continue;  // nothing to lift with: ψ is a scaling function
          worst = std::max(worst, std::abs(relative_moment(W, a, j)));
          ++tested;
        }
        EXPECT_LT(worst, 1e-13) << m.name << ", " << d.name << ", " << to_string(s) << " (" << tested << " wavelets)";
      }
  }
}

TEST(Wavelets, GeometricLiftingOnlyApproximatesZeroIntegral) {
  // §6 read literally (areas of the level-l polyhedron): small integrals, but not round-off.
  for (const NamedMesh& m : meshes()) {
    const Eigen::VectorXd a = m.mm.nodal_areas(m.mm.levels);
    for (WaveletScheme s : {WaveletScheme::lifted_linear, WaveletScheme::lifted_butterfly}) {
      const SurfaceWaveletTransform W(m.mm, domains(m.mm)[0].v, s, LiftingIntegrals::geometric);
      double worst = 0;
      for (std::int64_t j = W.level_counts()[0]; j < W.size(); ++j)
        worst = std::max(worst, std::abs(relative_moment(W, a, j)));
      EXPECT_GT(worst, 1e-6) << m.name << ", " << to_string(s);
      EXPECT_LT(worst, 0.35) << m.name << ", " << to_string(s);
      RecordProperty(m.name + " " + to_string(s) + " geometric worst relative moment", std::to_string(worst));
    }
  }
}

TEST(Wavelets, UnliftedWaveletsDoNotHaveZeroIntegral) {
  for (const NamedMesh& m : meshes()) {
    const Eigen::VectorXd a = m.mm.nodal_areas(m.mm.levels);
    for (const Domain& d : domains(m.mm)) {
      // Linear: an unlifted wavelet is a refined hat function, nonnegative: Σ a ψ = Σ a |ψ| >= a_j.
      const SurfaceWaveletTransform W(m.mm, d.v, WaveletScheme::linear);
      for (std::int64_t j = W.level_counts()[0]; j < W.size(); ++j) ASSERT_NEAR(relative_moment(W, a, j), 1.0, 1e-14);
      // Butterfly: the -1/16 lobes are small; the integral stays well away from zero.
      const SurfaceWaveletTransform B(m.mm, d.v, WaveletScheme::butterfly);
      double least = 1;
      for (std::int64_t j = B.level_counts()[0]; j < B.size(); ++j) least = std::min(least, relative_moment(B, a, j));
      EXPECT_GT(least, 0.5) << m.name << ", " << d.name;
    }
  }
}

TEST(Wavelets, UnliftedTransformsInterpolate) {
  for (const NamedMesh& m : meshes())
    for (const Domain& d : domains(m.mm))
      for (WaveletScheme s : {WaveletScheme::linear, WaveletScheme::butterfly}) {
        const SurfaceWaveletTransform W(m.mm, d.v, s);
        const Eigen::MatrixXd X = random_matrix(W.rows(), 2, 9);
        Eigen::MatrixXd Y = X;
        W.forward(Y);
        const Eigen::Index base = 3 * W.level_counts()[0];
        EXPECT_EQ((Y.topRows(base) - X.topRows(base)).norm(), 0.0) << m.name << ", " << d.name;
        // And an inverse from base samples alone reproduces them there (the details only add).
        Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(W.rows(), 2);
        Z.topRows(base) = X.topRows(base);
        W.inverse(Z);
        EXPECT_EQ((Z.topRows(base) - X.topRows(base)).norm(), 0.0) << m.name << ", " << d.name;
      }
}

TEST(Wavelets, ConstantsHaveNoDetailOnClosedMeshes) {
  // Both predictions reproduce constants (weights sum to 1), so on the whole mesh every detail of
  // a constant field vanishes; the lifted ones then keep the constant at level 0.
  for (const NamedMesh& m : meshes())
    for (WaveletScheme s : all_schemes) {
      const SurfaceWaveletTransform W(m.mm, domains(m.mm)[0].v, s);
      Eigen::VectorXd x = Eigen::VectorXd::Constant(W.rows(), 2.5);
      W.forward(x);
      const Eigen::Index base = 3 * W.level_counts()[0];
      EXPECT_LT(x.tail(x.size() - base).cwiseAbs().maxCoeff(), 1e-14) << m.name << ", " << to_string(s);
      EXPECT_LT((x.head(base).array() - 2.5).abs().maxCoeff(), 1e-14) << m.name << ", " << to_string(s);
    }
}

TEST(Wavelets, StencilsLevelsAndFlops) {
  for (const NamedMesh& m : meshes()) {
    const MultiresMesh& mm = m.mm;
    const std::vector<std::int32_t> all = domains(mm)[0].v;
    const double odd = static_cast<double>(mm.num_vertices() - mm.num_base_vertices());
    // Closed meshes, whole domain: every odd vertex has 2 parents and the full Butterfly stencil.
    const SurfaceWaveletTransform lin(mm, all, WaveletScheme::linear), llin(mm, all, WaveletScheme::lifted_linear),
        bf(mm, all, WaveletScheme::butterfly), lbf(mm, all, WaveletScheme::lifted_butterfly);
    EXPECT_EQ(lin.flops(), 4 * odd);
    EXPECT_EQ(llin.flops(), 8 * odd);
    EXPECT_EQ(bf.flops(), 16 * odd);
    EXPECT_EQ(lbf.flops(), 20 * odd);
    EXPECT_EQ(bf.butterfly_count(), static_cast<std::int64_t>(odd));
    EXPECT_EQ(lin.butterfly_count(), 0);
    EXPECT_NEAR(lbf.c_fwt(), 20 * odd / static_cast<double>(mm.num_vertices()), 1e-12);
    for (std::int64_t l = 0; l <= mm.levels; ++l) EXPECT_EQ(lin.level_counts()[l], mm.level_count[l]);
    // Parts of a domain: levels, local indices and stencil rows agree with the mesh.
    for (const Domain& d : domains(mm)) {
      const SurfaceWaveletTransform W(mm, d.v, WaveletScheme::lifted_butterfly);
      std::vector<char> in(static_cast<std::size_t>(mm.num_vertices()), 0);
      for (std::int32_t v : d.v) in[v] = 1;
      double flops = 0;
      for (std::int64_t j = 0; j < W.size(); ++j) {
        const std::int32_t v = d.v[j];
        ASSERT_EQ(W.local_index(v), j);
        ASSERT_EQ(W.level(j), mm.level_of(v));
        const StencilRow p = W.prediction(j), u = W.update(j);
        flops += 2 * (p.size + u.size);
        if (W.level(j) == 0) {
          ASSERT_EQ(p.size + u.size, 0);
          continue;
        }
        const OddStencil& s = mm.stencil(v);
        const int k = (in[s.a] ? 1 : 0) + (in[s.b] ? 1 : 0);
        ASSERT_EQ(W.parents_in_domain(j), k);
        ASSERT_EQ(u.size, k);
        ASSERT_EQ(p.size, W.uses_butterfly_at(j) ? 8 : k);
        double wsum = 0;
        for (int i = 0; i < p.size; ++i) {
          ASSERT_LT(p.index[i], W.level_counts()[W.level(j) - 1]) << "predict from coarser vertices only";
          wsum += p.weight[i];
        }
        if (p.size) {
          ASSERT_NEAR(wsum, 1.0, 1e-15);
        }
        for (int i = 0; i < u.size; ++i) ASSERT_GT(u.weight[i], 0);
      }
      EXPECT_EQ(W.flops(), flops);
    }
    std::vector<std::int32_t> v = all;
    EXPECT_EQ(lin.local_index(-1), -1);
    std::swap(v[3], v[4]);
    EXPECT_THROW(SurfaceWaveletTransform(mm, v, WaveletScheme::linear), Error);
    EXPECT_THROW(SurfaceWaveletTransform(mm, {0, 0, 1}, WaveletScheme::linear), Error);
    EXPECT_THROW(SurfaceWaveletTransform(mm, {0, static_cast<std::int32_t>(mm.num_vertices())}, WaveletScheme::linear),
                 Error);
  }
}

TEST(Wavelets, SchemeNames) {
  for (WaveletScheme s : all_schemes) EXPECT_EQ(wavelet_scheme_from_string(to_string(s)), s);
  EXPECT_THROW(wavelet_scheme_from_string("haar"), UsageError);
  EXPECT_EQ(lifting_integrals_from_string("geometric"), LiftingIntegrals::geometric);
  EXPECT_THROW(lifting_integrals_from_string("exact"), UsageError);
}

TEST(Wavelets, EmptyAndSingleVertexDomains) {
  const MultiresMesh& mm = meshes()[0].mm;
  for (WaveletScheme s : all_schemes) {
    const SurfaceWaveletTransform E(mm, {}, s);
    Eigen::MatrixXd x(0, 3);
    E.forward(x);
    E.inverse(x);
    EXPECT_EQ(E.flops(), 0);
    const SurfaceWaveletTransform one(mm, {static_cast<std::int32_t>(mm.num_vertices() - 1)}, s);
    Eigen::VectorXd y = Eigen::VectorXd::Constant(3, 1.5);
    one.forward(y);
    EXPECT_EQ(y, Eigen::VectorXd::Constant(3, 1.5)) << "an orphan odd vertex keeps its sample";
  }
}
