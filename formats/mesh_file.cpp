#include "formats/mesh_file.h"

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf::formats {

void write_mesh_groups(h5::Writer& w, const MeshFile& m) {
  const MultiresMesh& mm = m.mesh;
  w.create_group("/mesh");
  w.attr("/mesh", "levels", static_cast<std::int64_t>(mm.levels));
  w.attr("/mesh", "subdivision", std::string("loop"));
  w.attr("/mesh", "loop_weights", std::string(to_string(mm.weights)));
  w.attr("/mesh", "components", static_cast<std::int64_t>(m.topology.components));
  w.attr("/mesh", "euler_characteristic", static_cast<std::int64_t>(m.topology.euler_characteristic));
  w.attr("/mesh", "genus", std::vector<std::int64_t>(m.topology.genus.begin(), m.topology.genus.end()));
  w.attr("/mesh", "length_unit", std::string("input file units"));
  w.write_matrix("/mesh/vertices", mm.V);
  w.write_matrix("/mesh/base_control_vertices", mm.base_control);
  w.write("/mesh/level_vertex_count", mm.level_count);
  std::vector<std::int32_t> level(static_cast<std::size_t>(mm.num_vertices()));
  for (int l = 0, v = 0; l <= mm.levels; ++l)
    for (; v < mm.level_count[l]; ++v) level[static_cast<std::size_t>(v)] = l;
  w.write("/mesh/vertex_level", level);
  const std::size_t nodd = mm.odd.size();
  std::vector<std::int32_t> parents(2 * nodd), stencil(6 * nodd);
  for (std::size_t i = 0; i < nodd; ++i) {
    const OddStencil& s = mm.odd[i];
    parents[2 * i] = s.a;
    parents[2 * i + 1] = s.b;
    const std::int32_t st[6] = {s.c, s.d, s.e, s.f, s.g, s.h};
    std::copy(st, st + 6, stencil.begin() + static_cast<std::ptrdiff_t>(6 * i));
  }
  w.write("/mesh/odd_parents", parents.data(), h5::Dims{nodd, 2});
  w.write("/mesh/butterfly_stencil", stencil.data(), h5::Dims{nodd, 6});
  for (int l = 0; l <= mm.levels; ++l) {
    const std::string g = fmt::format("/mesh/level_{}", l);
    w.write_matrix(g + "/faces", mm.faces[l]);
    const Eigen::VectorXd a = mm.nodal_areas(l);
    w.write(g + "/nodal_area", a.data(), h5::Dims{static_cast<std::uint64_t>(a.size())});
  }
  if (m.support) {
    const Support& s = *m.support;
    w.create_group("/support");
    w.write("/support/fixed", s.fixed);
    w.write("/support/free_domain", s.free_domain());
    w.write("/support/fixed_domain", s.fixed_domain());
    w.write("/support/free_level_count", s.level_counts(mm, false));
    w.write("/support/fixed_level_count", s.level_counts(mm, true));
    std::string preds;
    for (const auto& p : s.predicates) preds += (preds.empty() ? "" : "\n") + p;
    w.attr("/support", "predicates", preds);
  }
  if (m.fit) {
    const FitReport& f = *m.fit;
    w.create_group("/fit");
    w.attr("/fit", "scan", f.scan_name);
    w.attr("/fit", "scan_vertices", f.scan_vertices);
    w.attr("/fit", "scan_faces", f.scan_faces);
    w.attr("/fit", "base_vertices", f.base_vertices);
    w.attr("/fit", "base_faces", f.base_faces);
    w.attr("/fit", "bbox_diagonal", f.bbox_diagonal);
    w.attr("/fit", "max_vertex_distance", f.max_vertex_distance);
    w.attr("/fit", "mean_vertex_distance", f.mean_vertex_distance);
    w.attr("/fit", "max_scan_distance", f.max_scan_distance);
    w.attr("/fit", "mean_scan_distance", f.mean_scan_distance);
    w.attr("/fit", "min_angle_degrees", f.min_angle_degrees);
    w.attr("/fit", "worst_radius_ratio", f.worst_radius_ratio);
    w.attr("/fit", "flipped_triangles", f.flipped_triangles);
    w.attr("/fit", "vertices_held_back", f.vertices_held_back);
    w.attr("/fit", "vertices_relaxed", f.vertices_relaxed);
  }
}

MeshFile read_mesh_groups(const h5::Reader& r) {
  MeshFile m;
  const std::string& name = r.name();
  if (!r.exists("/mesh")) throw Error(fmt::format("{}: no /mesh group", name));
  MultiresMesh& mm = m.mesh;
  const std::int64_t L = r.attr_int("/mesh", "levels");
  if (L < 0 || L > 12) throw Error(fmt::format("{}: /mesh levels = {} is out of range", name, L));
  mm.levels = static_cast<int>(L);
  mm.weights = loop_weights_from_string(r.attr_string("/mesh", "loop_weights"));
  m.topology.components = static_cast<int>(r.attr_int("/mesh", "components"));
  m.topology.euler_characteristic = static_cast<int>(r.attr_int("/mesh", "euler_characteristic"));
  for (auto g : r.attr_ints("/mesh", "genus")) m.topology.genus.push_back(static_cast<int>(g));

  mm.level_count = r.read_shape<std::int64_t>("/mesh/level_vertex_count", {static_cast<std::uint64_t>(L + 1)});
  for (int l = 0; l <= L; ++l)
    if (mm.level_count[l] < 3 || (l > 0 && mm.level_count[l] <= mm.level_count[l - 1]))
      throw Error(fmt::format("{}: /mesh/level_vertex_count is not increasing", name));
  const std::int64_t n = mm.level_count.back(), n0 = mm.level_count.front();
  mm.V = r.read_matrix<double>("/mesh/vertices", n, 3);
  mm.base_control = r.read_matrix<double>("/mesh/base_control_vertices", n0, 3);
  const std::uint64_t nodd = static_cast<std::uint64_t>(n - n0);
  auto parents = r.read_shape<std::int32_t>("/mesh/odd_parents", {nodd, 2});
  auto stencil = r.read_shape<std::int32_t>("/mesh/butterfly_stencil", {nodd, 6});
  mm.odd.resize(nodd);
  for (std::uint64_t i = 0; i < nodd; ++i) {
    OddStencil& s = mm.odd[i];
    s.a = parents[2 * i];
    s.b = parents[2 * i + 1];
    s.c = stencil[6 * i];
    s.d = stencil[6 * i + 1];
    s.e = stencil[6 * i + 2];
    s.f = stencil[6 * i + 3];
    s.g = stencil[6 * i + 4];
    s.h = stencil[6 * i + 5];
    const std::int64_t v = n0 + static_cast<std::int64_t>(i);
    const int lv = mm.level_of(v);
    const std::int64_t coarse = mm.level_count[lv - 1];
    for (std::int32_t x : {s.a, s.b})
      if (x < 0 || x >= coarse)
        throw Error(fmt::format("{}: /mesh/odd_parents of vertex {} are out of range", name, v));
    for (std::int32_t x : {s.c, s.d, s.e, s.f, s.g, s.h})
      if (x < -1 || x >= coarse)
        throw Error(fmt::format("{}: /mesh/butterfly_stencil of vertex {} is out of range", name, v));
  }
  for (int l = 0; l <= L; ++l) {
    const std::string g = fmt::format("/mesh/level_{}/faces", l);
    MatrixX3i F = r.read_matrix<std::int32_t>(g, -1, 3);
    if (F.size() > 0 && (F.minCoeff() < 0 || F.maxCoeff() >= mm.level_count[l]))
      throw Error(fmt::format("{}: {} refers to vertices outside level {}", name, g, l));
    if (l > 0 && F.rows() != 4 * mm.faces.back().rows())
      throw Error(fmt::format("{}: {} has {} faces, expected {}", name, g, F.rows(), 4 * mm.faces.back().rows()));
    mm.faces.push_back(std::move(F));
  }
  if (r.exists("/support")) {
    Support s;
    s.fixed = r.read_shape<std::uint8_t>("/support/fixed", {static_cast<std::uint64_t>(n)});
    for (auto f : s.fixed)
      if (f > 1) throw Error(fmt::format("{}: /support/fixed holds a value other than 0 or 1", name));
    const std::string preds = r.attr_string("/support", "predicates");
    std::size_t a = 0;
    while (a < preds.size()) {
      const std::size_t e = std::min(preds.find('\n', a), preds.size());
      s.predicates.push_back(preds.substr(a, e - a));
      a = e + 1;
    }
    m.support = std::move(s);
  }
  if (r.exists("/fit")) {
    FitReport f;
    f.scan_name = r.attr_string("/fit", "scan");
    f.scan_vertices = r.attr_int("/fit", "scan_vertices");
    f.scan_faces = r.attr_int("/fit", "scan_faces");
    f.base_vertices = r.attr_int("/fit", "base_vertices");
    f.base_faces = r.attr_int("/fit", "base_faces");
    f.bbox_diagonal = r.attr_double("/fit", "bbox_diagonal");
    f.max_vertex_distance = r.attr_double("/fit", "max_vertex_distance");
    f.mean_vertex_distance = r.attr_double("/fit", "mean_vertex_distance");
    f.max_scan_distance = r.attr_double("/fit", "max_scan_distance");
    f.mean_scan_distance = r.attr_double("/fit", "mean_scan_distance");
    f.min_angle_degrees = r.attr_double("/fit", "min_angle_degrees");
    f.worst_radius_ratio = r.attr_double("/fit", "worst_radius_ratio");
    f.flipped_triangles = r.attr_int("/fit", "flipped_triangles");
    f.vertices_held_back = r.attr_int("/fit", "vertices_held_back");
    // Files written before the relaxation (scan_repair.h, fit_subdivision.h) do not have it.
    if (r.has_attr("/fit", "vertices_relaxed")) f.vertices_relaxed = r.attr_int("/fit", "vertices_relaxed");
    m.fit = f;
  }
  m.provenance = r.provenance();
  return m;
}

void write_mesh_file(const std::string& path, const MeshFile& m, h5::Provenance provenance) {
  provenance.format = mesh_format;
  provenance.version = mesh_format_version;
  h5::Writer w(path);
  w.write_provenance(provenance);
  write_mesh_groups(w, m);
  w.commit();
}

MeshFile read_mesh_file(const std::string& path) {
  h5::Reader r(path);
  r.require_format(mesh_format, mesh_format_version);
  return read_mesh_groups(r);
}

}  // namespace gf::formats
