// A polygon soup as a mesh file holds it: points and polygons of any size, not yet checked
// (gf/mesh/mesh_io.h reads one; gf/mesh/closed_manifold.h turns one into a closed triangle mesh).
// Apart from the readers so that the runtime's closed-manifold checks need no mesh reader.
#pragma once
#include <array>
#include <cstddef>
#include <vector>

namespace gf {

struct PolygonSoup {
  std::vector<std::array<double, 3>> points;       // file length units
  std::vector<std::vector<std::size_t>> polygons;  // 0-based point indices, any count per polygon
};

}  // namespace gf
