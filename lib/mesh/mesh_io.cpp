#include "gf/mesh/mesh_io.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/PLY.h>
#include <CGAL/IO/STL.h>
#include <fmt/core.h>

#include "gf/core/atomic_file.h"
#include "gf/core/error.h"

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
  static const char* const ignored[] = {"vt",       "vn",     "vp",     "l",          "p",         "o",      "g",
                                        "s",        "usemtl", "mtllib", "bevel",      "lod",       "ctech",  "c_interp",
                                        "d_interp", "usemap", "stech",  "shadow_obj", "trace_obj", "cstype", "deg",
                                        "step",     "bmat",   "con",    "curv",       "curv2",     "surf",   "parm",
                                        "trim",     "hole",   "scrv",   "sp",         "end",       "bsp",    "bzp",
                                        "cdc",      "cdp",    "res",    "maplib",     "call",      "csh"};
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
        if (!(ls >> tok)) throw Error(fmt::format("{}:{}: vertex record has fewer than 3 coordinates", name, line_no));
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
      if (poly.size() < 3) throw Error(fmt::format("{}:{}: face record has {} vertices", name, line_no, poly.size()));
      soup.polygons.push_back(std::move(poly));
    } else if (std::find(std::begin(ignored), std::end(ignored), tag) == std::end(ignored)) {
      throw Error(fmt::format("{}:{}: '{}' is not an OBJ statement (not an OBJ file?)", name, line_no,
                              tag.size() > 20 ? tag.substr(0, 20) + "..." : tag));
    }
  }
  return soup;
}

// ASCII OFF is parsed here too: CGAL's OFF reader reads past its buffers on malformed colour
// fields (found by fuzz/fuzz_mesh_off). Line by line, as every writer lays OFF out: the header
// keyword ([ST][C][N]OFF, optional; the counts may follow it on the same line), the counts
// "V F [E]", V vertex lines (the first three numbers: normals, colours and texture coordinates
// after them are ignored), F face lines "k i_1 ... i_k [colour]" with 0-based indices. '#' starts
// a comment, blank lines are skipped. Binary and higher-dimensional OFF are refused.
// A token as a message shows it: at most 20 characters, control and non-ASCII bytes as \xNN.
std::string shown(const std::string& t) {
  std::string out;
  for (std::size_t i = 0; i < t.size() && i < 20; ++i) {
    const unsigned char c = static_cast<unsigned char>(t[i]);
    out += c >= 0x20 && c < 0x7f ? std::string(1, static_cast<char>(c)) : fmt::format("\\x{:02x}", c);
  }
  return t.size() > 20 ? out + "..." : out;
}

