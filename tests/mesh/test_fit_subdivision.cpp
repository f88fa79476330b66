#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <ostream>
#include <string>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include "gf/core/error.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/fit_subdivision.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/shapes.h"
#include "test_support.h"

using namespace gf;

namespace {

// A stand-in for a scan: a procedural surface refined flat (so its triangles are small and do not
// line up with any subdivision connectivity) and displaced by a smooth deterministic bump field,
// so that the fit has something to follow that the base mesh does not already contain.
TriMesh bumpy(TriMesh mesh, int refinements, double amplitude) {
  for (int i = 0; i < refinements; ++i) mesh = refine_flat(mesh);
  const Eigen::RowVector3d centre = mesh.V.colwise().mean();
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    const Eigen::RowVector3d p = mesh.V.row(i);
    const double bump = amplitude * std::sin(3 * p.x()) * std::cos(2 * p.y()) * std::cos(2.5 * p.z());
    const Eigen::RowVector3d out = (p - centre).normalized();
    mesh.V.row(i) += bump * out;
  }
  return mesh;
}

TriMesh bumpy_sphere() { return bumpy(make_icosphere(3), 2, 0.05); }            // 10242 vertices
TriMesh bumpy_torus() { return bumpy(make_torus(2.0, 0.7, 64, 24), 1, 0.04); }  // 6144 vertices

bool self_intersects(const MatrixX3d& V, const MatrixX3i& F) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  CGAL::Surface_mesh<Kernel::Point_3> mesh;
  std::vector<CGAL::Surface_mesh<Kernel::Point_3>::Vertex_index> vertex;
  for (Eigen::Index i = 0; i < V.rows(); ++i) vertex.push_back(mesh.add_vertex({V(i, 0), V(i, 1), V(i, 2)}));
  for (Eigen::Index f = 0; f < F.rows(); ++f) mesh.add_face(vertex[F(f, 0)], vertex[F(f, 1)], vertex[F(f, 2)]);
  return CGAL::Polygon_mesh_processing::does_self_intersect(mesh);
}

TriMesh load_scan(const std::string& path) { return make_closed_manifold(read_polygon_soup(path), path); }

// Checks every promise of fit_subdivision_mesh that does not depend on the scan's shape.
void expect_valid_fit(const FitResult& fit, const TriMesh& scan, const FitOptions& options, int genus,
                      const std::string& what) {
  SCOPED_TRACE(what);
  const MultiresMesh& mm = fit.mesh;
  const FitReport& r = fit.report;
  const int chi = 2 - 2 * genus;
  // Counts follow V_l = 4^l (V_0 - chi) + chi, F_l = 4^l F_0 at every level.
  ASSERT_EQ(mm.levels, options.levels);
  ASSERT_EQ(static_cast<int>(mm.faces.size()), options.levels + 1);
  EXPECT_EQ(mm.num_base_vertices(), r.base_vertices);
  EXPECT_EQ(mm.faces[0].rows(), r.base_faces);
  EXPECT_EQ(mm.base_control.rows(), mm.num_base_vertices());
  for (int l = 0; l <= options.levels; ++l) {
    EXPECT_EQ(mm.level_count[l], expected_vertices(r.base_vertices, chi, l)) << "level " << l;
    EXPECT_EQ(mm.faces[l].rows(), expected_faces(r.base_faces, l)) << "level " << l;
    const MeshTopology t = check_closed_manifold(mm.level_mesh(l), what);
    EXPECT_EQ(t.total_genus(), genus) << "level " << l;
  }
  EXPECT_EQ(mm.num_vertices(), mm.level_count.back());
  EXPECT_EQ(fit.topology.total_genus(), genus);
  EXPECT_GT(signed_volume(mm.finest_mesh()), 0);
  EXPECT_EQ(r.scan_vertices, scan.num_vertices());
  EXPECT_EQ(r.scan_faces, scan.num_faces());
  EXPECT_EQ(r.flipped_triangles, 0);

  // No flip against the smooth surface, recomputed independently from the base control mesh.
  TriMesh base;
  base.V = mm.base_control;
  base.F = mm.faces[0];
  const MultiresMesh smooth = loop_subdivide(base, options.levels, options.weights);
  const MatrixX3i& F = mm.faces.back();
  ASSERT_EQ(smooth.faces.back(), F);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    auto normal = [&](const MatrixX3d& V) {
      const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
      return Eigen::Vector3d((b - a).cross(c - a));
    };
    ASSERT_GT(normal(mm.V).dot(normal(smooth.V)), 0) << "face " << f << " is flipped";
  }
  // Nor does the fit cross itself where the smooth surface does not.
  if (!self_intersects(smooth.V, F)) {
    EXPECT_FALSE(self_intersects(mm.V, F));
  }
  EXPECT_GE(r.vertices_held_back, 0);
  EXPECT_LE(r.vertices_held_back, mm.num_vertices());
  EXPECT_GT(r.min_angle_degrees, 0);
  EXPECT_GT(r.worst_radius_ratio, 0);
  EXPECT_LE(r.mean_vertex_distance, r.max_vertex_distance);
  EXPECT_LE(r.mean_scan_distance, r.max_scan_distance);
  // Only held-back vertices may be off the scan, so the mean vertex distance is at most their share
  // of the maximum.
  EXPECT_LE(r.mean_vertex_distance,
            r.max_vertex_distance * static_cast<double>(r.vertices_held_back) / static_cast<double>(mm.num_vertices()) +
                1e-12);
}

