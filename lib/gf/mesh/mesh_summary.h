// A human-readable summary of a multiresolution mesh and its support: per-level faces and
// vertices, and the per-level domain sizes of paper Table I.
#pragma once
#include <optional>
#include <string>

#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/fit_report.h"
#include "gf/mesh/multires_mesh.h"
#include "gf/mesh/support.h"

namespace gf {

std::string mesh_summary(const MultiresMesh& mesh, const MeshTopology& topology, const Support* support);
// The fit of a scan (gf-subdivide --fit): distances relative to the scan's bounding-box diagonal.
std::string fit_summary(const FitReport& fit);

}  // namespace gf
