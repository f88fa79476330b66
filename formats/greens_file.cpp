#include "formats/greens_file.h"

#include <cmath>
#include <string>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf::formats {

std::vector<std::int32_t> domain_row_order(const Support& support) {
  std::vector<std::int32_t> order = support.free_domain();
  const std::vector<std::int32_t> fixed = support.fixed_domain();
  order.insert(order.end(), fixed.begin(), fixed.end());
  return order;
}

void permute_rows_to(const std::vector<std::int32_t>& row_vertices, Eigen::MatrixXd& m) {
  if (m.size() == 0) return;
  Eigen::VectorXd column(m.rows());
  for (Eigen::Index c = 0; c < m.cols(); ++c) {
    for (std::size_t r = 0; r < row_vertices.size(); ++r)
      column.segment<3>(3 * static_cast<Eigen::Index>(r)) =
          m.col(c).segment<3>(3 * static_cast<Eigen::Index>(row_vertices[r]));
    m.col(c) = column;
  }
}

GreensFile make_greens_file(MeshFile mesh, GreensFunctions gfs, const std::string& columns, bool float32,
                            const std::string& discretisation) {
  if (!mesh.support) throw Error("a GF file needs the mesh's support");
  GreensFile out;
  out.material = gfs.material;
  out.columns = columns;
  out.float32 = float32;
  out.discretisation = discretisation;
  out.row_vertices = domain_row_order(*mesh.support);
  out.num_free = mesh.support->num_free();
  out.column_vertices = std::move(gfs.column_nodes);
  out.rcond_1 = gfs.rcond_1;
  // Three significant digits: where the figure is large it amplifies rounding (X_RR is nearly
  // singular), so further digits would differ with the BLAS's thread count, and files must not.
  out.rim_change = std::isnan(gfs.rim_change) ? gfs.rim_change : std::stod(fmt::format("{:.2e}", gfs.rim_change));
  out.rim_vertices = gfs.rim_vertices;
  out.timings = gfs.timings;
  out.body_force_origin = gfs.body_force_origin;
  out.nodal_area = mesh.mesh.nodal_areas(mesh.mesh.levels);
  out.xi = std::move(gfs.xi);
  out.body_force = std::move(gfs.body_force);
  out.responses = std::move(gfs.responses);
  permute_rows_to(out.row_vertices, out.xi);
  permute_rows_to(out.row_vertices, out.body_force);
  permute_rows_to(out.row_vertices, out.responses);
  out.mesh = std::move(mesh);
  return out;
}

namespace {
// Eigen's column-major 3n x k matrix is the row-major (k, 3n) dataset: one column per dataset row.
void write_columns(h5::Writer& w, const std::string& path, const Eigen::MatrixXd& m, bool float32) {
  h5::DatasetOptions opt;
  opt.store_float32 = float32;
  w.write(path, m.data(), h5::Dims{static_cast<std::uint64_t>(m.cols()), static_cast<std::uint64_t>(m.rows())}, opt);
}

Eigen::MatrixXd read_columns(const h5::Reader& r, const std::string& path, std::int64_t rows, std::int64_t cols) {
  const std::vector<double> v =
      r.read_shape<double>(path, {static_cast<std::uint64_t>(cols), static_cast<std::uint64_t>(rows)});
  Eigen::MatrixXd m = Eigen::Map<const Eigen::MatrixXd>(v.data(), rows, cols);
  if (!m.allFinite()) throw Error(fmt::format("{}: {} holds a value that is not finite", r.name(), path));
  return m;
}

// The error estimate's group (formats/gf-greens.md "Error estimate").
constexpr const char* error_estimate_group = "/greens/error_estimate";

void write_error_estimate(h5::Writer& w, const GreensErrorEstimate& e) {
  const std::string g = error_estimate_group;
  w.create_group(g);
  w.attr(g, "level", static_cast<std::int64_t>(e.level));
  w.attr(g, "coarsest_level", static_cast<std::int64_t>(e.coarsest_level));
  w.attr(g, "free_free", e.free_free);
  w.attr(g, "support", e.support);
  w.attr(g, "change_free_free", e.change_free_free);
  w.attr(g, "change_support", e.change_support);
  w.attr(g, "order_free_free", e.order_free_free);
  w.attr(g, "order_support", e.order_support);
  w.attr(g, "order", std::string(e.order_observed ? "observed" : "assumed"));
}

GreensErrorEstimate read_error_estimate(const h5::Reader& r) {
  const std::string g = error_estimate_group;
  GreensErrorEstimate e;
  e.level = static_cast<int>(r.attr_int(g, "level"));
  e.coarsest_level = static_cast<int>(r.attr_int(g, "coarsest_level"));
  e.free_free = r.attr_double(g, "free_free");
  e.support = r.attr_double(g, "support");
  e.change_free_free = r.attr_double(g, "change_free_free");
  e.change_support = r.attr_double(g, "change_support");
  e.order_free_free = r.attr_double(g, "order_free_free");
  e.order_support = r.attr_double(g, "order_support");
  const std::string order = r.attr_string(g, "order");
  if (order != "observed" && order != "assumed")
    throw Error(fmt::format("{}: {} order is '{}' (observed or assumed)", r.name(), g, order));
  e.order_observed = order == "observed";
  if (e.coarsest_level < 0 || e.coarsest_level >= e.level || e.level > 64)
    throw Error(fmt::format("{}: {} has levels {}..{}", r.name(), g, e.coarsest_level, e.level));
  return e;
}
}  // namespace

