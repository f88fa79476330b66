#include "gf/mesh_io.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <cctype>
#include <filesystem>
#include <sstream>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/OFF.h>
#include <CGAL/IO/PLY.h>
#include <CGAL/IO/STL.h>
#include <fmt/core.h>

#include "gf/atomic_file.h"
#include "gf/error.h"

namespace gf {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// CRLF -> LF, CR -> LF, tab -> space: CGAL's OBJ reader splits face records on single spaces.
std::string normalise_text(const std::string& in) {
  std::string out;
  out.reserve(in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    const char c = in[i];
    if (c == '\r') {
      if (i + 1 < in.size() && in[i + 1] == '\n') continue;
      out += '\n';
    } else if (c == '\t') {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out;
}

// OBJ is parsed here rather than by CGAL's reader, for what real files need: line-numbered
// messages, nan/inf detected as such (CGAL's reader stops at them and reports nothing useful),
// tab-separated `f v/vt/vn` records, and statements that do not change the surface (l, p, vt, vn,
// groups, materials) skipped. Only `v` and `f` records matter.
PolygonSoup parse_obj(const std::string& text, const std::string& name) {
  static const char* const ignored[] = {"vt", "vn", "vp", "l", "p", "o", "g", "s", "usemtl", "mtllib", "bevel",
                                        "lod", "ctech", "c_interp", "d_interp", "usemap", "stech", "shadow_obj",
                                        "trace_obj", "cstype", "deg", "step", "bmat", "con", "curv", "curv2",
                                        "surf", "parm", "trim", "hole", "scrv", "sp", "end", "bsp", "bzp", "cdc",
                                        "cdp", "res", "maplib", "call", "csh"};
  PolygonSoup soup;
  std::size_t line_no = 0, pos = 0;
  while (pos < text.size()) {
    const std::size_t eol = std::min(text.find('\n', pos), text.size());
    const std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    std::istringstream ls(line);
    std::string tag;
    if (!(ls >> tag) || tag[0] == '#') continue;
    if (tag == "v") {
      std::array<double, 3> p{};
      for (int d = 0; d < 3; ++d) {
        std::string tok;
        if (!(ls >> tok))
          throw Error(fmt::format("{}:{}: vertex record has fewer than 3 coordinates", name, line_no));
        char* end = nullptr;
        p[d] = std::strtod(tok.c_str(), &end);
        if (end == tok.c_str() || *end != '\0')
          throw Error(fmt::format("{}:{}: '{}' is not a number", name, line_no, tok));
      }
      soup.points.push_back(p);
    } else if (tag == "f") {
      std::vector<std::size_t> poly;
      std::string tok;
      while (ls >> tok) {
        char* end = nullptr;
        const long idx = std::strtol(tok.c_str(), &end, 10);
        if (end == tok.c_str() || (*end != '\0' && *end != '/'))
          throw Error(fmt::format("{}:{}: '{}' is not a vertex reference", name, line_no, tok));
        const long n = static_cast<long>(soup.points.size());
        const long resolved = idx > 0 ? idx - 1 : n + idx;  // negative: relative to the last vertex
        if (idx == 0 || resolved < 0)
          throw Error(fmt::format("{}:{}: face refers to vertex {}, which does not exist", name, line_no, idx));
        poly.push_back(static_cast<std::size_t>(resolved));
      }
      if (poly.size() < 3)
        throw Error(fmt::format("{}:{}: face record has {} vertices", name, line_no, poly.size()));
      soup.polygons.push_back(std::move(poly));
    } else if (std::find(std::begin(ignored), std::end(ignored), tag) == std::end(ignored)) {
      throw Error(fmt::format("{}:{}: '{}' is not an OBJ statement (not an OBJ file?)", name, line_no,
                              tag.size() > 20 ? tag.substr(0, 20) + "..." : tag));
    }
  }
  return soup;
}

bool looks_binary_stl(const std::string& b) {
  if (b.size() < 84) return false;
  std::uint32_t n = 0;
  std::memcpy(&n, b.data() + 80, 4);
  return b.size() == 84 + 50ull * n;
}

}  // namespace

MeshFormat mesh_format_from_name(const std::string& name) {
  const std::string ext = lower(std::filesystem::path(name).extension().string());
  if (ext == ".obj") return MeshFormat::obj;
  if (ext == ".off") return MeshFormat::off;
  if (ext == ".ply") return MeshFormat::ply;
  if (ext == ".stl") return MeshFormat::stl;
  throw Error(fmt::format("{}: unknown mesh format '{}' (expected .obj, .off, .ply or .stl)", name, ext));
}

MeshFormat sniff_mesh_format(const std::string& b) {
  std::size_t p = b.find_first_not_of(" \t\r\n");
  const std::string head = p == std::string::npos ? "" : lower(b.substr(p, 5));
  if (head.rfind("ply", 0) == 0) return MeshFormat::ply;
  if (head.rfind("off", 0) == 0 || head.rfind("coff", 0) == 0 || head.rfind("noff", 0) == 0) return MeshFormat::off;
  if (head.rfind("solid", 0) == 0 || looks_binary_stl(b)) return MeshFormat::stl;
  return MeshFormat::obj;
}

PolygonSoup parse_polygon_soup(const std::string& bytes, const std::string& name) {
  if (bytes.empty()) throw Error(fmt::format("{}: empty file", name));
  const MeshFormat format = name == "-" ? sniff_mesh_format(bytes) : mesh_format_from_name(name);
  std::vector<Point> points;
  std::vector<std::vector<std::size_t>> polygons;
  bool ok = false;
  try {
    switch (format) {
      case MeshFormat::obj: {
        PolygonSoup soup = parse_obj(normalise_text(bytes), name);
        if (soup.points.empty()) throw Error(fmt::format("{}: no vertices found", name));
        if (soup.polygons.empty()) throw Error(fmt::format("{}: no faces found", name));
        for (std::size_t f = 0; f < soup.polygons.size(); ++f)
          for (std::size_t v : soup.polygons[f])
            if (v >= soup.points.size())
              throw Error(fmt::format("{}: face {} refers to vertex {}, but the file has {} vertices", name, f + 1,
                                      v + 1, soup.points.size()));
        return soup;
      }
      case MeshFormat::off: {
        std::istringstream is(normalise_text(bytes));
        ok = CGAL::IO::read_OFF(is, points, polygons);
        break;
      }
      case MeshFormat::ply: {
        const bool ascii = bytes.substr(0, 512).find("format ascii") != std::string::npos;
        std::istringstream is(ascii ? normalise_text(bytes) : bytes, std::ios::in | std::ios::binary);
        ok = CGAL::IO::read_PLY(is, points, polygons);
        break;
      }
      case MeshFormat::stl: {
        std::istringstream is(bytes, std::ios::in | std::ios::binary);
        std::vector<std::array<std::size_t, 3>> tris;
        ok = CGAL::IO::read_STL(is, points, tris);
        for (const auto& t : tris) polygons.push_back({t[0], t[1], t[2]});
        break;
      }
    }
  } catch (const std::exception& e) {
    throw Error(fmt::format("{}: cannot parse mesh: {}", name, e.what()));
  }
  if (!ok || points.empty() || polygons.empty()) {
    if (points.empty() && polygons.empty())
      throw Error(fmt::format("{}: no vertices or faces found (not a mesh, or an empty one)", name));
    if (polygons.empty()) throw Error(fmt::format("{}: no faces found", name));
    throw Error(fmt::format("{}: cannot parse mesh (malformed {} file)", name,
                            format == MeshFormat::obj   ? "OBJ"
                            : format == MeshFormat::off ? "OFF"
                            : format == MeshFormat::ply ? "PLY"
                                                        : "STL"));
  }
  PolygonSoup soup;
  soup.points.reserve(points.size());
  for (const auto& p : points) soup.points.push_back({p.x(), p.y(), p.z()});
  soup.polygons = std::move(polygons);
  for (std::size_t f = 0; f < soup.polygons.size(); ++f)
    for (std::size_t v : soup.polygons[f])
      if (v >= soup.points.size())
        throw Error(fmt::format("{}: face {} refers to vertex {}, but the file has {} vertices", name, f + 1,
                                v + 1, soup.points.size()));
  return soup;
}

PolygonSoup read_polygon_soup(const std::string& path) { return parse_polygon_soup(read_file_bytes(path), path); }

std::string format_mesh(const TriMesh& mesh, MeshFormat format) {
  std::string out;
  auto num = [](double x) { return fmt::format("{:.17g}", x); };
  switch (format) {
    case MeshFormat::obj:
      out += fmt::format("# gf mesh: {} vertices, {} faces\n", mesh.num_vertices(), mesh.num_faces());
      for (int i = 0; i < mesh.num_vertices(); ++i)
        out += fmt::format("v {} {} {}\n", num(mesh.V(i, 0)), num(mesh.V(i, 1)), num(mesh.V(i, 2)));
      for (int f = 0; f < mesh.num_faces(); ++f)
        out += fmt::format("f {} {} {}\n", mesh.F(f, 0) + 1, mesh.F(f, 1) + 1, mesh.F(f, 2) + 1);
      break;
    case MeshFormat::off:
      out += fmt::format("OFF\n{} {} 0\n", mesh.num_vertices(), mesh.num_faces());
      for (int i = 0; i < mesh.num_vertices(); ++i)
        out += fmt::format("{} {} {}\n", num(mesh.V(i, 0)), num(mesh.V(i, 1)), num(mesh.V(i, 2)));
      for (int f = 0; f < mesh.num_faces(); ++f)
        out += fmt::format("3 {} {} {}\n", mesh.F(f, 0), mesh.F(f, 1), mesh.F(f, 2));
      break;
    case MeshFormat::ply:
      out += fmt::format(
          "ply\nformat ascii 1.0\ncomment gf mesh\nelement vertex {}\nproperty double x\nproperty double y\n"
          "property double z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
          mesh.num_vertices(), mesh.num_faces());
      for (int i = 0; i < mesh.num_vertices(); ++i)
        out += fmt::format("{} {} {}\n", num(mesh.V(i, 0)), num(mesh.V(i, 1)), num(mesh.V(i, 2)));
      for (int f = 0; f < mesh.num_faces(); ++f)
        out += fmt::format("3 {} {} {}\n", mesh.F(f, 0), mesh.F(f, 1), mesh.F(f, 2));
      break;
    case MeshFormat::stl:
      out += "solid gf\n";
      for (int f = 0; f < mesh.num_faces(); ++f) {
        const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
        Eigen::Vector3d n = (b - a).cross(c - a);
        if (n.norm() > 0) n.normalize();
        out += fmt::format("facet normal {} {} {}\n outer loop\n", num(n.x()), num(n.y()), num(n.z()));
        for (const auto* p : {&a, &b, &c})
          out += fmt::format("  vertex {} {} {}\n", num(p->x()), num(p->y()), num(p->z()));
        out += " endloop\nendfacet\n";
      }
      out += "endsolid gf\n";
      break;
  }
  return out;
}

void write_mesh(const std::string& path, const TriMesh& mesh) {
  const MeshFormat format = path == "-" ? MeshFormat::obj : mesh_format_from_name(path);
  write_file_atomic(path, format_mesh(mesh, format));
}

}  // namespace gf
