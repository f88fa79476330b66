#include "gf/core/greens_functions.h"

namespace gf {

double physical_factor(bool row_is_traction, bool column_is_traction, double youngs_modulus) {
  return (row_is_traction ? youngs_modulus : 1.0) / (column_is_traction ? youngs_modulus : 1.0);
}

Eigen::Vector3d vertex_centroid(const TriMesh& mesh) { return mesh.V.colwise().mean().transpose(); }

}  // namespace gf