void write_greens_groups(h5::Writer& w, const GreensFile& g, bool with_xi, bool with_responses) {
  write_mesh_groups(w, g.mesh);
  w.create_group("/material");
  w.attr("/material", "model", std::string("isotropic linear elastic"));
  w.attr("/material", "youngs_modulus", g.material.youngs_modulus);
  w.attr("/material", "poisson_ratio", g.material.poisson_ratio);
  w.attr("/material", "units", std::string("youngs_modulus in the user's pressure unit; lengths in mesh units"));
  w.create_group("/greens");
  w.attr("/greens", "method", g.method);
  w.attr("/greens", "columns", g.columns);
  w.attr("/greens", "scaling", std::string("E-scaled: tractions and body forces divided by youngs_modulus"));
  w.attr("/greens", "precision", std::string(g.float32 ? "float32" : "float64"));
  w.attr("/greens", "discretisation", g.discretisation);
  w.attr("/greens", "rcond_1", g.rcond_1);
  if (!std::isnan(g.rim_change)) {
    w.attr("/greens", "rim_change", g.rim_change);
    w.attr("/greens", "rim_vertices", g.rim_vertices);
  }
  w.attr("/greens", "num_free", g.num_free);
  if (g.level >= 0 && g.level < g.mesh.mesh.levels) {
    w.attr("/greens", "level", static_cast<std::int64_t>(g.level));
    w.attr("/greens", "filter", std::string(to_string(g.filter)));
  }
  if (g.error_estimate) write_error_estimate(w, *g.error_estimate);
  w.write("/greens/row_vertices", g.row_vertices);
  w.write("/greens/column_vertices", g.column_vertices);
  w.write("/greens/nodal_area", g.nodal_area.data(), h5::Dims{static_cast<std::uint64_t>(g.nodal_area.size())});
  if (with_xi) write_columns(w, "/greens/xi", g.xi, g.float32);
  if (g.body_force.size() > 0) {
    write_columns(w, "/greens/body_force", g.body_force, g.float32);
    w.write("/greens/body_force_origin", g.body_force_origin.data(), h5::Dims{3});
  }
  if (with_responses && g.responses.size() > 0) write_columns(w, "/greens/responses", g.responses, g.float32);
}

