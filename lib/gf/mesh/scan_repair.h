// Repairs of a scan that is only a fit's target surface (gf-subdivide --fit; docs/algorithms.md §1,
// last bullet). A fit reads the scan through closest-point and ray queries and never uses its
// connectivity as the mesh it writes, so defects a boundary element mesh cannot have are repaired
// here with CGAL's Polygon Mesh Processing, in this order:
//
//   1. repair_polygon_soup: points at the same position merged, faces repeating a vertex (after the
//      merge) and duplicate faces removed, unused points removed;
//   2. orient_polygon_soup: a vertex where several fans of faces meet (a pinch) is split into one
//      vertex per fan;
//   3. remove_degenerate_faces: zero-area triangles (collinear corners, exact predicates) removed by
//      edge collapses and flips;
//   4. experimental::remove_almost_degenerate_faces: needles (longest / shortest edge above
//      `needle_ratio`) removed by collapsing their short edge;
//   5. stitch_borders: borders that run along each other at the same positions joined.
//
// What is not repaired is refused (gf::Error naming the file and the reason, no output): non-finite
// coordinates, non-triangle faces, missing vertices, an edge shared by more than two faces, a scan
// still open after the repairs (holes: fill them in a mesh editor), and everything that
// make_closed_manifold refuses on the repaired mesh. Input that is not a fit's stays strict: only
// --fit calls this.
#pragma once
#include <cstdint>
#include <string>

#include "gf/core/tri_mesh.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/polygon_soup.h"

namespace gf {

struct ScanRepairOptions {
  double needle_ratio = 1e3;  // longest / shortest edge of a triangle above which it is a needle
};

// Counts of what repair_scan changed (all zero: the scan was used as read).
struct ScanRepair {
  std::int64_t merged_points = 0;     // points merged into another at the same position
  std::int64_t removed_faces = 0;     // faces repeating a vertex or duplicating another, removed
  std::int64_t unused_points = 0;     // points no face uses, removed
  std::int64_t split_vertices = 0;    // vertices added by splitting pinched (non-manifold) vertices
  std::int64_t degenerate_faces = 0;  // zero-area triangles removed (face count change)
  std::int64_t needle_faces = 0;      // needle triangles removed (face count change)
  std::int64_t stitched_edges = 0;    // border edge pairs stitched
  bool any() const;
  std::string describe() const;  // "merged 1 point, removed 2 faces ..." (empty when !any())
};

// The scan as a closed, oriented, outward 2-manifold (make_closed_manifold of the repaired soup),
// with a notice naming what was repaired. name: for messages. Throws Error as described above.
TriMesh repair_scan(const PolygonSoup& soup, const std::string& name, MeshTopology* topology = nullptr,
                    ScanRepair* repair = nullptr, const ScanRepairOptions& options = {});

}  // namespace gf