void print(const FitReport& r, int levels) {
  std::printf(
      "[ fit      ] %s: base %lld, L %d: vertex->scan max %.2e mean %.2e, scan->fit max %.2e mean %.2e "
      "(of the bbox diagonal), min angle %.2f deg, radius ratio %.3f, relaxed %lld, held back %lld\n",
      r.scan_name.c_str(), static_cast<long long>(r.base_vertices), levels, r.max_vertex_distance,
      r.mean_vertex_distance, r.max_scan_distance, r.mean_scan_distance, r.min_angle_degrees, r.worst_radius_ratio,
      static_cast<long long>(r.vertices_relaxed), static_cast<long long>(r.vertices_held_back));
}

}  // namespace

TEST(FitSubdivision, FewestClosedMeshVertices) {
  EXPECT_EQ(fewest_closed_mesh_vertices(0), 4);   // tetrahedron
  EXPECT_EQ(fewest_closed_mesh_vertices(1), 7);   // Csaszar torus
  EXPECT_EQ(fewest_closed_mesh_vertices(2), 10);  // the exception
  EXPECT_EQ(fewest_closed_mesh_vertices(3), 10);
  EXPECT_EQ(fewest_closed_mesh_vertices(6), 12);
}

// Tolerances for the smooth procedural scans. The fitted vertices lie on the scan, so
// scan -> fitted distances are chord errors: about h^2 kappa / 8 for fine edges of length h on a
// surface of curvature kappa. The bumpy sphere fit has 770 vertices: mean edge h ~ 0.14, longest
// about 0.2; the bumps (amplitude 0.05, wave numbers 3, 2, 2.5) add about 0.05 (9 + 4 + 6) ~ 1 to
// the sphere's curvature 1, so kappa <= 2: at most 0.2^2 2 / 8 = 0.01, 2.9e-3 of the diagonal
// (3.46); on average about a third of 0.14^2 1.5 / 8, 1e-3 of it.
TEST(FitSubdivision, BumpySphere) {
  const TriMesh scan = bumpy_sphere();
  FitOptions options;
  options.base_vertices = 50;
  options.levels = 2;
  const FitResult fit = fit_subdivision_mesh(scan, "bumpy sphere", options);
  expect_valid_fit(fit, scan, options, 0, "bumpy sphere");
  print(fit.report, options.levels);
  EXPECT_EQ(fit.report.base_vertices, 50);  // simplification reaches the asked size exactly
  EXPECT_EQ(fit.mesh.num_vertices(), 16 * 48 + 2);
  EXPECT_LT(fit.report.max_scan_distance, 3e-3);    // measured 2.4e-3
  EXPECT_LT(fit.report.mean_scan_distance, 1e-3);   // measured 7.3e-4
  EXPECT_LT(fit.report.max_vertex_distance, 1e-3);  // where held back, still near the scan
  EXPECT_GT(fit.report.min_angle_degrees, 10.0);    // a smooth scan gives a well-shaped fit
}

// Genus 1, and a finer level: 16 x 60 = 960 vertices over the torus (area 4 pi^2 R r = 55):
// h ~ 0.36, kappa up to 1 / 0.7 plus the bumps: h^2 kappa / 8 ~ 0.03, 5e-3 of the diagonal (5.6).
// (Measured: max 2.7e-3, mean 7.1e-4.)
TEST(FitSubdivision, BumpyTorusKeepsItsGenus) {
  const TriMesh scan = bumpy_torus();
  FitOptions options;
  options.base_vertices = 60;
  options.levels = 2;
  const FitResult fit = fit_subdivision_mesh(scan, "bumpy torus", options);
  expect_valid_fit(fit, scan, options, 1, "bumpy torus");
  print(fit.report, options.levels);
  EXPECT_EQ(fit.mesh.num_vertices(), 16 * 60);
  EXPECT_LT(fit.report.max_scan_distance, 6e-3);
  EXPECT_LT(fit.report.mean_scan_distance, 2e-3);
  EXPECT_LT(fit.report.max_vertex_distance, 2e-3);
}