PolygonSoup parse_off(const std::string& text, const std::string& name) {
  PolygonSoup soup;
  std::size_t line_no = 0, pos = 0;
  std::vector<std::string> tok;
  auto next_line = [&] {
    while (pos < text.size()) {
      const std::size_t eol = std::min(text.find('\n', pos), text.size());
      std::string line = text.substr(pos, eol - pos);
      pos = eol + 1;
      ++line_no;
      const std::size_t hash = line.find('#');
      if (hash != std::string::npos) line.resize(hash);
      std::istringstream ls(line);
      tok.clear();
      for (std::string t; ls >> t;) tok.push_back(t);
      if (!tok.empty()) return true;
    }
    return false;
  };
  auto count = [&](const std::string& t, const char* what) {
    char* end = nullptr;
    const unsigned long long v = std::strtoull(t.c_str(), &end, 10);
    if (t.empty() || t[0] == '-' || t[0] == '+' || *end != '\0' || v > (1ull << 40))
      throw Error(fmt::format("{}:{}: '{}' is not a {}", name, line_no, shown(t), what));
    return static_cast<std::size_t>(v);
  };
  if (!next_line()) throw Error(fmt::format("{}: no OFF header or counts", name));
  std::size_t first = 0;
  const std::string& h = tok[0];
  if (h.size() >= 3 && h.compare(h.size() - 3, 3, "OFF") == 0) {
    const std::string prefix = h.substr(0, h.size() - 3);
    for (char ch : prefix) {
      if (ch == '4' || ch == 'n')
        throw Error(fmt::format("{}:{}: '{}': only 3-D OFF files are supported", name, line_no, h));
      if (std::string("STCN").find(ch) == std::string::npos)
        throw Error(fmt::format("{}:{}: '{}' is not an OFF header", name, line_no, shown(h)));
    }
    if (tok.size() > 1 && tok[1] == "BINARY")
      throw Error(fmt::format("{}: binary OFF is not supported (convert it to ASCII OFF, PLY or STL)", name));
    first = 1;
  }
  if (first == 1) {
    if (tok.size() > 1)
      tok.erase(tok.begin());
    else if (!next_line())
      throw Error(fmt::format("{}: no vertex and face counts after the OFF header", name));
  }
  if (first == 0 && (tok[0].empty() || !std::isdigit(static_cast<unsigned char>(tok[0][0]))))
    throw Error(fmt::format("{}:{}: not an OFF file (no OFF header, and '{}' is not a vertex count)", name, line_no,
                            shown(tok[0])));
  if (tok.size() < 2)
    throw Error(fmt::format("{}:{}: the counts line needs the numbers of vertices and faces", name, line_no));
  const std::size_t nv = count(tok[0], "vertex count"), nf = count(tok[1], "face count");
  for (std::size_t i = 0; i < nv; ++i) {
    if (!next_line()) throw Error(fmt::format("{}: the file ends after {} of its {} vertices", name, i, nv));
    if (tok.size() < 3) throw Error(fmt::format("{}:{}: vertex line has fewer than 3 coordinates", name, line_no));
    std::array<double, 3> p{};
    for (int d = 0; d < 3; ++d) {
      char* end = nullptr;
      p[d] = std::strtod(tok[d].c_str(), &end);
      if (end == tok[d].c_str() || *end != '\0')
        throw Error(fmt::format("{}:{}: '{}' is not a number", name, line_no, shown(tok[d])));
    }
    soup.points.push_back(p);
  }
  for (std::size_t f = 0; f < nf; ++f) {
    if (!next_line()) throw Error(fmt::format("{}: the file ends after {} of its {} faces", name, f, nf));
    const std::size_t k = count(tok[0], "vertex count of a face");
    if (k < 3) throw Error(fmt::format("{}:{}: face record has {} vertices", name, line_no, k));
    if (tok.size() < k + 1)
      throw Error(fmt::format("{}:{}: face record lists fewer than its {} vertices", name, line_no, k));
    std::vector<std::size_t> poly(k);
    for (std::size_t j = 0; j < k; ++j) poly[j] = count(tok[j + 1], "vertex index");
    soup.polygons.push_back(std::move(poly));
  }
  return soup;
}

// CGAL's PLY reader trusts the header (a 'property' line before any 'element' line indexes an
// empty list: found by fuzz/fuzz_mesh_ply), so the header is checked here first: 'ply', a
// 'format' line (ascii, binary_little_endian or binary_big_endian), 'element NAME COUNT' before
// its 'property TYPE NAME' or 'property list TYPE TYPE NAME' lines with known types, comments,
// 'end_header'; and the counts against the bytes after the header (an item takes one at least).
// CGAL also reads the properties it uses with the types it expects without checking them (a
// vertex coordinate 'property uint8 z' is a null dereference: found by fuzz/fuzz_mesh_ply), so
// those names must have those types: vertex x, y, z a float type; halfedge source and target
// uint, u and v float.
struct PlyProperty {
  bool list = false;
  std::string count_type, type;
};
struct PlyElement {
  std::string name;
  unsigned long long count = 0;
  std::vector<PlyProperty> properties;
};
struct PlyHeader {
  std::string format;  // ascii, binary_little_endian or binary_big_endian
  std::vector<PlyElement> elements;
  std::size_t body = 0;  // offset of the first byte after end_header
};

bool is_ply_type(const std::string& t) {
  static const char* const types[] = {"char", "uchar", "short", "ushort", "int",   "uint",   "float",   "double",
                                      "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"};
  return std::find(std::begin(types), std::end(types), t) != std::end(types);
}
bool is_ply_float(const std::string& t) { return t == "float" || t == "double" || t == "float32" || t == "float64"; }
std::size_t ply_type_size(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "double" || t == "float64") return 8;
  return 4;
}

