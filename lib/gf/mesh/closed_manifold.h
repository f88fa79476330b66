// Turns a polygon soup as read from a file into a closed, oriented 2-manifold triangle mesh with
// outward normals, or refuses it with a message naming the file and the problem.
//
// Refused: non-finite coordinates, non-triangle faces (they are not triangulated: triangulate in
// a mesh editor first), faces repeating a vertex, zero-area faces, duplicate faces, open
// boundaries, non-manifold edges or vertices, inconsistent orientation.
// Repaired with a notice: unused vertices (removed, order of the rest kept), components wound
// consistently inward (turned outward).
#pragma once
#include <string>
#include <vector>

#include "gf/core/tri_mesh.h"
#include "gf/mesh/polygon_soup.h"

namespace gf {

struct MeshTopology {
  int components = 0;
  int euler_characteristic = 0;  // V - E + F of the whole mesh
  std::vector<int> genus;        // per component
  int total_genus() const;
};

struct ClosedManifoldOptions {
  double zero_area_tolerance = 1e-14;  // relative to the squared bounding-box diagonal
};

TriMesh make_closed_manifold(const PolygonSoup& soup, const std::string& name, MeshTopology* topology = nullptr,
                             const ClosedManifoldOptions& options = {});

// Checks an already-indexed triangle mesh the same way (no repairs: throws instead).
MeshTopology check_closed_manifold(const TriMesh& mesh, const std::string& name);

// Signed volume enclosed by a closed mesh (positive when normals point outward).
double signed_volume(const TriMesh& mesh);

}  // namespace gf
