#include "gf/mesh/scan_repair.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <utility>
#include <vector>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_degeneracies.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/shape_predicates.h>
#include <CGAL/Polygon_mesh_processing/stitch_borders.h>
#include <CGAL/Surface_mesh.h>
#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/core/log.h"

namespace gf {
namespace {

namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;  // exact collinearity tests
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using Polygons = std::vector<std::vector<std::size_t>>;

constexpr std::size_t index_base = 1;  // vertex and face numbers in messages, as in OBJ files

// Edges used by more than two faces cannot be repaired (which faces belong together is a guess).
void refuse_non_manifold_edges(const Polygons& polygons, const std::string& name) {
  std::map<std::pair<std::size_t, std::size_t>, int> uses;
  for (const auto& p : polygons)
    for (std::size_t k = 0; k < 3; ++k) {
      const std::size_t a = p[k], b = p[(k + 1) % 3];
      ++uses[{std::min(a, b), std::max(a, b)}];
    }
  for (const auto& [edge, count] : uses)
    if (count > 2)
      throw Error(fmt::format(
          "{}: after repair, edge ({}, {}) is shared by {} faces: a non-manifold scan cannot be repaired for a fit",
          name, edge.first + index_base, edge.second + index_base, count));
}

double longest_over_shortest_edge(const SurfaceMesh& sm, SurfaceMesh::Face_index f) {
  double lo = std::numeric_limits<double>::infinity(), hi = 0;
  for (SurfaceMesh::Halfedge_index h : CGAL::halfedges_around_face(sm.halfedge(f), sm)) {
    const double l = std::sqrt(CGAL::squared_distance(sm.point(sm.source(h)), sm.point(sm.target(h))));
    lo = std::min(lo, l);
    hi = std::max(hi, l);
  }
  return lo > 0 ? hi / lo : std::numeric_limits<double>::infinity();
}

std::string plural(std::int64_t n, const char* one, const char* many) {
  return fmt::format("{} {}", n, n == 1 ? one : many);
}

}  // namespace

bool ScanRepair::any() const {
  return merged_points || removed_faces || unused_points || split_vertices || degenerate_faces || needle_faces ||
         stitched_edges;
}

std::string ScanRepair::describe() const {
  std::vector<std::string> parts;
  if (merged_points)
    parts.push_back(fmt::format("merged {} at the same position", plural(merged_points, "point", "points")));
  if (removed_faces)
    parts.push_back(
        fmt::format("removed {} repeating a vertex or duplicating another", plural(removed_faces, "face", "faces")));
  if (unused_points) parts.push_back(fmt::format("removed {}", plural(unused_points, "unused point", "unused points")));
  if (split_vertices)
    parts.push_back(fmt::format("split pinched vertices ({} added)", plural(split_vertices, "vertex", "vertices")));
  if (degenerate_faces)
    parts.push_back(fmt::format("removed {}", plural(degenerate_faces, "zero-area face", "zero-area faces")));
  if (needle_faces) parts.push_back(fmt::format("removed {}", plural(needle_faces, "needle face", "needle faces")));
  if (stitched_edges)
    parts.push_back(fmt::format("stitched {}", plural(stitched_edges, "border edge", "border edges")));
  std::string s;
  for (std::size_t i = 0; i < parts.size(); ++i) s += (i ? ", " : "") + parts[i];
  return s;
}

TriMesh repair_scan(const PolygonSoup& soup, const std::string& name, MeshTopology* topology, ScanRepair* repair,
                    const ScanRepairOptions& options) {
  ScanRepair done;
  if (soup.points.empty()) throw Error(fmt::format("{}: the mesh has no vertices", name));
  if (soup.polygons.empty()) throw Error(fmt::format("{}: the mesh has no faces", name));
  std::vector<Point> points;
  points.reserve(soup.points.size());
  for (std::size_t i = 0; i < soup.points.size(); ++i) {
    for (double x : soup.points[i])
      if (!std::isfinite(x))
        throw Error(fmt::format("{}: vertex {} has a non-finite coordinate ({})", name, i + index_base, x));
    points.emplace_back(soup.points[i][0], soup.points[i][1], soup.points[i][2]);
  }
  Polygons polygons = soup.polygons;
  for (std::size_t f = 0; f < polygons.size(); ++f) {
    if (polygons[f].size() != 3)
      throw Error(
          fmt::format("{}: face {} has {} vertices; only triangles are accepted (triangulate the mesh first, gf "
                      "does not triangulate polygons)",
                      name, f + index_base, polygons[f].size()));
    for (std::size_t v : polygons[f])
      if (v >= points.size())
        throw Error(fmt::format("{}: face {} refers to missing vertex {}", name, f + index_base, v + index_base));
  }

  // 1. The soup: duplicate points, repeated-index and duplicate faces, unused points.
  {
    std::vector<Point> positions = points;
    std::sort(positions.begin(), positions.end());
    const auto distinct = std::unique(positions.begin(), positions.end()) - positions.begin();
    const auto points_before = static_cast<std::int64_t>(points.size());
    const auto faces_before = static_cast<std::int64_t>(polygons.size());
    PMP::repair_polygon_soup(points, polygons);
    done.removed_faces = faces_before - static_cast<std::int64_t>(polygons.size());
    // The points lost are the merged ones and the unused ones.
    const std::int64_t lost = points_before - static_cast<std::int64_t>(points.size());
    done.merged_points = std::min<std::int64_t>(lost, points_before - static_cast<std::int64_t>(distinct));
    done.unused_points = lost - done.merged_points;
  }
  if (polygons.empty()) throw Error(fmt::format("{}: no face is left after repair", name));
  refuse_non_manifold_edges(polygons, name);

  // 2. Orientation; pinched vertices split.
  {
    const std::size_t before = points.size();
    PMP::orient_polygon_soup(points, polygons);
    done.split_vertices = static_cast<std::int64_t>(points.size() - before);
  }
  SurfaceMesh sm;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, sm);

