#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/subdivision_method_3.h>

#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"

using namespace gf;

namespace {
struct Case {
  const char* name;
  TriMesh (*make)();
  int genus;
};
TriMesh ico() { return make_icosahedron(); }
TriMesh torus() { return make_torus(2.0, 0.7, 12, 8); }
TriMesh dtorus() { return make_double_torus(); }
TriMesh box() { return make_box(1, 2, 3); }
const Case cases[] = {{"icosahedron", ico, 0}, {"box", box, 0}, {"torus", torus, 1}, {"double torus", dtorus, 2}};
}  // namespace

TEST(LoopSubdivide, CountsFollowTheGenusFormula) {
  for (const Case& c : cases) {
    PolygonSoup soup;
    const TriMesh m0 = c.make();
    MeshTopology topo;
    const TriMesh base = [&] {
      for (Eigen::Index i = 0; i < m0.V.rows(); ++i) soup.points.push_back({m0.V(i, 0), m0.V(i, 1), m0.V(i, 2)});
      for (Eigen::Index f = 0; f < m0.F.rows(); ++f)
        soup.polygons.push_back({std::size_t(m0.F(f, 0)), std::size_t(m0.F(f, 1)), std::size_t(m0.F(f, 2))});
      return make_closed_manifold(soup, c.name, &topo);
    }();
    ASSERT_EQ(topo.components, 1) << c.name;
    EXPECT_EQ(topo.genus[0], c.genus) << c.name;
    const int chi = 2 - 2 * c.genus;
    const MultiresMesh mm = loop_subdivide(base, 3);
    for (int l = 0; l <= 3; ++l) {
      EXPECT_EQ(mm.level_count[l], expected_vertices(base.num_vertices(), chi, l)) << c.name << " level " << l;
      EXPECT_EQ(mm.faces[l].rows(), expected_faces(base.num_faces(), l)) << c.name << " level " << l;
      // Every level is itself a closed manifold of the same genus.
      const MeshTopology t = check_closed_manifold(mm.level_mesh(l), c.name);
      EXPECT_EQ(t.genus[0], c.genus) << c.name << " level " << l;
      EXPECT_EQ(t.euler_characteristic, chi);
    }
    EXPECT_GT(signed_volume(mm.finest_mesh()), 0) << c.name << ": orientation kept";
  }
}

TEST(LoopSubdivide, IcosahedronCountsMatchThePaper) {
  const MultiresMesh mm = loop_subdivide(make_icosahedron(), 5);
  const std::vector<std::int64_t> expected{12, 42, 162, 642, 2562, 10242};
  EXPECT_EQ(mm.level_count, expected);
}

TEST(LoopSubdivide, VertexOrderAndStencilsAreConsistent) {
  const MultiresMesh mm = loop_subdivide(make_torus(2.0, 0.7, 10, 6), 3);
  for (std::int64_t v = mm.num_base_vertices(); v < mm.num_vertices(); ++v) {
    const int l = mm.level_of(v);
    const std::int64_t coarse = mm.level_count[l - 1];
    const OddStencil& s = mm.stencil(v);
    for (int x : {s.a, s.b, s.c, s.d, s.e, s.f, s.g, s.h}) {
      ASSERT_GE(x, 0);
      ASSERT_LT(x, coarse) << "stencil of " << v << " must be on level " << l - 1;
    }
    EXPECT_TRUE(s.has_butterfly());
    // a-b must be an edge of level l-1, with c and d opposite it.
    const MatrixX3i& F = mm.faces[l - 1];
    int found = 0;
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      for (int k = 0; k < 3; ++k) {
        const int p = F(f, k), q = F(f, (k + 1) % 3), r = F(f, (k + 2) % 3);
        if ((p == s.a && q == s.b) || (p == s.b && q == s.a)) {
          EXPECT_TRUE(r == s.c || r == s.d);
          ++found;
        }
      }
    EXPECT_EQ(found, 2);
  }
}

