#include "gf/fem/tet_mesh.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <numbers>
#include <set>
#include <string>
#include <utility>

#include <fmt/core.h>
#include <Eigen/Geometry>

#include "gf/core/error.h"
#include "gf/core/log.h"

#ifdef TETLIBRARY
#include <tetgen.h>
#endif

namespace gf {

namespace {

// TetGen prints to stdout (printf), which is the data channel of gf tools (-o -): its output is
// captured in a temporary file while it runs, and passed on in messages.
class StdoutCapture {
 public:
  StdoutCapture() {
    std::fflush(stdout);
    file_ = std::tmpfile();
    saved_ = file_ ? dup(STDOUT_FILENO) : -1;
    if (saved_ >= 0) dup2(fileno(file_), STDOUT_FILENO);
  }
  ~StdoutCapture() { finish(); }
  std::string finish() {
    std::string text;
    if (saved_ < 0) return text;
    std::fflush(stdout);
    dup2(saved_, STDOUT_FILENO);
    close(saved_);
    saved_ = -1;
    std::rewind(file_);
    char buf[4096];
    std::size_t got;
    while ((got = std::fread(buf, 1, sizeof buf, file_)) > 0 && text.size() < (1u << 16)) text.append(buf, got);
    std::fclose(file_);
    file_ = nullptr;
    return text;
  }

