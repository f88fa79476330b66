// Hierarchical basis functions and hierarchical Green's functions (gf/wavelets/hierarchical_greens.h,
// docs/algorithms.md §10): direct responses to the traction fields φ[l,k] e_axis equal the refinement
// relation Ξ[l] = Ξ[l+1] H_l to round-off; φ[l,k] interpolates at the level-l free vertices and is
// exactly predicted at every finer level; partition of unity and the integrals; column counts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

#include <fmt/core.h>

#include "gf/bem/bem_greens_functions.h"
#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/wavelets/hierarchical_greens.h"
#include "gf/wavelets/surface_wavelets.h"

using namespace gf;

namespace {
const HierarchicalFilter filters[] = {HierarchicalFilter::linear, HierarchicalFilter::butterfly};

struct Model {
  MultiresMesh mesh;
  Support support;
  Eigen::MatrixXd xi;                                     // Ξ[L]: free columns, rows in vertex order
  std::map<std::pair<int, int>, Eigen::MatrixXd> direct;  // (filter, l) -> response to traction_fields(l)
};

// An icosahedron sphere of L levels standing on its lowest 20%: the finest free columns and, from
// the same BEM system, the direct responses to every level's hierarchical traction fields.
const Model& model(int L) {
  static std::map<int, Model> cache;
  auto it = cache.find(L);
  if (it != cache.end()) return it->second;
  set_verbosity(Verbosity::quiet);
  Model m;
  m.mesh = loop_subdivide(make_icosahedron(), L);
  m.support = select_support(m.mesh, {"lowest:0.2"}, "ico");
  GreensRequest req;
  req.body_force = false;
  std::vector<std::pair<std::pair<int, int>, Eigen::Index>> slots;
  Eigen::Index cols = 0;
  std::vector<Eigen::MatrixXd> fields;
  for (int f = 0; f < 2; ++f) {
    const HierarchicalBasis H(m.mesh, m.support, filters[f]);
    for (int l = 0; l < L; ++l) {
      fields.push_back(H.traction_fields(l));
      slots.push_back({{f, l}, cols});
      cols += fields.back().cols();
    }
  }
  req.specified.resize(3 * m.mesh.num_vertices(), cols);
  for (std::size_t k = 0; k < fields.size(); ++k)
    req.specified.middleCols(slots[k].second, fields[k].cols()) = fields[k];
  GreensFunctions g = compute_greens_functions(m.mesh.finest_mesh(), m.support.fixed, Material{1.0, 0.3}, req);
  m.xi = std::move(g.xi);
  for (std::size_t k = 0; k < fields.size(); ++k)
    m.direct[slots[k].first] = g.responses.middleCols(slots[k].second, fields[k].cols());
  return cache.emplace(L, std::move(m)).first->second;
}

// Ξ[L] (H_{l->L} ⊗ I_3) straight from the product of the basis, for comparison with level-by-level.
Eigen::MatrixXd times_basis(const Eigen::MatrixXd& xi, const Eigen::SparseMatrix<double>& B) {
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(xi.rows(), 3 * B.cols());
  for (Eigen::Index k = 0; k < B.outerSize(); ++k)
    for (Eigen::SparseMatrix<double>::InnerIterator it(B, k); it; ++it)
      out.middleCols<3>(3 * k) += it.value() * xi.middleCols<3>(3 * it.row());
  return out;
}
}  // namespace

TEST(HierarchicalGreens, DirectResponsesEqualTheRefinementRelation) {
  for (int L : {2, 3}) {
    const Model& m = model(L);
    for (int f = 0; f < 2; ++f) {
      const HierarchicalBasis H(m.mesh, m.support, filters[f]);
      for (int l = 0; l < L; ++l) {
        const Eigen::MatrixXd refined = H.coarsen(m.xi, L, l);
        const Eigen::MatrixXd& direct = m.direct.at({f, l});
        ASSERT_EQ(refined.cols(), 3 * H.count(l));
        ASSERT_EQ(direct.cols(), refined.cols());
        // Both are A^-1 (R φ) vs (A^-1 R) φ with one LU: they differ by round-off amplified by cond(A) (~1e2 here).
        const double rel = (refined - direct).cwiseAbs().maxCoeff() / direct.cwiseAbs().maxCoeff();
        EXPECT_LT(rel, 1e-9) << "L " << L << ", " << to_string(filters[f]) << ", level " << l;
        EXPECT_GT(direct.cwiseAbs().maxCoeff(), 1e-3) << "non-trivial responses";
        // Level by level equals the product H_{l->L} at once.
        EXPECT_LT((times_basis(m.xi, H.basis(l)) - refined).cwiseAbs().maxCoeff(),
                  1e-12 * refined.cwiseAbs().maxCoeff());
      }
    }
  }
}

