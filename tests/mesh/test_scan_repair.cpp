// Repairs of a scan under --fit (scan_repair.h): what is repaired, what is refused, and that a
// repaired scan is fitted while the same file stays refused without --fit.
#include <gtest/gtest.h>

#include <string>

#include "gf/core/error.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/fit_subdivision.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/scan_repair.h"
#include "test_support.h"

using namespace gf;

namespace {

PolygonSoup to_soup(const TriMesh& mesh) {
  PolygonSoup soup;
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) soup.points.push_back({mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2)});
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    soup.polygons.push_back({static_cast<std::size_t>(mesh.F(f, 0)), static_cast<std::size_t>(mesh.F(f, 1)),
                             static_cast<std::size_t>(mesh.F(f, 2))});
  return soup;
}

// The shipped torus (examples/torus.obj, 96 vertices, genus 1), as a clean closed mesh.
TriMesh shipped_torus() {
  return make_closed_manifold(read_polygon_soup(test::source_path("examples/torus.obj")), "torus.obj");
}

// The torus with two zero-area triangles, as a scanner leaves them: the edge (a, b) shared by the
// faces (a, b, c) and (b, a, d) gets a second vertex m at a's position, and the two faces become
// four, (m, b, c), (a, m, c), (b, m, d), (m, a, d). The mesh stays a closed, oriented 2-manifold;
// (a, m, c) and (m, a, d) have zero area.
// With `offset` > 0, m lies that fraction of the way from a to b instead: two needles.
PolygonSoup torus_with_two_zero_area_triangles(double offset = 0) {
  const TriMesh torus = shipped_torus();
  PolygonSoup soup = to_soup(torus);
  const std::size_t a = soup.polygons[0][0], b = soup.polygons[0][1], c = soup.polygons[0][2];
  std::size_t other = 0, d = 0;
  for (std::size_t f = 1; f < soup.polygons.size(); ++f)
    for (int k = 0; k < 3; ++k)
      if (soup.polygons[f][k] == b && soup.polygons[f][(k + 1) % 3] == a) {
        other = f;
        d = soup.polygons[f][(k + 2) % 3];
      }
  EXPECT_NE(other, 0u);
  const std::size_t m = soup.points.size();
  soup.points.push_back(soup.points[a]);
  for (int k = 0; k < 3; ++k) soup.points[m][k] += offset * (soup.points[b][k] - soup.points[a][k]);
  soup.polygons[0] = {m, b, c};
  soup.polygons[other] = {b, m, d};
  soup.polygons.push_back({a, m, c});
  soup.polygons.push_back({m, a, d});
  return soup;
}

}  // namespace

TEST(ScanRepair, ACleanScanIsUsedAsRead) {
  ScanRepair repair;
  MeshTopology topology;
  const TriMesh torus = shipped_torus();
  const TriMesh repaired = repair_scan(to_soup(torus), "torus.obj", &topology, &repair);
  EXPECT_FALSE(repair.any());
  EXPECT_EQ(repair.describe(), "");
  EXPECT_EQ(repaired.V, torus.V);
  EXPECT_EQ(repaired.F, torus.F);
  EXPECT_EQ(topology.total_genus(), 1);
}

TEST(ScanRepair, TwoZeroAreaTrianglesAreRefusedWithoutFitAndRepairedForIt) {
  const PolygonSoup soup = torus_with_two_zero_area_triangles();
  // Strict (not a fit): refused, naming the file and a zero-area face.
  try {
    make_closed_manifold(soup, "hand.obj");
    ADD_FAILURE() << "a mesh with zero-area faces was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("hand.obj: face"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("zero area"), std::string::npos) << e.what();
  }
  // For a fit: the duplicate point is merged, the two faces that then repeat a vertex removed, and
  // the torus is back, vertex for vertex.
  ScanRepair repair;
  MeshTopology topology;
  const TriMesh repaired = repair_scan(soup, "hand.obj", &topology, &repair);
  EXPECT_EQ(repair.merged_points, 1);
  EXPECT_EQ(repair.removed_faces, 2);
  EXPECT_EQ(repair.describe(),
            "merged 1 point at the same position, removed 2 faces repeating a vertex or duplicating another");
  const TriMesh torus = shipped_torus();
  EXPECT_EQ(repaired.num_vertices(), torus.num_vertices());
  EXPECT_EQ(repaired.num_faces(), torus.num_faces());
  EXPECT_EQ(topology.total_genus(), 1);
  EXPECT_NEAR(signed_volume(repaired), signed_volume(torus), 1e-12 * std::abs(signed_volume(torus)));

  // And the fit of the repaired scan keeps every vertex on it (distances relative to the diagonal).
  FitOptions options;
  options.base_vertices = 40;
  options.levels = 2;
  const FitResult fit = fit_subdivision_mesh(repaired, "hand.obj", options);
  EXPECT_EQ(fit.report.flipped_triangles, 0);
  EXPECT_EQ(fit.report.vertices_held_back, 0);
  EXPECT_LT(fit.report.max_vertex_distance, 1e-3);
  EXPECT_EQ(fit.topology.total_genus(), 1);
}

TEST(ScanRepair, AnOpenScanIsRefusedWithTheReason) {
  PolygonSoup soup = to_soup(shipped_torus());
  soup.polygons.pop_back();  // a hole of three border edges
  try {
    repair_scan(soup, "open.obj");
    ADD_FAILURE() << "an open scan was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              "open.obj: the scan is open after repair (3 border edges): a fit needs a closed scan (fill its holes in "
              "a mesh editor)");
  }
}

TEST(ScanRepair, ANonManifoldEdgeIsRefusedWithTheReason) {
  PolygonSoup soup = to_soup(shipped_torus());
  const auto first = soup.polygons[0];
  // A third face on the edge (first[0], first[1]), to a far vertex.
  soup.polygons.push_back({first[1], first[0], soup.polygons[40][2]});
  try {
    repair_scan(soup, "fin.obj");
    ADD_FAILURE() << "a non-manifold scan was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("fin.obj: after repair, edge"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("is shared by 3 faces"), std::string::npos) << e.what();
  }
}

TEST(ScanRepair, BadValuesAreRefused) {
  PolygonSoup soup = to_soup(shipped_torus());
  soup.points[5][1] = std::nan("");
  EXPECT_THROW(repair_scan(soup, "nan.obj"), Error);
  soup = to_soup(shipped_torus());
  soup.polygons[3].push_back(7);
  EXPECT_THROW(repair_scan(soup, "quad.obj"), Error);
}

TEST(ScanRepair, NeedlesAreCollapsed) {
  // m at 1e-5 of the edge from a: the two triangles at a are needles (longest / shortest edge about
  // 1e5, above the default 1e3), with an area the strict reader accepts.
  const PolygonSoup soup = torus_with_two_zero_area_triangles(1e-5);
  EXPECT_NO_THROW(make_closed_manifold(soup, "needles.obj"));
  ScanRepair repair;
  const TriMesh repaired = repair_scan(soup, "needles.obj", nullptr, &repair);
  EXPECT_EQ(repair.needle_faces, 2);
  EXPECT_EQ(repair.merged_points, 0);
  const TriMesh torus = shipped_torus();
  EXPECT_EQ(repaired.num_vertices(), torus.num_vertices());
  EXPECT_EQ(repaired.num_faces(), torus.num_faces());
  // The collapse moves one vertex by at most the needle's short edge.
  EXPECT_NEAR(signed_volume(repaired), signed_volume(torus), 1e-4 * std::abs(signed_volume(torus)));
}