// Sharp edges and corners: the smooth subdivision surface of a coarse base rounds them off, and
// projecting onto them is where triangles flip. The guard must still leave none.
TEST(FitSubdivision, BoxCornersLeaveNoFlippedTriangle) {
  TriMesh scan = make_box(1.0, 2.0, 3.0);
  for (int i = 0; i < 4; ++i) scan = refine_flat(scan);
  FitOptions options;
  options.base_vertices = 20;
  options.levels = 3;
  const FitResult fit = fit_subdivision_mesh(scan, "box", options);
  expect_valid_fit(fit, scan, options, 0, "box");
  print(fit.report, options.levels);
  // 20 base vertices cannot hold the eight corners sharp; the fine mesh still follows the faces.
  EXPECT_LT(fit.report.mean_scan_distance, 5e-3);
}

TEST(FitSubdivision, IsDeterministic) {
  const TriMesh scan = bumpy_torus();
  FitOptions options;
  options.base_vertices = 40;
  options.levels = 2;
  const FitResult a = fit_subdivision_mesh(scan, "torus", options);
  const FitResult b = fit_subdivision_mesh(scan, "torus", options);
  EXPECT_EQ(a.mesh.base_control, b.mesh.base_control);
  EXPECT_EQ(a.mesh.faces, b.mesh.faces);
  EXPECT_EQ(a.mesh.V, b.mesh.V);  // bit for bit
  EXPECT_EQ(a.report.vertices_held_back, b.report.vertices_held_back);
  EXPECT_EQ(a.report.max_scan_distance, b.report.max_scan_distance);
}

TEST(FitSubdivision, WarrenWeightsAreHonoured) {
  const TriMesh scan = bumpy_sphere();
  FitOptions options;
  options.base_vertices = 30;
  options.levels = 1;
  options.weights = LoopWeights::warren;
  const FitResult fit = fit_subdivision_mesh(scan, "sphere", options);
  EXPECT_EQ(fit.mesh.weights, LoopWeights::warren);
  expect_valid_fit(fit, scan, options, 0, "sphere, Warren weights");
}

TEST(FitSubdivision, LevelZeroProjectsTheBaseMesh) {
  const TriMesh scan = bumpy_sphere();
  FitOptions options;
  options.base_vertices = 100;
  options.levels = 0;
  const FitResult fit = fit_subdivision_mesh(scan, "sphere", options);
  expect_valid_fit(fit, scan, options, 0, "sphere, L = 0");
  EXPECT_EQ(fit.mesh.num_vertices(), 100);
}

TEST(FitSubdivision, RefusesImpossibleOptions) {
  const TriMesh sphere = bumpy(make_icosphere(2), 0, 0.0);  // 162 vertices
  const TriMesh torus = make_torus(2.0, 0.7, 12, 8);        // 96 vertices
  auto message = [](const TriMesh& scan, std::int64_t base, int levels) -> std::string {
    FitOptions options;
    options.base_vertices = base;
    options.levels = levels;
    try {
      fit_subdivision_mesh(scan, "scan.obj", options);
    } catch (const UsageError& e) {
      return e.what();
    }
    return "(no UsageError)";
  };
  EXPECT_EQ(message(sphere, 3, 2),
            "scan.obj: --base-vertices 3 is too few: a closed triangle mesh of genus 0 needs at least 4");
  EXPECT_EQ(message(torus, 6, 2),
            "scan.obj: --base-vertices 6 is too few: a closed triangle mesh of genus 1 needs at least 7");
  EXPECT_EQ(message(sphere, 163, 2),
            "scan.obj: --base-vertices 163 is more than the scan's 162 vertices (fitting simplifies the scan, it "
            "does not refine it)");
  EXPECT_EQ(message(sphere, 50, -1), "--levels: -1 is outside 0..10");
  EXPECT_EQ(message(sphere, 50, 11), "--levels: 11 is outside 0..10");
  // The smallest possible base is fine: the tetrahedron, and Csaszar's 7-vertex torus.
  FitOptions options;
  options.base_vertices = 4;
  options.levels = 1;
  EXPECT_NO_THROW(fit_subdivision_mesh(sphere, "sphere", options));
}

