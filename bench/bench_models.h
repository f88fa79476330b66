// What the benchmarks share: the sphere they compute when no model is given, and where on a
// model they press.
#pragma once
#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "formats/greens_file.h"
#include "formats/mesh_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/runtime/greens_operator.h"

namespace gf::bench {

// The icosahedron subdivided 3 times (642 vertices), its lowest `support` fraction of vertices
// fixed, E = 1 and ν = 0.3: dense BEM GFs (about a second to compute).
inline formats::GreensFile sphere642(double support = 0.15) {
  const TriMesh base = make_icosahedron();
  formats::MeshFile mesh;
  mesh.topology = check_closed_manifold(base, "icosahedron");
  mesh.mesh = loop_subdivide(base, 3);
  mesh.support = select_support(mesh.mesh, {"lowest:" + std::to_string(support)}, "icosahedron");
  GreensFunctions gfs = compute_greens_functions(mesh.mesh.finest_mesh(), mesh.support->fixed, Material{1.0, 0.3});
  return formats::make_greens_file(mesh, std::move(gfs), "free", false, "{}");
}

// The free vertex with a GF column farthest from the support's centroid: the top of a model that
// stands on its support.
inline std::int32_t top_vertex(const GreensOperator& op) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  std::int64_t k = 0;
  for (std::int64_t v = 0; v < op.num_vertices(); ++v)
    if (op.is_fixed(static_cast<std::int32_t>(v))) {
      c += op.mesh().V.row(v).transpose();
      ++k;
    }
  c /= static_cast<double>(std::max<std::int64_t>(k, 1));
  std::int32_t best = -1;
  double d = -1;
  for (std::int64_t v = 0; v < op.num_vertices(); ++v) {
    const std::int32_t vi = static_cast<std::int32_t>(v);
    if (op.is_fixed(vi) || !op.has_column(vi)) continue;
    const double dv = (op.mesh().V.row(v).transpose() - c).squaredNorm();
    if (dv > d) {
      d = dv;
      best = vi;
    }
  }
  return best;
}

// The s free vertices with a GF column nearest `centre` (by rest position), nearest first.
inline std::vector<std::int32_t> patch(const GreensOperator& op, std::int32_t centre, std::size_t s) {
  std::vector<std::int32_t> free;
  for (std::int64_t v = 0; v < op.num_vertices(); ++v)
    if (!op.is_fixed(static_cast<std::int32_t>(v)) && op.has_column(static_cast<std::int32_t>(v)))
      free.push_back(static_cast<std::int32_t>(v));
  s = std::min(s, free.size());
  const auto& V = op.mesh().V;
  std::partial_sort(free.begin(), free.begin() + static_cast<std::ptrdiff_t>(s), free.end(),
                    [&](std::int32_t a, std::int32_t b) {
                      return (V.row(a) - V.row(centre)).squaredNorm() < (V.row(b) - V.row(centre)).squaredNorm();
                    });
  free.resize(s);
  return free;
}

}  // namespace gf::bench