// A 'property' line (tokens `tok`) of element `element_name`: known types, and the types CGAL
// assumes for the properties it reads. `bad` makes the error naming the line.
template <class Bad>
PlyProperty parse_ply_property(const std::vector<std::string>& tok, const std::string& element_name, const Bad& bad) {
  const bool ok = tok.size() == 3 ? is_ply_type(tok[1])
                                  : tok.size() == 5 && tok[1] == "list" && is_ply_type(tok[2]) && is_ply_type(tok[3]) &&
                                        tok[2].find("float") == std::string::npos && tok[2] != "double";
  if (!ok) throw bad("a property line is 'property TYPE NAME' or 'property list COUNT_TYPE TYPE NAME'");
  if (tok.size() == 5) return PlyProperty{true, tok[2], tok[3]};
  const std::string& type = tok[1];
  const std::string& prop = tok[2];
  if ((element_name == "vertex" || element_name == "vertices") && (prop == "x" || prop == "y" || prop == "z") &&
      !is_ply_float(type))
    throw bad(fmt::format("vertex coordinate '{}' must be float or double, not {}", prop, type));
  if (element_name == "halfedge" && (prop == "source" || prop == "target") && type != "uint" && type != "uint32")
    throw bad(fmt::format("halfedge '{}' must be uint, not {}", prop, type));
  if (element_name == "halfedge" && (prop == "u" || prop == "v") && type != "float" && type != "float32")
    throw bad(fmt::format("halfedge '{}' must be float, not {}", prop, type));
  return PlyProperty{false, "", type};
}

// The header lines up to end_header, and the item counts against the bytes after it (an item
// takes one at least).
PlyHeader parse_ply_header(const std::string& bytes, const std::string& name) {
  PlyHeader header;
  std::size_t line_no = 0, pos = 0;
  bool format = false, ended = false;
  unsigned long long items = 0;
  while (!ended && pos < bytes.size()) {
    const std::size_t eol = std::min(bytes.find('\n', pos), bytes.size());
    std::string line = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::vector<std::string> tok;
    for (std::string t; ls >> t;) tok.push_back(t);
    auto bad = [&](const std::string& why) {
      return Error(fmt::format("{}:{}: {} (PLY header line '{}')", name, line_no, why,
                               line.size() > 40 ? line.substr(0, 40) + "..." : line));
    };
    if (line_no == 1) {
      if (tok.size() != 1 || tok[0] != "ply") throw bad("the first line of a PLY file is 'ply'");
      continue;
    }
    if (tok.empty() || tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "end_header") {
      ended = true;
    } else if (tok[0] == "format") {
      // CGAL takes the format from line 2 and only from there: anywhere else it would disagree.
      if (line_no != 2 || format) throw bad("the format line is line 2, and there is one");
      if (tok.size() != 3 || (tok[1] != "ascii" && tok[1] != "binary_little_endian" && tok[1] != "binary_big_endian"))
        throw bad("unknown PLY format");
      format = true;
      header.format = tok[1];
    } else if (tok[0] == "element") {
      char* e = nullptr;
      const unsigned long long n = tok.size() == 3 ? std::strtoull(tok[2].c_str(), &e, 10) : 0;
      if (tok.size() != 3 || tok[2].empty() || !std::isdigit(static_cast<unsigned char>(tok[2][0])) || *e != '\0' ||
          n > (1ull << 40))
        throw bad("an element line is 'element NAME COUNT'");
      items += n;
      header.elements.push_back(PlyElement{tok[1], n, {}});
    } else if (tok[0] == "property") {
      if (header.elements.empty()) throw bad("a property before any element");
      header.elements.back().properties.push_back(parse_ply_property(tok, header.elements.back().name, bad));
    } else {
      throw bad("unknown PLY header keyword");
    }
  }
  if (!ended) throw Error(fmt::format("{}: the PLY header has no end_header line", name));
  if (!format) throw Error(fmt::format("{}: the PLY header has no format line (line 2)", name));
  header.body = std::min(pos, bytes.size());
  const std::size_t body = bytes.size() - header.body;
  if (items > body)
    throw Error(fmt::format("{}: the PLY header announces {} items, but only {} bytes follow it", name, items, body));
  return header;
}

Error ply_truncated(const std::string& name, const PlyElement& e, unsigned long long item) {
  return Error(
      fmt::format("{}: the PLY data ends inside item {} of element '{}' (or a list there is longer than the file)",
                  name, item, shown(e.name)));
}