TEST(FitSubdivision, RefusesAnOpenScan) {
  TriMesh scan = make_icosphere(1);
  scan.F.conservativeResize(scan.F.rows() - 1, 3);  // a hole
  FitOptions options;
  options.base_vertices = 12;
  EXPECT_THROW(fit_subdivision_mesh(scan, "open.obj", options), Error);
}

// ---- The shared scans (skipped when ../shared/models is absent) ---------------------------------

// One row per fit of a shared scan: the options, the topology, and the bounds asserted on the fit
// report (distances relative to the bounding-box diagonal, docs/algorithms.md §1).
struct SharedScanFit {
  const char* name;  // the test's name
  const char* file;  // in ../shared/models
  int base_vertices, levels, genus;
  std::int64_t vertices;  // expected at the finest level
  double max_scan_distance, mean_scan_distance, mean_vertex_distance;
  double max_vertex_distance;  // every fitted vertex on the scan (issue 20: within 0.1%)
};

// - Bunny, 12-vertex base: the paper's Rabbit 2 and 3 (162 and 642 vertices). A 12-vertex base
//   cannot hold the ears, so the worst scan point (an ear tip) stays far: about a quarter of the
//   diagonal; the mean says the body is followed (measured 2.1e-2 and 1.4e-2).
// - Bunny, 200-vertex base: follows the scan closely, ears included (measured max 6.2e-3, mean
//   2.7e-4).
// - Dragon, 155-vertex base: the paper's Dragon 3, genus 1, 9920 vertices (measured mean 2.0e-3,
//   max 5.6e-2: the claws and horns are finer than 155 base vertices).
// - Bunny, 150-vertex base (issue 20): the projection folds at the ears; before the control-point
//   fit and the relaxation, 93 vertices were held back, up to 2.5% of the diagonal off the scan.
//   Now every vertex is on it (measured 2.0e-16) and the scan is within the 2% (measured
//   1.39e-2, an ear tip; mean 3.3e-4).
const SharedScanFit shared_scan_fits[] = {
    {"BunnyLikeThePaperL2", "bunny_closed.obj", 12, 2, 0, 162, 0.3, 3e-2, 1e-3, 1e-3},
    {"BunnyLikeThePaperL3", "bunny_closed.obj", 12, 3, 0, 642, 0.3, 3e-2, 1e-3, 1e-3},
    {"BunnyWithALargerBase", "bunny_closed.obj", 200, 3, 0, 64 * 198 + 2, 1e-2, 5e-4, 1e-4, 1e-3},
    {"BunnyAt150BaseVerticesStaysOnTheScan", "bunny_closed.obj", 150, 3, 0, 64 * 148 + 2, 2e-2, 5e-4, 1e-4, 1e-3},
    {"DragonLikeThePaper", "dragon_100k.obj", 155, 3, 1, 9920, 0.1, 4e-3, 1e-3, 1e-3},
};

// For gtest's listing: a case by its name, not its bytes.
void PrintTo(const SharedScanFit& c, std::ostream* out) { *out << c.name; }

class FitSubdivisionSharedModels : public ::testing::TestWithParam<SharedScanFit> {};

TEST_P(FitSubdivisionSharedModels, FitsWithinItsBounds) {
  const SharedScanFit& c = GetParam();
  const auto path = test::shared_model(c.file);
  if (!path) GTEST_SKIP() << "../shared/models/" << c.file << " is absent";
  const TriMesh scan = load_scan(*path);
  FitOptions options;
  options.base_vertices = c.base_vertices;
  options.levels = c.levels;
  const FitResult fit = fit_subdivision_mesh(scan, c.file, options);
  expect_valid_fit(fit, scan, options, c.genus, c.name);
  print(fit.report, c.levels);
  EXPECT_EQ(fit.mesh.num_vertices(), c.vertices);
  EXPECT_LT(fit.report.max_scan_distance, c.max_scan_distance);
  EXPECT_LT(fit.report.mean_scan_distance, c.mean_scan_distance);
  EXPECT_LT(fit.report.mean_vertex_distance, c.mean_vertex_distance);
  EXPECT_LT(fit.report.max_vertex_distance, c.max_vertex_distance);
  EXPECT_EQ(fit.report.vertices_held_back, 0);
}

INSTANTIATE_TEST_SUITE_P(Scans, FitSubdivisionSharedModels, ::testing::ValuesIn(shared_scan_fits),
                         [](const ::testing::TestParamInfo<SharedScanFit>& fit) {
                           return std::string(fit.param.name);
                         });
