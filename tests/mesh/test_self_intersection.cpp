// Self-intersection checks of meshes and of every level of a subdivision mesh (gf-subdivide).
#include <gtest/gtest.h>

#include <set>
#include <string>
#include <utility>

#include "gf/core/error.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/self_intersection.h"
#include "gf/mesh/shapes.h"
#include "self_intersecting_shapes.h"

using namespace gf;

namespace {
// Two meshes as one (the second's vertex indices shifted).
TriMesh join(const TriMesh& a, const TriMesh& b) {
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, b.V;
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + a.num_vertices()).matrix();
  return m;
}

TriMesh translated(TriMesh m, const Eigen::RowVector3d& t) {
  m.V.rowwise() += t;
  return m;
}
}  // namespace

TEST(SelfIntersection, CleanClosedSurfacesHaveNoIntersectingPairsAtAnyLevel) {
  const std::pair<std::string, TriMesh> shapes[] = {{"icosahedron", make_icosahedron()},
                                                    {"torus", make_torus(1.0, 0.4, 12, 8)},
                                                    {"double torus", make_double_torus()}};
  for (const auto& [name, shape] : shapes) {
    EXPECT_TRUE(self_intersecting_face_pairs(shape.V, shape.F, 10).empty()) << name;
    for (int levels : {0, 1, 3}) {
      const MultiresMesh mesh = loop_subdivide(shape, levels);
      const SelfIntersectionReport r = find_self_intersecting_level(mesh);
      EXPECT_EQ(r.level, -1) << name << " at L = " << levels;
      EXPECT_TRUE(r.pairs.empty());
      EXPECT_NO_THROW(check_no_self_intersections(mesh, name, false));
    }
  }
}

TEST(SelfIntersection, InterpenetratingBoxesGivePairsWithOneFaceOfEachBox) {
  // Box B = box A shifted by half its size along every axis: its corner lies inside A, so three
  // faces of each box cross three of the other's; no face crosses a face of its own box.
  const TriMesh a = make_box(2, 2, 2);
  const TriMesh two = join(a, translated(a, {1.0, 1.0, 1.0}));
  ASSERT_EQ(check_closed_manifold(two, "two boxes").components, 2);
  const std::vector<FacePair> pairs = self_intersecting_face_pairs(two.V, two.F, 1000);
  ASSERT_FALSE(pairs.empty());
  std::set<std::pair<std::int64_t, std::int64_t>> distinct;
  for (const FacePair& p : pairs) {
    EXPECT_LT(p.first, 12) << "first face from box A";
    EXPECT_GE(p.second, 12) << "second face from box B";
    EXPECT_LT(p.second, 24);
    distinct.insert({p.first, p.second});
  }
  EXPECT_EQ(distinct.size(), pairs.size()) << "each pair once";
  EXPECT_TRUE(std::is_sorted(pairs.begin(), pairs.end(), [](const FacePair& x, const FacePair& y) {
    return std::pair(x.first, x.second) < std::pair(y.first, y.second);
  }));
  // The cap: the search stops at max_pairs.
  EXPECT_EQ(self_intersecting_face_pairs(two.V, two.F, 1).size(), 1u);
  EXPECT_THROW(self_intersecting_face_pairs(two.V, two.F, 0), Error);
}

TEST(SelfIntersection, TouchingWithoutSharingAVertexCounts) {
  // Box B stacked on box A, touching along the plane z = 1 without sharing vertices (shifted in
  // x by a quarter): exact predicates see the contact, a solid would be pinched there.
  const TriMesh a = make_box(2, 2, 2);
  const TriMesh two = join(a, translated(a, {0.5, 0.0, 2.0}));
  EXPECT_FALSE(self_intersecting_face_pairs(two.V, two.F, 1000).empty());
  const TriMesh apart = join(a, translated(a, {0.5, 0.0, 2.0 + 1e-9}));
  EXPECT_TRUE(self_intersecting_face_pairs(apart.V, apart.F, 1000).empty()) << "a 1e-9 gap is a gap";
}

TEST(SelfIntersection, AnInputThatCrossesItselfIsReportedAtLevelZeroBeforeSubdivision) {
  const TriMesh input = test::l_block_with_sphere(0.02);  // the sphere pokes through the notch's faces
  ASSERT_EQ(check_closed_manifold(input, "L block").components, 2);
  for (int levels : {0, 2}) {
    const SelfIntersectionReport r = find_self_intersecting_level(loop_subdivide(input, levels));
    EXPECT_EQ(r.level, 0) << "L = " << levels;
    EXPECT_TRUE(r.control_mesh) << "the input itself, at its own positions";
    ASSERT_FALSE(r.pairs.empty());
    EXPECT_LT(r.pairs.front().first, 20) << "a face of the L block";
    EXPECT_GE(r.pairs.front().second, 20) << "crosses a face of the sphere";
  }
}

TEST(SelfIntersection, SubdivisionThatPullsFacesThroughEachOtherIsReportedAtTheFirstLevelItHappens) {
  const TriMesh input = test::l_block_with_sphere(0.2);
  EXPECT_TRUE(self_intersecting_face_pairs(input.V, input.F, 10).empty()) << "the input is clean";
  EXPECT_EQ(find_self_intersecting_level(loop_subdivide(input, 0)).level, -1);
  for (int levels : {1, 2}) {
    const MultiresMesh mesh = loop_subdivide(input, levels);
    const SelfIntersectionReport r = find_self_intersecting_level(mesh);
    EXPECT_EQ(r.level, 1) << "L = " << levels;
    EXPECT_FALSE(r.control_mesh);
    ASSERT_FALSE(r.pairs.empty());
    try {
      check_no_self_intersections(mesh, "lblock.obj", false);
      ADD_FAILURE() << "a self-intersecting level must be refused";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("lblock.obj"), std::string::npos) << m;
      EXPECT_NE(m.find("level 1"), std::string::npos) << m;
      EXPECT_NE(m.find(std::to_string(r.pairs.size()) + " pair"), std::string::npos) << m;
      EXPECT_NE(m.find("face " + std::to_string(r.pairs.front().first + 1) + " "), std::string::npos) << m;
      EXPECT_NE(m.find("fewer --levels"), std::string::npos) << m;
    }
  }
}
