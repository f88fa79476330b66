#include "gf/mesh/mesh_summary.h"

#include <fmt/core.h>

namespace gf {

std::string mesh_summary(const MultiresMesh& mm, const MeshTopology& topo, const Support* support) {
  std::string s;
  std::string genus;
  for (std::size_t c = 0; c < topo.genus.size(); ++c) genus += (c ? ", " : "") + std::to_string(topo.genus[c]);
  s += fmt::format("mesh: {} levels of Loop subdivision ({} weights), {} component{}, genus {}\n", mm.levels,
                   to_string(mm.weights), topo.components, topo.components == 1 ? "" : "s", genus);
  const Eigen::RowVector3d bmin = mm.V.colwise().minCoeff(), bmax = mm.V.colwise().maxCoeff();
  s += fmt::format("bounding box: [{:.4g}, {:.4g}, {:.4g}] to [{:.4g}, {:.4g}, {:.4g}]\n", bmin(0), bmin(1), bmin(2),
                   bmax(0), bmax(1), bmax(2));
  std::vector<std::int64_t> freec, fixedc;
  if (support) {
    freec = support->level_counts(mm, false);
    fixedc = support->level_counts(mm, true);
  }
  s += fmt::format("{:>5} {:>9} {:>9} {:>9}", "level", "faces", "vertices", "new");
  if (support) s += fmt::format(" {:>9} {:>9} {:>9} {:>9}", "free", "new free", "fixed", "new fixed");
  s += "\n";
  for (int l = 0; l <= mm.levels; ++l) {
    const std::int64_t prev = l ? mm.level_count[l - 1] : 0;
    s += fmt::format("{:>5} {:>9} {:>9} {:>9}", l, mm.faces[l].rows(), mm.level_count[l], mm.level_count[l] - prev);
    if (support)
      s += fmt::format(" {:>9} {:>9} {:>9} {:>9}", freec[l], freec[l] - (l ? freec[l - 1] : 0), fixedc[l],
                       fixedc[l] - (l ? fixedc[l - 1] : 0));
    s += "\n";
  }
  if (support) {
    const double nfree = static_cast<double>(support->num_free());
    std::string preds;
    for (const auto& p : support->predicates) preds += (preds.empty() ? "" : ", ") + p;
    s += fmt::format("support: {} -> {} free, {} fixed\n", preds, support->num_free(), support->num_fixed());
    s += fmt::format("dense free-free Green's functions: {:.3g} MB in float32 ({} x {} blocks of 3x3)\n",
                     nfree * nfree * 9 * 4 / 1e6, support->num_free(), support->num_free());
  }
  return s;
}

std::string fit_summary(const FitReport& f) {
  std::string s;
  s += fmt::format("fit: {} ({} vertices, {} faces) -> base of {} vertices, {} faces\n", f.scan_name, f.scan_vertices,
                   f.scan_faces, f.base_vertices, f.base_faces);
  s += fmt::format("fit: scan to fitted surface: max {:.3g}%, mean {:.3g}% of the bounding-box diagonal ({:.4g})\n",
                   100 * f.max_scan_distance, 100 * f.mean_scan_distance, f.bbox_diagonal);
  s += fmt::format(
      "fit: fitted vertices to scan: max {:.3g}%, mean {:.3g}%; {} vertices relaxed along the scan, {} "
      "held back to avoid flips\n",
      100 * f.max_vertex_distance, 100 * f.mean_vertex_distance, f.vertices_relaxed, f.vertices_held_back);
  s += fmt::format("fit: triangles: min angle {:.3g} deg, worst radius ratio {:.3g}, flipped {}\n", f.min_angle_degrees,
                   f.worst_radius_ratio, f.flipped_triangles);
  return s;
}

}  // namespace gf
