// Reading and writing surface meshes: OBJ and ASCII OFF by gf's own parsers (line-numbered
// messages; binary OFF is refused), PLY (ASCII or binary) and STL (ASCII or binary) through
// CGAL's readers. The format comes from the file name's extension, or from the content
// when reading "-" (stdin). Text quirks are normalised before parsing: CRLF line endings, tabs,
// `f v/vt/vn` records, `mtllib` lines naming missing files.
#pragma once
#include <string>

#include "gf/core/tri_mesh.h"
#include "gf/mesh/polygon_soup.h"

namespace gf {

enum class MeshFormat { obj, off, ply, stl };

// `name` is used in messages and for the extension. Throws gf::Error naming the file.
PolygonSoup read_polygon_soup(const std::string& path);
PolygonSoup parse_polygon_soup(const std::string& bytes, const std::string& name);

MeshFormat mesh_format_from_name(const std::string& name);  // throws gf::Error for unknown
MeshFormat sniff_mesh_format(const std::string& bytes);

// Writes a triangle mesh (format from the extension; "-" writes OBJ to stdout), atomically,
// coordinates with 17 significant digits so that they read back exactly.
void write_mesh(const std::string& path, const TriMesh& mesh);
std::string format_mesh(const TriMesh& mesh, MeshFormat format);

}  // namespace gf