  // 3. Zero-area faces.
  {
    const auto before = static_cast<std::int64_t>(sm.number_of_faces());
    bool degenerate = false;
    for (SurfaceMesh::Face_index f : sm.faces())
      if (PMP::is_degenerate_triangle_face(f, sm)) degenerate = true;
    if (degenerate) {
      if (!PMP::remove_degenerate_faces(sm))
        throw Error(fmt::format("{}: its zero-area faces cannot all be removed", name));
      sm.collect_garbage();
    }
    done.degenerate_faces = before - static_cast<std::int64_t>(sm.number_of_faces());
  }

  // 4. Needles (only when there is one: the experimental function is left out of clean scans).
  {
    bool needle = false;
    for (SurfaceMesh::Face_index f : sm.faces())
      if (longest_over_shortest_edge(sm, f) > options.needle_ratio) needle = true;
    if (needle) {
      const auto before = static_cast<std::int64_t>(sm.number_of_faces());
      double longest = 0;
      for (SurfaceMesh::Edge_index e : sm.edges()) longest = std::max(longest, PMP::edge_length(e, sm));
      // Caps are not asked for (cos 180 degrees): a cap with area is a valid target triangle.
      PMP::experimental::remove_almost_degenerate_faces(sm, -1.0, options.needle_ratio, longest);
      sm.collect_garbage();
      done.needle_faces = before - static_cast<std::int64_t>(sm.number_of_faces());
    }
  }

  // 5. Borders at the same positions.
  done.stitched_edges = static_cast<std::int64_t>(PMP::stitch_borders(sm));
  sm.collect_garbage();
  std::int64_t border_edges = 0;
  for (SurfaceMesh::Halfedge_index h : sm.halfedges())
    if (sm.is_border(h)) ++border_edges;
  if (border_edges > 0)
    throw Error(fmt::format(
        "{}: the scan is open after repair ({} border edges): a fit needs a closed scan (fill its holes in a mesh "
        "editor)",
        name, border_edges));

  // The repaired mesh, through the strict checks.
  PolygonSoup repaired;
  repaired.points.reserve(sm.number_of_vertices());
  for (SurfaceMesh::Vertex_index v : sm.vertices()) {
    const Point& p = sm.point(v);
    repaired.points.push_back({p.x(), p.y(), p.z()});
  }
  for (SurfaceMesh::Face_index f : sm.faces()) {
    std::vector<std::size_t> polygon;
    for (SurfaceMesh::Vertex_index v : CGAL::vertices_around_face(sm.halfedge(f), sm)) polygon.push_back(v.idx());
    repaired.polygons.push_back(std::move(polygon));
  }
  if (done.any()) notice("{}: repaired the scan for the fit: {}", name, done.describe());
  if (repair) *repair = done;
  return make_closed_manifold(repaired, done.any() ? fmt::format("{} (repaired)", name) : name, topology);
}

}  // namespace gf