TEST(LoopSubdivide, NodalAreasSumToTheSurfaceArea) {
  const MultiresMesh mm = loop_subdivide(make_icosahedron(), 3);
  const TriMesh fine = mm.finest_mesh();
  double area = 0;
  for (int f = 0; f < fine.num_faces(); ++f) {
    const Eigen::Vector3d a = fine.V.row(fine.F(f, 0)), b = fine.V.row(fine.F(f, 1)), c = fine.V.row(fine.F(f, 2));
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  EXPECT_NEAR(mm.nodal_areas(3).sum(), area, 1e-12 * area);
  // Coarser levels use the finest positions of their vertices: a coarser polyhedron, less area.
  for (int l = 0; l < 3; ++l) EXPECT_LT(mm.nodal_areas(l).sum(), mm.nodal_areas(l + 1).sum());
}

TEST(LoopSubdivide, WarrenWeightsDifferFromLoopsOnlyAtEvenVertices) {
  const TriMesh base = make_icosahedron();
  const MultiresMesh a = loop_subdivide(base, 1, LoopWeights::loop);
  const MultiresMesh b = loop_subdivide(base, 1, LoopWeights::warren);
  // Odd vertices: same rule; even vertices of valence 5: different beta.
  EXPECT_LT((a.V.bottomRows(30) - b.V.bottomRows(30)).norm(), 1e-15);
  EXPECT_GT((a.V.topRows(12) - b.V.topRows(12)).norm(), 1e-3);
}

// Loop's original rule must reproduce CGAL's Loop_subdivision (docs/algorithms.md §1).
TEST(LoopSubdivide, MatchesCgalLoopSubdivision) {
  using K = CGAL::Simple_cartesian<double>;
  using SM = CGAL::Surface_mesh<K::Point_3>;
  for (const Case& c : cases) {
    const TriMesh base = c.make();
    SM sm;
    std::vector<SM::Vertex_index> vi;
    for (Eigen::Index i = 0; i < base.V.rows(); ++i)
      vi.push_back(sm.add_vertex(K::Point_3(base.V(i, 0), base.V(i, 1), base.V(i, 2))));
    for (Eigen::Index f = 0; f < base.F.rows(); ++f) sm.add_face(vi[base.F(f, 0)], vi[base.F(f, 1)], vi[base.F(f, 2)]);
    const int L = 3;
    CGAL::Subdivision_method_3::Loop_subdivision(sm, CGAL::parameters::number_of_iterations(L));
    const MultiresMesh mm = loop_subdivide(base, L, LoopWeights::loop);
    ASSERT_EQ(static_cast<std::int64_t>(sm.number_of_vertices()), mm.num_vertices()) << c.name;
    // CGAL numbers vertices differently: match by sorting both point sets lexicographically.
    std::vector<std::array<double, 3>> ours, theirs;
    for (Eigen::Index i = 0; i < mm.V.rows(); ++i) ours.push_back({mm.V(i, 0), mm.V(i, 1), mm.V(i, 2)});
    for (auto v : sm.vertices()) theirs.push_back({sm.point(v).x(), sm.point(v).y(), sm.point(v).z()});
    // Round to 1e-7 of the size for the sort key so round-off does not reorder the pairs.
    const double scale = (mm.V.colwise().maxCoeff() - mm.V.colwise().minCoeff()).norm();
    auto key = [&](const std::array<double, 3>& p) {
      return std::array<long long, 3>{std::llround(p[0] / scale * 1e7), std::llround(p[1] / scale * 1e7),
                                      std::llround(p[2] / scale * 1e7)};
    };
    auto less = [&](const auto& x, const auto& y) { return key(x) < key(y); };
    std::sort(ours.begin(), ours.end(), less);
    std::sort(theirs.begin(), theirs.end(), less);
    double worst = 0;
    for (std::size_t i = 0; i < ours.size(); ++i)
      for (int d = 0; d < 3; ++d) worst = std::max(worst, std::abs(ours[i][d] - theirs[i][d]) / scale);
    EXPECT_LT(worst, 1e-9) << c.name << ": max relative difference to CGAL";
  }
}
