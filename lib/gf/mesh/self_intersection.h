// Self-intersections of a closed triangle surface (gf-subdivide's check; CGAL's Polygon Mesh
// Processing with exact predicates). A boundary element surface that crosses itself bounds no
// solid, so its Green's functions mean nothing; Loop subdivision can pull the faces of a coarse,
// valid mesh through each other (thin walls, narrow slots), and a fit can project them through.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "gf/core/tri_mesh.h"
#include "gf/mesh/multires_mesh.h"

namespace gf {

// Two faces (0-based row indices of F) whose triangles intersect other than in the edge or
// vertex they share: first < second. first == second marks a degenerate (zero-area) face.
struct FacePair {
  std::int64_t first = 0;
  std::int64_t second = 0;
  friend bool operator==(const FacePair&, const FacePair&) = default;
};

// The intersecting face pairs of the triangle mesh V (#V x 3) with faces F (#F x 3, indices into
// V, a 2-manifold, e.g. from make_closed_manifold or loop_subdivide), at most max_pairs of them
// (max_pairs >= 1; the search stops when it has found that many, so a result of max_pairs pairs
// means "at least"), sorted. Empty: the surface does not intersect itself. Exact predicates (EPICK):
// touching counts as intersecting. O(#F log #F) for surfaces with few intersections (box
// intersection of the faces' bounding boxes, then a triangle-triangle test of each overlap).
// Throws Error if F is not a triangle mesh CGAL can build (a non-manifold edge or vertex).
std::vector<FacePair> self_intersecting_face_pairs(const MatrixX3d& V, const MatrixX3i& F, std::int64_t max_pairs);

// The first level of `mesh` that intersects itself, checking levels 0 .. L in order, each at the
// positions the file holds (level_mesh(l): the finest positions of K(l)), which are the surfaces
// gf solves on (the finest by gf-precompute, coarser ones e.g. by an error estimate on level
// L - 1). base_control (the input, or a fit's simplified base, before subdivision) is not
// checked: no computation uses it, and a base that crosses itself can subdivide (or fit) into
// clean levels (dragon_100k's simplified base at 155 vertices does). level = -1 when none does.
struct SelfIntersectionReport {
  int level = -1;               // -1: clean; otherwise the first level (0 .. L) that intersects itself
  std::vector<FacePair> pairs;  // the pairs found on that level (at most the cap)
  std::int64_t max_pairs = 0;   // the cap: pairs.size() == max_pairs means "at least"
  double seconds = 0;           // wall time of the whole check (for -v; never stored in a file)
  double cpu_seconds = 0;       // the process's CPU time during the check (std::clock)
};
SelfIntersectionReport find_self_intersecting_level(const MultiresMesh& mesh, std::int64_t max_pairs = 1000);

// Checks every surface of `mesh` (as find_self_intersecting_level) and throws Error when one
// intersects itself: the message names `name` (the input file), the level, the number of pairs,
// one pair of faces with their vertices (numbered from 1, in gf's vertex order as --export-mesh
// writes it) and positions, and what to try (`fitted`: more --base-vertices; otherwise a finer
// input mesh; fewer --levels). Prints the check's time as a detail (-v).
void check_no_self_intersections(const MultiresMesh& mesh, const std::string& name, bool fitted);

}  // namespace gf
