// Tetrahedral meshes of a closed surface's interior, by TetGen (docs/algorithms.md §4, last paragraph:
// the finite element origin of the Green's functions).
//
// Input: a closed, outward-oriented triangle mesh (the finest gf mesh; lengths in model units).
// Output: linear (4-node) or quadratic (10-node, straight-sided: mid-edge nodes at edge midpoints)
// tetrahedra whose boundary is exactly the input surface: TetGen's -Y switch puts no Steiner point
// on the surface, so every input vertex and triangle is kept and
//   node i = surface vertex i for i < num_surface_vertices (same positions, same order),
//   then TetGen's interior Steiner points, then (order 2) one node per edge at its midpoint.
// Quality: TetGen's radius-edge ratio bound (-q) and an optional volume bound (-a).
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gf/core/tri_mesh.h"

namespace gf {

// The defaults are the option of scripts/fem_accuracy.py that is closer to its extrapolated limit
// than the BEM on the same surface and converges to the BEM's limit (docs/validation.md, "FEM
// accuracy"): quadratic tetrahedra, the interior refined with the surface (volume bound
// `volume_factor` regular tetrahedra of the mean surface edge length, halving h divides it by 8).
// The earlier default (linear, no volume bound) is TetMeshOptions{1.5, 0, 1}.
struct TetMeshOptions {
  double radius_edge_ratio = 1.5;  // TetGen -q: bound on circumradius / shortest edge (> 1; 2 is TetGen's default)
  // TetGen -a: bound on any tetrahedron's volume (model units³); 0 = none; unset (the default):
  // automatic, volume_factor * regular_tet_volume(mean_edge_length(surface)) (resolve_tet_options()).
  std::optional<double> max_volume;
  int order = 2;             // 1: 4-node tetrahedra, 2: 10-node tetrahedra
  double volume_factor = 8;  // the automatic bound in regular tetrahedra of the mean edge (> 0)
};

// Checks the options; throws gf::UsageError naming `source` (e.g. "--tet-quality").
void validate_tet_options(const TetMeshOptions& options, const std::string& source = "tet mesh options");

// The mean edge length of a closed triangle mesh (each edge once; length units), and the volume
// h³ / (6 √2) of the regular tetrahedron of edge h (length³).
double mean_edge_length(const TriMesh& surface);
double regular_tet_volume(double edge);

// The options with the automatic volume bound made explicit for `surface` (unchanged when
// max_volume is set). Throws gf::UsageError for bad options.
TetMeshOptions resolve_tet_options(const TetMeshOptions& options, const TriMesh& surface);

struct TetMesh {
  int order = 1;
  int num_surface_vertices = 0;  // n: nodes 0 .. n-1 are the surface vertices
  int num_corner_nodes = 0;      // nodes 0 .. this-1 are tetrahedron corners (all nodes for order 1)
  MatrixX3d nodes;               // N x 3
  // E x 4 (order 1) or E x 10 (order 2: corners 0-3, then the mid-edge nodes of edges 01, 12, 20,
  // 03, 13, 23, CalculiX's C3D10 order). Every tetrahedron has positive volume (corners 0-3 ordered
  // so that (x1 - x0) x (x2 - x0) . (x3 - x0) > 0).
  Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> tets;
  MatrixX3i surface_faces;                           // the input triangles (node indices = vertex indices)
  std::vector<std::array<int, 3>> surface_face_mid;  // order 2: mid nodes of face edges (0,1), (1,2), (2,0)

  int num_nodes() const { return static_cast<int>(nodes.rows()); }
  int num_tets() const { return static_cast<int>(tets.rows()); }
  int nodes_per_tet() const { return static_cast<int>(tets.cols()); }
};

struct TetQuality {
  double max_radius_edge_ratio = 0;  // circumradius / shortest edge, worst tetrahedron
  double min_dihedral_degrees = 0;   // smallest dihedral angle
  double min_volume = 0, max_volume = 0;
  double total_volume = 0;
};
TetQuality tet_quality(const TetMesh& mesh);

// Tetrahedralises the interior of `surface` (the automatic volume bound resolved for it). Throws gf::UsageError for bad
// options, gf::Error naming `name` (the surface's file) with TetGen's own message when TetGen cannot mesh the surface
// (self-intersections, too small features, ...), and gf::Error when TetGen's result does not keep the surface exactly
// (checked: the first n nodes are the input vertices, the boundary faces of the tetrahedra are exactly the input
// triangles).
TetMesh tetrahedralise(const TriMesh& surface, const TetMeshOptions& options, const std::string& name = "surface");

// A linear mesh with the mid-edge nodes of quadratic tetrahedra added (edge midpoints, numbered
// in order of first appearance over the tetrahedra). Throws gf::Error if `linear` is not order 1.
TetMesh make_quadratic(const TetMesh& linear);

// The TetGen switches tetrahedralise() uses for these resolved options (recorded in GF files);
// throws gf::Error when the volume bound is still automatic (resolve_tet_options() first).
std::string tetgen_switches(const TetMeshOptions& options);

}  // namespace gf