TEST(HierarchicalGreens, BasisInterpolatesAndIsExactlyPredictedAtFinerLevels) {
  const Model& m = model(3);
  for (HierarchicalFilter f : filters) {
    const HierarchicalBasis H(m.mesh, m.support, f);
    EXPECT_EQ(H.domain(), m.support.free_domain());
    const SurfaceWaveletTransform W(m.mesh, m.support.free_domain(),
                                    f == HierarchicalFilter::linear ? WaveletScheme::linear : WaveletScheme::butterfly);
    for (int l = 0; l <= 3; ++l) {
      const Eigen::SparseMatrix<double> B = H.basis(l);
      ASSERT_EQ(B.rows(), H.size());
      ASSERT_EQ(B.cols(), H.count(l));
      const Eigen::MatrixXd D = Eigen::MatrixXd(B);
      // φ[l,k](x_{l,j}) = δ_kj at the level-l free vertices: exactly (copies of ones and zeros).
      EXPECT_EQ(D.topRows(H.count(l)), Eigen::MatrixXd::Identity(H.count(l), H.count(l))) << "level " << l;
      // The unlifted forward transform has zero details at every level > l: φ[l,k] is exactly the
      // prediction from its level-l values (together with the interpolation this determines φ).
      for (Eigen::Index k = 0; l < 3 && k < D.cols(); ++k) {
        Eigen::MatrixXd x(3 * H.size(), 1);
        for (Eigen::Index j = 0; j < H.size(); ++j) x.block<3, 1>(3 * j, 0).setConstant(D(j, k));
        W.forward(x);
        EXPECT_LT(x.bottomRows(3 * (H.size() - H.count(l))).cwiseAbs().maxCoeff(), 1e-14)
            << "level " << l << " column " << k;
      }
      if (l < 3) {
        const Eigen::SparseMatrix<double>& h = H.refinement(l);
        EXPECT_EQ(h.rows(), H.count(l + 1));
        EXPECT_EQ(h.cols(), H.count(l));
      }
    }
    // Butterfly has the -1/16 wings somewhere (so the two filters really differ).
    const Eigen::SparseMatrix<double>& h2 = H.refinement(2);
    EXPECT_EQ(h2.coeffs().minCoeff() < 0, f == HierarchicalFilter::butterfly);
  }
}

