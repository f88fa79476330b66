// gf-subdivide's library entry point: a closed input mesh -> the multiresolution Loop mesh it
// writes, either by subdividing the input (loop_subdivide) or by fitting a scan (--fit,
// fit_subdivision_mesh), and in both cases checked for self-intersections on every level
// (check_no_self_intersections): a surface that crosses itself is refused, never written.
#pragma once
#include <cstdint>
#include <optional>
#include <string>

#include "gf/core/tri_mesh.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/fit_report.h"
#include "gf/mesh/multires_mesh.h"

namespace gf {

struct SubdivideOptions {
  int levels = 2;  // L: subdivision levels above the base (0 .. 10)
  LoopWeights weights = LoopWeights::loop;
  bool fit = false;                  // reparameterise a dense scan (fit_subdivision.h)
  std::int64_t base_vertices = 100;  // with fit: wanted vertices of the base mesh
};

struct SubdividedSurface {
  MultiresMesh mesh;
  MeshTopology topology;         // of mesh (the input's, or the fitted mesh's)
  std::optional<FitReport> fit;  // with options.fit
};

// input: a closed, oriented, outward 2-manifold (make_closed_manifold), of topology
// input_topology; name: the input file, for messages. Throws what loop_subdivide and
// fit_subdivision_mesh throw, and Error when a level of the result intersects itself.
SubdividedSurface subdivide_surface(const TriMesh& input, const MeshTopology& input_topology, const std::string& name,
                                    const SubdivideOptions& options);

}  // namespace gf