 private:
  std::FILE* file_ = nullptr;
  int saved_ = -1;
};

std::string trim_lines(const std::string& text) {
  std::string out;
  std::size_t start = 0;
  int lines = 0;
  while (start < text.size() && lines < 12) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(start, end - start);
    while (!line.empty() && (line.back() == ' ' || line.back() == '\r')) line.pop_back();
    if (!line.empty()) {
      out += (out.empty() ? "" : "; ") + line;
      ++lines;
    }
    start = end + 1;
  }
  return out;
}

// TetGen 1.5's terminatetetgen() codes (tetgen.h).
std::string tetgen_code_message(int code) {
  switch (code) {
    case 1:
      return "out of memory";
    case 2:
      return "internal error";
    case 3:
      return "a self-intersection was detected";
    case 4:
      return "a very small input feature size was detected";
    case 5:
      return "two very close input facets were detected";
    case 10:
      return "an input error was detected";
    default:
      return fmt::format("error code {}", code);
  }
}

double tet_volume(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                  const Eigen::Vector3d& d) {
  return (b - a).cross(c - a).dot(d - a) / 6.0;
}

std::array<int, 3> sorted3(int a, int b, int c) {
  std::array<int, 3> t{a, b, c};
  std::sort(t.begin(), t.end());
  return t;
}

// The boundary faces of the tetrahedra (faces used once) must be exactly the input triangles.
void check_boundary(const TetMesh& m, const std::string& name) {
  std::map<std::array<int, 3>, int> count;
  static constexpr int face_of[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  for (int e = 0; e < m.num_tets(); ++e)
    for (const auto& f : face_of) ++count[sorted3(m.tets(e, f[0]), m.tets(e, f[1]), m.tets(e, f[2]))];
  std::int64_t boundary = 0;
  for (const auto& [face, c] : count) {
    if (c > 2) throw Error(fmt::format("{}: TetGen's mesh has a face shared by {} tetrahedra", name, c));
    if (c == 1) ++boundary;
  }
  for (int f = 0; f < m.surface_faces.rows(); ++f) {
    const auto it = count.find(sorted3(m.surface_faces(f, 0), m.surface_faces(f, 1), m.surface_faces(f, 2)));
    if (it == count.end() || it->second != 1)
      throw Error(
          fmt::format("{}: TetGen did not keep surface triangle {} as a boundary face of the tetrahedra", name, f));
  }
  if (boundary != m.surface_faces.rows())
    throw Error(
        fmt::format("{}: the tetrahedra have {} boundary faces, the surface {} triangles (TetGen changed the "
                    "surface)",
                    name, boundary, m.surface_faces.rows()));
}

}  // namespace

void validate_tet_options(const TetMeshOptions& o, const std::string& source) {
  if (!std::isfinite(o.radius_edge_ratio) || o.radius_edge_ratio < 1.0)
    throw UsageError(
        fmt::format("{}: the radius-edge ratio bound must be a number >= 1 (TetGen -q; 1.5 is a good "
                    "value, smaller may not terminate), not {}",
                    source, o.radius_edge_ratio));
  if (o.max_volume && (!std::isfinite(*o.max_volume) || *o.max_volume < 0))
    throw UsageError(
        fmt::format("{}: the maximum tetrahedron volume must be >= 0 (0: no bound), not {}", source, *o.max_volume));
  if (!o.max_volume && (!std::isfinite(o.volume_factor) || o.volume_factor <= 0))
    throw UsageError(
        fmt::format("{}: the automatic volume bound's factor must be > 0, not {}", source, o.volume_factor));
  if (o.order != 1 && o.order != 2)
    throw UsageError(
        fmt::format("{}: the tetrahedron order must be 1 (linear) or 2 (quadratic), not {}", source, o.order));
}

std::string tetgen_switches(const TetMeshOptions& o) {
  // p: piecewise linear complex (the surface), Y: no Steiner points on the surface, z: 0-based
  // output, Q: quiet, q: quality bound, a: volume bound.
  if (!o.max_volume) throw Error("tetgen_switches: the automatic volume bound is not resolved (resolve_tet_options)");
  std::string s = fmt::format("pYzQq{:.6g}", o.radius_edge_ratio);
  if (*o.max_volume > 0) s += fmt::format("a{:.6g}", *o.max_volume);
  return s;
}

double mean_edge_length(const TriMesh& surface) {
  std::set<std::pair<int, int>> edges;
  double sum = 0;
  for (int f = 0; f < surface.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = surface.F(f, k), b = surface.F(f, (k + 1) % 3);
      if (edges.insert(std::minmax(a, b)).second) sum += (surface.V.row(a) - surface.V.row(b)).norm();
    }
  return edges.empty() ? 0.0 : sum / static_cast<double>(edges.size());
}

double regular_tet_volume(double edge) { return edge * edge * edge / (6.0 * std::sqrt(2.0)); }

TetMeshOptions resolve_tet_options(const TetMeshOptions& options, const TriMesh& surface) {
  validate_tet_options(options);
  TetMeshOptions o = options;
  // Rounded as the switches print it, so that the record and TetGen's -a hold the same number.
  if (!o.max_volume)
    o.max_volume = std::stod(fmt::format("{:.6g}", o.volume_factor * regular_tet_volume(mean_edge_length(surface))));
  return o;
}

TetMesh tetrahedralise(const TriMesh& surface, const TetMeshOptions& options, const std::string& name) {
  validate_tet_options(options);
  const int n = surface.num_vertices(), nf = surface.num_faces();
  if (n < 4 || nf < 4) throw Error(fmt::format("{}: a closed surface needs at least 4 vertices and 4 triangles", name));
  if (!surface.V.allFinite()) throw Error(fmt::format("{}: a vertex position is not finite", name));
  for (int f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (surface.F(f, k) < 0 || surface.F(f, k) >= n)
        throw Error(fmt::format("{}: triangle {} names vertex {} of {}", name, f, surface.F(f, k), n));
#ifndef TETLIBRARY
  (void)options;
  throw Error(
      fmt::format("{}: libgf was built without TetGen (libtet); the finite element backend is unavailable", name));
#else
  static std::mutex tetgen_mutex;  // TetGen is not re-entrant, and the stdout capture is process-wide
  std::lock_guard<std::mutex> lock(tetgen_mutex);
  tetgenio in, out;
  in.firstnumber = 0;
  in.numberofpoints = n;
  in.pointlist = new REAL[3 * static_cast<std::size_t>(n)];
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) in.pointlist[3 * i + k] = surface.V(i, k);
  in.numberoffacets = nf;
  in.facetlist = new tetgenio::facet[static_cast<std::size_t>(nf)];
  in.facetmarkerlist = new int[static_cast<std::size_t>(nf)];
  for (int f = 0; f < nf; ++f) {
    tetgenio::facet& fa = in.facetlist[f];
    fa.numberofpolygons = 1;
    fa.polygonlist = new tetgenio::polygon[1];
    fa.numberofholes = 0;
    fa.holelist = nullptr;
    fa.polygonlist[0].numberofvertices = 3;
    fa.polygonlist[0].vertexlist = new int[3];
    for (int k = 0; k < 3; ++k) fa.polygonlist[0].vertexlist[k] = surface.F(f, k);
    in.facetmarkerlist[f] = 1;
  }
  // Self-intersections first (TetGen -d: detection only): meshing a self-intersecting surface
  // can trip an assertion inside TetGen (an abort) instead of its error exit.
  {
    tetgenio found;
    char detect[] = "pdzQ";
    StdoutCapture capture;
    try {
      tetrahedralize(detect, &in, &found);
    } catch (int code) {
      const std::string printed = trim_lines(capture.finish());
      throw Error(fmt::format("{}: TetGen cannot tetrahedralise the surface: {}{}{}", name, tetgen_code_message(code),
                              printed.empty() ? "" : ". TetGen says: ", printed));
    }
    capture.finish();
    if (found.numberoftrifaces > 0) {
      std::map<std::array<int, 3>, int> face_index;
      for (int f = 0; f < nf; ++f) face_index[sorted3(surface.F(f, 0), surface.F(f, 1), surface.F(f, 2))] = f;
      std::string examples;
      for (int k = 0; k < std::min(found.numberoftrifaces, 6); ++k) {
        const int* t = found.trifacelist + 3 * k;
        const auto it = face_index.find(sorted3(t[0], t[1], t[2]));
        examples += fmt::format("{}{}", k ? ", " : "", it == face_index.end() ? -1 : it->second);
      }
      throw Error(
          fmt::format("{}: TetGen cannot tetrahedralise the surface: a self-intersection was detected: {} "
                      "triangles intersect others (triangles {}{}); the surface must not touch itself",
                      name, found.numberoftrifaces, examples, found.numberoftrifaces > 6 ? ", ..." : ""));
    }
  }
  const std::string switches = tetgen_switches(resolve_tet_options(options, surface));
  std::vector<char> sw(switches.begin(), switches.end());
  sw.push_back('\0');
  std::string printed;
  {
    StdoutCapture capture;
    try {
      tetrahedralize(sw.data(), &in, &out);
    } catch (int code) {
      printed = capture.finish();
      const std::string detail_text = trim_lines(printed);
      throw Error(fmt::format("{}: TetGen cannot tetrahedralise the surface: {}{}{}", name, tetgen_code_message(code),
                              detail_text.empty() ? "" : ". TetGen says: ", detail_text));
    } catch (const std::bad_alloc&) {
      capture.finish();
      throw Error(fmt::format("{}: TetGen ran out of memory", name));
    }
    printed = capture.finish();
  }
  if (!printed.empty()) detail("TetGen: {}", trim_lines(printed));

  TetMesh m;
  m.order = 1;
  m.num_surface_vertices = n;
  const int np = out.numberofpoints, nt = out.numberoftetrahedra;
  if (np < n || nt < 1 || out.numberofcorners != 4 || out.firstnumber != 0)
    throw Error(
        fmt::format("{}: TetGen returned {} points and {} tetrahedra for a surface of {} vertices", name, np, nt, n));
  m.num_corner_nodes = np;
  m.nodes.resize(np, 3);
  for (int i = 0; i < np; ++i)
    for (int k = 0; k < 3; ++k) m.nodes(i, k) = out.pointlist[3 * static_cast<std::size_t>(i) + k];
  for (int i = 0; i < n; ++i)
    if (m.nodes.row(i) != surface.V.row(i))
      throw Error(fmt::format("{}: TetGen moved or reordered surface vertex {}", name, i));
  m.tets.resize(nt, 4);
  for (int e = 0; e < nt; ++e) {
    std::array<int, 4> t;
    for (int k = 0; k < 4; ++k) {
      t[k] = out.tetrahedronlist[4 * static_cast<std::size_t>(e) + k];
      if (t[k] < 0 || t[k] >= np) throw Error(fmt::format("{}: TetGen's tetrahedron {} names point {}", name, e, t[k]));
    }
    const double v = tet_volume(m.nodes.row(t[0]), m.nodes.row(t[1]), m.nodes.row(t[2]), m.nodes.row(t[3]));
    if (v == 0) throw Error(fmt::format("{}: TetGen's tetrahedron {} has zero volume", name, e));
    if (v < 0) std::swap(t[1], t[2]);
    for (int k = 0; k < 4; ++k) m.tets(e, k) = t[k];
  }
  m.surface_faces = surface.F;
  check_boundary(m, name);
  const TetMeshOptions& o = options;
  if (o.order == 2) return make_quadratic(m);
  return m;
#endif
}

TetMesh make_quadratic(const TetMesh& linear) {
  if (linear.order != 1 || linear.nodes_per_tet() != 4) throw Error("make_quadratic: the mesh is not linear");
  TetMesh m;
  m.order = 2;
  m.num_surface_vertices = linear.num_surface_vertices;
  m.num_corner_nodes = linear.num_nodes();
  m.surface_faces = linear.surface_faces;
  std::vector<Eigen::RowVector3d> extra;
  std::map<std::pair<int, int>, int> midside;
  auto mid = [&](int a, int b) {
    const auto key = std::minmax(a, b);
    const auto it = midside.find(key);
    if (it != midside.end()) return it->second;
    const int id = linear.num_nodes() + static_cast<int>(extra.size());
    extra.push_back(0.5 * (linear.nodes.row(a) + linear.nodes.row(b)));
    midside.emplace(key, id);
    return id;
  };
  static constexpr int edge[6][2] = {{0, 1}, {1, 2}, {2, 0}, {0, 3}, {1, 3}, {2, 3}};
  m.tets.resize(linear.num_tets(), 10);
  for (int e = 0; e < linear.num_tets(); ++e) {
    for (int k = 0; k < 4; ++k) m.tets(e, k) = linear.tets(e, k);
    for (int k = 0; k < 6; ++k) m.tets(e, 4 + k) = mid(linear.tets(e, edge[k][0]), linear.tets(e, edge[k][1]));
  }
  m.nodes.resize(linear.num_nodes() + static_cast<Eigen::Index>(extra.size()), 3);
  m.nodes.topRows(linear.num_nodes()) = linear.nodes;
  for (std::size_t i = 0; i < extra.size(); ++i)
    m.nodes.row(linear.num_nodes() + static_cast<Eigen::Index>(i)) = extra[i];
  m.surface_face_mid.resize(static_cast<std::size_t>(m.surface_faces.rows()));
  for (int f = 0; f < m.surface_faces.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const auto it = midside.find(std::minmax(m.surface_faces(f, k), m.surface_faces(f, (k + 1) % 3)));
      if (it == midside.end())
        throw Error(fmt::format("make_quadratic: surface edge of triangle {} is not a tetrahedron edge", f));
      m.surface_face_mid[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] = it->second;
    }
  return m;
}

TetQuality tet_quality(const TetMesh& m) {
  TetQuality q;
  q.min_dihedral_degrees = 180;
  q.min_volume = INFINITY;
  static constexpr int face_of[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  for (int e = 0; e < m.num_tets(); ++e) {
    Eigen::Vector3d x[4];
    for (int k = 0; k < 4; ++k) x[k] = m.nodes.row(m.tets(e, k)).transpose();
    const double v = tet_volume(x[0], x[1], x[2], x[3]);
    q.total_volume += v;
    q.min_volume = std::min(q.min_volume, v);
    q.max_volume = std::max(q.max_volume, v);
    // Circumcentre c: 2 (x_k - x_0) . c' = |x_k - x_0|², c' = c - x_0.
    Eigen::Matrix3d A;
    Eigen::Vector3d b;
    double shortest = INFINITY;
    for (int k = 1; k < 4; ++k) {
      A.row(k - 1) = 2 * (x[k] - x[0]).transpose();
      b[k - 1] = (x[k] - x[0]).squaredNorm();
    }
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) shortest = std::min(shortest, (x[i] - x[j]).norm());
    const double radius = A.fullPivLu().solve(b).norm();
    q.max_radius_edge_ratio = std::max(q.max_radius_edge_ratio, radius / shortest);
    // Outward face normals; the dihedral angle at the edge shared by faces k and l is π minus the
    // angle between their outward normals.
    Eigen::Vector3d normal[4];
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector3d a = x[face_of[k][0]], bb = x[face_of[k][1]], c = x[face_of[k][2]];
      normal[k] = (bb - a).cross(c - a).normalized();
    }
    for (int k = 0; k < 4; ++k)
      for (int l = k + 1; l < 4; ++l) {
        const double cosine = std::clamp(normal[k].dot(normal[l]), -1.0, 1.0);
        q.min_dihedral_degrees = std::min(q.min_dihedral_degrees, 180.0 - std::acos(cosine) * 180.0 / std::numbers::pi);
      }
  }
  if (m.num_tets() == 0) q.min_volume = 0;
  return q;
}

}  // namespace gf