GreensFile read_greens_groups(const h5::Reader& r, bool read_xi, bool xi_required) {
  const std::string& path = r.name();
  GreensFile g;
  g.mesh = read_mesh_groups(r);
  if (!g.mesh.support) throw Error(fmt::format("{}: no /support group", path));
  const std::int64_t n = g.mesh.mesh.num_vertices();
  if (!r.exists("/material") || !r.exists("/greens"))
    throw Error(fmt::format("{}: no /material or /greens group", path));
  g.material.youngs_modulus = r.attr_double("/material", "youngs_modulus");
  g.material.poisson_ratio = r.attr_double("/material", "poisson_ratio");
  validate_material(g.material, path);
  g.method = r.attr_string("/greens", "method");
  g.columns = r.attr_string("/greens", "columns");
  g.discretisation = r.attr_string("/greens", "discretisation");
  g.float32 = r.attr_string("/greens", "precision") == "float32";
  g.rcond_1 = r.attr_double("/greens", "rcond_1");
  if (r.has_attr("/greens", "rim_change")) {
    g.rim_change = r.attr_double("/greens", "rim_change");
    g.rim_vertices = r.attr_int("/greens", "rim_vertices");
    if (std::isnan(g.rim_change) || g.rim_change < 0 || g.rim_vertices < 0)
      throw Error(
          fmt::format("{}: /greens rim_change {} or rim_vertices {} is invalid", path, g.rim_change, g.rim_vertices));
  }
  g.num_free = r.attr_int("/greens", "num_free");
  g.row_vertices = r.read_shape<std::int32_t>("/greens/row_vertices", {static_cast<std::uint64_t>(n)});
  if (g.row_vertices != domain_row_order(*g.mesh.support) || g.num_free != g.mesh.support->num_free())
    throw Error(fmt::format("{}: /greens/row_vertices is not the domain order of /support", path));
  g.column_vertices = r.read<std::int32_t>("/greens/column_vertices");
  for (auto v : g.column_vertices)
    if (v < 0 || v >= n) throw Error(fmt::format("{}: /greens/column_vertices holds vertex {} of {}", path, v, n));
  const auto area = r.read_shape<double>("/greens/nodal_area", {static_cast<std::uint64_t>(n)});
  g.nodal_area = Eigen::Map<const Eigen::VectorXd>(area.data(), n);
  const std::int64_t c = static_cast<std::int64_t>(g.column_vertices.size());
  const int L = g.mesh.mesh.levels;
  g.level = L;
  if (r.has_attr("/greens", "level")) {
    const std::int64_t level = r.attr_int("/greens", "level");
    if (level < 0 || level >= L)
      throw Error(
          fmt::format("{}: /greens level is {}, outside 0..{} (levels below the finest, {})", path, level, L - 1, L));
    g.level = static_cast<int>(level);
    try {
      g.filter = hierarchical_filter_from_string(r.attr_string("/greens", "filter"));
    } catch (const Error& e) {
      throw Error(fmt::format("{}: /greens filter: {}", path, e.what()));
    }
    // Hierarchical columns belong to the level-l free vertices K(l) ∩ Λp, ascending.
    std::vector<std::int32_t> expected;
    for (std::int32_t v : g.mesh.support->free_domain())
      if (v < g.mesh.mesh.level_count[static_cast<std::size_t>(level)]) expected.push_back(v);
    if (g.column_vertices != expected)
      throw Error(fmt::format("{}: /greens/column_vertices are not the {} free vertices of level {}", path,
                              expected.size(), level));
  }
  if (r.exists(error_estimate_group)) {
    g.error_estimate = read_error_estimate(r);
    if (g.error_estimate->level != L)
      throw Error(fmt::format("{}: {} is of level {}, the mesh's finest is {}", path, error_estimate_group,
                              g.error_estimate->level, L));
  }
  if (r.exists("/greens/xi") || xi_required) {
    const h5::Dims xdims = r.dims("/greens/xi");
    if (xdims.size() != 2 || xdims[0] != static_cast<std::uint64_t>(3 * c) ||
        xdims[1] != static_cast<std::uint64_t>(3 * n))
      throw Error(fmt::format("{}: /greens/xi must have shape ({}, {})", path, 3 * c, 3 * n));
    if (read_xi) g.xi = read_columns(r, "/greens/xi", 3 * n, 3 * c);
  }
  if (r.exists("/greens/body_force")) {
    g.body_force = read_columns(r, "/greens/body_force", 3 * n, 3);
    const auto o = r.read_shape<double>("/greens/body_force_origin", {3});
    g.body_force_origin = Eigen::Vector3d(o[0], o[1], o[2]);
  }
  if (r.exists("/greens/responses")) {
    const h5::Dims d = r.dims("/greens/responses");
    if (d.size() != 2 || d[1] != static_cast<std::uint64_t>(3 * n))
      throw Error(fmt::format("{}: /greens/responses must have {} columns", path, 3 * n));
    g.responses = read_columns(r, "/greens/responses", 3 * n, static_cast<std::int64_t>(d[0]));
  }
  return g;
}

void write_greens_file(const std::string& path, const GreensFile& g, h5::Provenance provenance) {
  provenance.format = greens_format;
  provenance.version = greens_format_version;
  h5::Writer w(path);
  w.write_provenance(provenance);
  write_greens_groups(w, g, true);
  w.commit();
}

GreensFile read_greens_file(const std::string& path, bool read_xi) {
  h5::Reader r(path);
  r.require_format(greens_format, greens_format_version);
  return read_greens_groups(r, read_xi, true);
}

}  // namespace gf::formats
