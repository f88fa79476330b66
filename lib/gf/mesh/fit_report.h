// What a fit of a scanned mesh onto subdivision connectivity achieved (gf-subdivide --fit).
// Distances are relative to the scan's bounding-box diagonal.
#pragma once
#include <cstdint>
#include <string>

namespace gf {

struct FitReport {
  std::string scan_name;
  std::int64_t scan_vertices = 0, scan_faces = 0;
  std::int64_t base_vertices = 0, base_faces = 0;
  double bbox_diagonal = 0;        // scan units
  double max_vertex_distance = 0;  // fitted vertices -> scan surface
  double mean_vertex_distance = 0;
  double max_scan_distance = 0;  // scan vertices -> fitted surface (how well the fit covers the scan)
  double mean_scan_distance = 0;
  double min_angle_degrees = 0;         // smallest triangle angle of the finest fitted mesh
  double worst_radius_ratio = 0;        // min over triangles of 2 r_in / r_circ (1 = equilateral)
  std::int64_t flipped_triangles = 0;   // against the smooth subdivision surface: must be 0
  std::int64_t vertices_relaxed = 0;    // vertices moved along the scan to resolve flips (still on it)
  std::int64_t vertices_held_back = 0;  // vertices not moved fully onto the scan, to avoid flips
};

}  // namespace gf