void check_ply_ascii_body(const std::string& bytes, const PlyHeader& header, const std::string& name) {
  std::size_t at = header.body;
  auto next_token = [&](std::string& t) {
    while (at < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[at]))) ++at;
    const std::size_t from = at;
    while (at < bytes.size() && !std::isspace(static_cast<unsigned char>(bytes[at]))) ++at;
    t.assign(bytes, from, at - from);
    return !t.empty();
  };
  std::string t;
  for (const PlyElement& e : header.elements)
    for (unsigned long long i = 0; i < e.count; ++i)
      for (const PlyProperty& p : e.properties) {
        if (!next_token(t)) throw ply_truncated(name, e, i);
        if (!p.list) continue;
        char* end = nullptr;
        const long long k = std::strtoll(t.c_str(), &end, 10);
        if (*end != '\0' || k < 0)
          throw Error(
              fmt::format("{}: item {} of element '{}' has list length '{}'", name, i, shown(e.name), shown(t)));
        // Each entry takes a character and a separator at least.
        if (static_cast<unsigned long long>(k) > (bytes.size() - at) / 2 + 1) throw ply_truncated(name, e, i);
        for (long long j = 0; j < k; ++j)
          if (!next_token(t)) throw ply_truncated(name, e, i);
      }
}

void check_ply_binary_body(const std::string& bytes, const PlyHeader& header, const std::string& name) {
  const bool big = header.format == "binary_big_endian";
  std::size_t at = header.body;
  auto read_count = [&](const std::string& type, const PlyElement& e, unsigned long long i) -> unsigned long long {
    const std::size_t n = ply_type_size(type);
    if (bytes.size() - at < n) throw ply_truncated(name, e, i);
    unsigned char b[8] = {};
    for (std::size_t j = 0; j < n; ++j) b[j] = static_cast<unsigned char>(bytes[at + (big ? n - 1 - j : j)]);
    at += n;
    std::uint64_t v = 0;
    for (std::size_t j = 0; j < n; ++j) v |= static_cast<std::uint64_t>(b[j]) << (8 * j);
    const bool is_signed = type[0] != 'u';
    if (is_signed && (v >> (8 * n - 1)) & 1u)
      throw Error(fmt::format("{}: item {} of element '{}' has a negative list length", name, i, shown(e.name)));
    return v;
  };
  for (const PlyElement& e : header.elements)
    for (unsigned long long i = 0; i < e.count; ++i)
      for (const PlyProperty& p : e.properties) {
        const unsigned long long k = p.list ? read_count(p.count_type, e, i) : 1;
        const std::size_t n = ply_type_size(p.type);
        if (k > (bytes.size() - at) / n) throw ply_truncated(name, e, i);
        at += static_cast<std::size_t>(k) * n;
      }
}

// The header, then the body walked once as the header describes it: CGAL sizes each list by the
// count it reads from the data (a binary count of 2e9 allocated 8 GB: found by fuzz/fuzz_mesh_ply),
// so every count must fit in what is left of the file. Returns the format.
std::string check_ply_header(const std::string& bytes, const std::string& name) {
  const PlyHeader header = parse_ply_header(bytes, name);
  if (header.format == "ascii")
    check_ply_ascii_body(bytes, header, name);
  else
    check_ply_binary_body(bytes, header, name);
  return header.format;
}

// Throws gf::Error for a face naming a vertex the file does not have (1-based in the message).
void check_face_indices(const PolygonSoup& soup, const std::string& name) {
  for (std::size_t f = 0; f < soup.polygons.size(); ++f)
    for (std::size_t v : soup.polygons[f])
      if (v >= soup.points.size())
        throw Error(fmt::format("{}: face {} refers to vertex {}, but the file has {} vertices", name, f + 1, v + 1,
                                soup.points.size()));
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
      case MeshFormat::obj:
      case MeshFormat::off: {
        PolygonSoup soup =
            format == MeshFormat::obj ? parse_obj(normalise_text(bytes), name) : parse_off(normalise_text(bytes), name);
        if (soup.points.empty()) throw Error(fmt::format("{}: no vertices found", name));
        if (soup.polygons.empty()) throw Error(fmt::format("{}: no faces found", name));
        check_face_indices(soup, name);
        return soup;
      }
      case MeshFormat::ply: {
        // The header says whether the body is text (normalised like OBJ and OFF, then checked
        // again as CGAL will read it) or binary (read as it is).
        const bool ascii = check_ply_header(bytes, name) == "ascii";
        const std::string text = ascii ? normalise_text(bytes) : bytes;
        if (ascii) check_ply_header(text, name);
        std::istringstream is(text, std::ios::in | std::ios::binary);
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
  check_face_indices(soup, name);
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
