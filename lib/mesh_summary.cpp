#include "gf/mesh_summary.h"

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

}  // namespace gf