TEST(HierarchicalGreens, PartitionOfUnityAndIntegrals) {
  const Model& m = model(3);
  const Eigen::VectorXd a = m.mesh.nodal_areas(3);
  double free_area = 0;
  for (std::int32_t v : m.support.free_domain()) free_area += a[v];
  for (HierarchicalFilter f : filters) {
    const HierarchicalBasis H(m.mesh, m.support, f);
    for (int l = 0; l <= 3; ++l) {
      // A cap support leaves no free vertex without a free parent: Σ_k φ[l,k] = 1 on the free domain.
      EXPECT_EQ(H.orphans_above(l), 0);
      EXPECT_LT((H.partition_sum(l).array() - 1.0).abs().maxCoeff(), 1e-14) << to_string(f) << " level " << l;
      const Eigen::VectorXd I = H.integrals(l, a);
      ASSERT_EQ(I.size(), H.count(l));
      EXPECT_NEAR(I.sum(), free_area, 1e-13 * free_area) << to_string(f) << " level " << l;
      // ∫φ[l,k] = Σ_j (H_{l->L})_jk a_j, and coarse basis functions cover about 4^(L-l) fine ones.
      const Eigen::SparseMatrix<double> B = H.basis(l);
      Eigen::VectorXd af(H.size());
      for (Eigen::Index j = 0; j < H.size(); ++j) af[j] = a[H.domain()[j]];
      EXPECT_LT((Eigen::VectorXd(B.transpose() * af) - I).cwiseAbs().maxCoeff(), 1e-14 * I.cwiseAbs().maxCoeff());
      const double mean_fine = free_area / static_cast<double>(H.size());
      EXPECT_GT(I.mean(), 0.5 * std::pow(4.0, 3 - l) * mean_fine);
      EXPECT_LT(I.mean(), 2.0 * std::pow(4.0, 3 - l) * mean_fine);
      if (f == HierarchicalFilter::linear) {
        EXPECT_GT(I.minCoeff(), 0.0) << "Linear weights are positive";
      }
    }
  }

  // A support that orphans a free vertex: fix two adjacent base vertices at the top (and the cap).
  Support s = m.support;
  std::int64_t orphan = -1;
  for (std::int64_t v = m.mesh.num_base_vertices(); v < m.mesh.level_count[1]; ++v) {
    const OddStencil& st = m.mesh.stencil(v);
    if (!s.fixed[st.a] && !s.fixed[st.b] && (orphan < 0 || m.mesh.V(v, 2) > m.mesh.V(orphan, 2))) orphan = v;
  }
  ASSERT_GE(orphan, 0);
  s.fixed[m.mesh.stencil(orphan).a] = s.fixed[m.mesh.stencil(orphan).b] = 1;
  double area2 = 0;
  for (std::int32_t v : s.free_domain()) area2 += a[v];
  for (HierarchicalFilter f : filters) {
    const HierarchicalBasis H(m.mesh, s, f);
    EXPECT_EQ(H.orphans_above(0), 1) << "the midpoint of the fixed edge";
    EXPECT_EQ(H.orphans_above(1), 0);
    const Eigen::VectorXd c = H.partition_sum(0);
    Eigen::VectorXd af(H.size());
    for (Eigen::Index j = 0; j < H.size(); ++j) af[j] = a[H.domain()[j]];
    const double sum0 = H.integrals(0, a).sum();
    EXPECT_NEAR(sum0, c.dot(af), 1e-13 * area2);
    EXPECT_LT(sum0, area2 - 0.99 * a[orphan]) << "the orphan (and its descendants) lose coverage";
    EXPECT_EQ(
        c[H.domain().size() > 0 ? std::find(H.domain().begin(), H.domain().end(), orphan) - H.domain().begin() : 0],
        0.0);
    EXPECT_LT(c.minCoeff(), 1e-15) << "the orphan's own value is 0";
    EXPECT_NEAR(H.integrals(1, a).sum(), area2, 1e-13 * area2) << "no orphans above level 1";
  }
}

TEST(HierarchicalGreens, ColumnCountFallsAboutFourTimesPerLevel) {
  const Model& m = model(3);
  const HierarchicalBasis H(m.mesh, m.support, HierarchicalFilter::linear);
  std::string counts;
  for (int l = 0; l <= 3; ++l) counts += fmt::format(" {}", H.count(l));
  for (int l = 1; l <= 3; ++l) {
    const double ratio = static_cast<double>(H.count(l)) / static_cast<double>(H.count(l - 1));
    EXPECT_GT(ratio, 3.0) << counts;
    EXPECT_LT(ratio, 4.6) << counts;
  }
  // The finest ratio is close to the asymptotic 4 (V_l ~ 4^l V_0).
  EXPECT_NEAR(static_cast<double>(H.count(3)) / static_cast<double>(H.count(2)), 4.0, 0.25) << counts;
  EXPECT_EQ(H.count(3), m.support.num_free());
}

TEST(HierarchicalGreens, RefusesBadLevelsAndShapes) {
  const Model& m = model(2);
  const HierarchicalBasis H(m.mesh, m.support, HierarchicalFilter::linear);
  EXPECT_THROW(H.refinement(2), Error);
  EXPECT_THROW(H.refinement(-1), Error);
  EXPECT_THROW(H.count(3), Error);
  EXPECT_THROW(H.coarsen(m.xi, 0), Error) << "level-2 columns given as level 1";
  EXPECT_THROW(H.coarsen(m.xi, 1, 0), Error) << "level-2 columns given as level 1";
  EXPECT_THROW(H.coarsen(m.xi, 2, 3), Error);
  EXPECT_THROW(H.integrals(0, Eigen::VectorXd::Ones(5)), Error);
  EXPECT_THROW(hierarchical_filter_from_string("cubic"), UsageError);
  Support bad = m.support;
  bad.fixed.pop_back();
  EXPECT_THROW(HierarchicalBasis(m.mesh, bad, HierarchicalFilter::linear), Error);
}
