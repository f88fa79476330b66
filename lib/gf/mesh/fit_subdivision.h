// Fitting a dense scanned closed mesh with a Loop subdivision mesh (gf-subdivide --fit;
// docs/algorithms.md §1, last bullet). The BEM needs subdivision connectivity; a scan has none, so it
// is reparameterised:
//
//   1. simplify the scan by edge collapses (CGAL, Lindstrom-Turk) to about `base_vertices`
//      vertices; collapses that would flip or nearly degenerate a triangle are refused, and the
//      link condition keeps the topology, so the base mesh has the scan's genus (checked);
//   2. Loop-subdivide the base `levels` times (loop_subdivide): a smooth surface near the scan;
//      then fit its control points to the scan (a few rounds of: project the finest vertices as in
//      step 3, least-squares control points for those targets with a smoothness term), since
//      subdivision shrinks the simplified base most on thin parts (ears, fingers, legs);
//   3. move every finest vertex onto the scan along the smooth surface's vertex normal (the
//      nearest hit in either direction, within about one base edge length, on a scan triangle
//      facing the way the normal does), or to the closest scan point when the normal line misses;
//      if steps 4-5 then hold a vertex back, they are tried again from the closest facing scan
//      points, and the fit with fewer held back is kept;
//   4. where a moved triangle flips or degenerates with respect to the same triangle of the
//      smooth surface, or crosses another triangle (when the smooth surface does not), relax the
//      map locally: the bad faces' vertices and a few rings around them are moved, by umbrella
//      smoothing, to the scan point (on the smooth normal's side) of their neighbours' mean, in
//      bounded rounds (report.vertices_relaxed counts them; they stay on the scan);
//   5. where a triangle is still bad, halve its vertices' displacements from the smooth surface,
//      and repeat until none is (report.vertices_held_back counts the vertices so left off the
//      scan; 0 on most scans, not on all: docs/fit.md).
//
// The scan may have been repaired first (scan_repair.h, gf-subdivide --fit).
//
// The result keeps MultiresMesh's conventions: V holds the fitted finest positions (coarser levels
// reuse them), base_control the fitted control points of the simplified base mesh (their Loop
// subdivision is the smooth surface of step 2). Deterministic: no randomness, and every
// step visits vertices and faces in index order.
#pragma once
#include <cstdint>
#include <string>

#include "gf/core/tri_mesh.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/fit_report.h"
#include "gf/mesh/multires_mesh.h"

namespace gf {

struct FitOptions {
  std::int64_t base_vertices = 100;  // wanted size of the base (level 0) mesh
  int levels = 3;                    // L: subdivision levels above the base
  LoopWeights weights = LoopWeights::loop;
};

struct FitResult {
  MultiresMesh mesh;      // fitted: finest positions on (or, where held back, near) the scan
  MeshTopology topology;  // of the fitted mesh (equal to the scan's)
  FitReport report;
};

// scan: a closed, oriented, outward 2-manifold (from make_closed_manifold). name: for messages.
// Throws UsageError for options that cannot work on this scan (base_vertices below the fewest
// vertices a closed surface of the scan's genus can have, or above the scan's vertex count;
// levels outside 0..10), Error when the fit cannot keep the genus or avoid flipped triangles.
// The fit does not check its levels for self-intersections: subdivide_surface()
// (gf/mesh/subdivide_surface.h, what gf-subdivide calls) checks every level afterwards and refuses
// a surface that crosses itself.
FitResult fit_subdivision_mesh(const TriMesh& scan, const std::string& name, const FitOptions& options);

// The fewest vertices of a closed orientable triangulated surface of genus g (Heawood's bound,
// attained by Ringel & Youngs, Jungerman & Ringel): ceil((7 + sqrt(1 + 48 g)) / 2), that is 4 for a
// sphere and 7 for a torus, except genus 2, which needs 10.
std::int64_t fewest_closed_mesh_vertices(int genus);

}  // namespace gf
