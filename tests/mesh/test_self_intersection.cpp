// Self-intersection checks of meshes and of every level of a subdivision mesh (gf-subdivide).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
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

// CGAL's own PMP::self_intersections on a Surface_mesh (faces numbered in insertion order), sorted.
std::vector<std::pair<std::int64_t, std::int64_t>> pmp_pairs(const MatrixX3d& V, const MatrixX3i& F) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
  Mesh mesh;
  for (Eigen::Index i = 0; i < V.rows(); ++i) mesh.add_vertex({V(i, 0), V(i, 1), V(i, 2)});
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    mesh.add_face(Mesh::Vertex_index(static_cast<Mesh::size_type>(F(f, 0))),
                  Mesh::Vertex_index(static_cast<Mesh::size_type>(F(f, 1))),
                  Mesh::Vertex_index(static_cast<Mesh::size_type>(F(f, 2))));
  std::vector<std::pair<Mesh::Face_index, Mesh::Face_index>> found;
  CGAL::Polygon_mesh_processing::self_intersections(mesh, std::back_inserter(found));
  std::vector<std::pair<std::int64_t, std::int64_t>> pairs;
  for (const auto& [a, b] : found) pairs.emplace_back(std::min(a.idx(), b.idx()), std::max(a.idx(), b.idx()));
  std::sort(pairs.begin(), pairs.end());
  return pairs;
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

TEST(SelfIntersection, AnInputThatCrossesItselfIsReportedAtLevelZero) {
  const TriMesh input = test::l_block_with_sphere(0.02);  // the sphere pokes through the notch's faces
  ASSERT_EQ(check_closed_manifold(input, "L block").components, 2);
  for (int levels : {0, 2}) {
    // At L = 2, level 0 holds the input's connectivity at its subdivided positions: still crossing.
    const SelfIntersectionReport r = find_self_intersecting_level(loop_subdivide(input, levels));
    EXPECT_EQ(r.level, 0) << "L = " << levels;
    ASSERT_FALSE(r.pairs.empty());
    EXPECT_LT(r.pairs.front().first, 20) << "a face of the L block";
    EXPECT_GE(r.pairs.front().second, 20) << "crosses a face of the sphere";
  }
  try {
    check_no_self_intersections(loop_subdivide(input, 0), "crossing.obj", false);
    ADD_FAILURE() << "refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("crossing.obj: the input mesh (level 0) intersects itself"), std::string::npos)
        << e.what();
  }
}

TEST(SelfIntersection, OnlyTheLevelsAreCheckedNotTheBaseBeforeSubdivision) {
  // base_control (the input before subdivision) is stored but never solved on: a base whose
  // control mesh crosses itself is accepted when every level, at the file's positions, is clean.
  MultiresMesh mesh = loop_subdivide(make_torus(1.0, 0.4, 12, 8), 1);
  mesh.base_control.row(0) << -1.4, 0.0, 0.0;  // vertex 0 (at (1.4, 0, 0)) pulled across the hole
  ASSERT_FALSE(self_intersecting_face_pairs(mesh.base_control, mesh.faces.front(), 1).empty());
  EXPECT_EQ(find_self_intersecting_level(mesh).level, -1);
}

TEST(SelfIntersection, SubdivisionThatPullsFacesThroughEachOtherIsReportedAtTheFirstLevelItHappens) {
  const TriMesh input = test::l_block_with_sphere(0.2);
  EXPECT_TRUE(self_intersecting_face_pairs(input.V, input.F, 10).empty()) << "the input is clean";
  EXPECT_EQ(find_self_intersecting_level(loop_subdivide(input, 0)).level, -1);
  for (int levels : {1, 2}) {
    const MultiresMesh mesh = loop_subdivide(input, levels);
    const SelfIntersectionReport r = find_self_intersecting_level(mesh);
    EXPECT_EQ(r.level, 1) << "L = " << levels;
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

TEST(SelfIntersection, FindsExactlyThePairsCgalPolygonMeshProcessingFinds) {
  // The check runs PMP's box intersection and PMP's face-pair tests on face rows instead of a
  // Surface_mesh (for speed); on clean and crossing meshes it must report the same pairs.
  TriMesh noisy = make_icosphere(3);  // crumpled: many crossings, shared-edge folds, shared-vertex folds
  for (Eigen::Index i = 0; i < noisy.V.rows(); ++i)
    noisy.V.row(i) +=
        0.2 * Eigen::RowVector3d(std::sin(37.0 * static_cast<double>(i)), std::sin(53.0 * static_cast<double>(i)),
                                 std::sin(71.0 * static_cast<double>(i)));  // edges are about 0.15
  std::vector<std::pair<std::string, TriMesh>> cases = {
      {"crumpled sphere", noisy},
      {"two boxes", join(make_box(2, 2, 2), translated(make_box(2, 2, 2), {1.0, 1.0, 1.0}))},
      {"touching boxes", join(make_box(2, 2, 2), translated(make_box(2, 2, 2), {0.5, 0.0, 2.0}))},
      {"L block crossing", test::l_block_with_sphere(0.02)},
      {"torus", make_torus(1.0, 0.4, 12, 8)}};
  const MultiresMesh notch = loop_subdivide(test::l_block_with_sphere(0.2), 1);
  cases.push_back({"L block, level 1", notch.finest_mesh()});
  for (const auto& [name, m] : cases) {
    std::vector<std::pair<std::int64_t, std::int64_t>> ours;
    for (const FacePair& p : self_intersecting_face_pairs(m.V, m.F, 1000000)) ours.emplace_back(p.first, p.second);
    EXPECT_EQ(ours, pmp_pairs(m.V, m.F)) << name;
    if (name == "crumpled sphere") {
      EXPECT_GT(ours.size(), 100u) << "the comparison must see many crossings";
    }
  }
}
