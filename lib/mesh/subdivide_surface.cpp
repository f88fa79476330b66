#include "gf/mesh/subdivide_surface.h"

#include <utility>

#include "gf/mesh/fit_subdivision.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/self_intersection.h"

namespace gf {

SubdividedSurface subdivide_surface(const TriMesh& input, const MeshTopology& input_topology, const std::string& name,
                                    const SubdivideOptions& options) {
  SubdividedSurface result;
  if (options.fit) {
    FitOptions fit;
    fit.base_vertices = options.base_vertices;
    fit.levels = options.levels;
    fit.weights = options.weights;
    FitResult fitted = fit_subdivision_mesh(input, name, fit);
    result.mesh = std::move(fitted.mesh);
    result.topology = fitted.topology;
    result.fit = std::move(fitted.report);
  } else {
    result.mesh = loop_subdivide(input, options.levels, options.weights);
    result.topology = input_topology;
  }
  check_no_self_intersections(result.mesh, name, options.fit);
  return result;
}

}  // namespace gf
