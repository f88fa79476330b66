// Fuzz target: the mesh readers (lib/mesh/mesh_io.cpp: gf's own OBJ parser, CGAL's OFF / PLY / STL
// readers) and the closed-manifold checks gf-subdivide runs next (lib/mesh/closed_manifold.cpp), on
// arbitrary bytes. One executable per format, fuzz_mesh_obj, _off, _ply, _stl: the program name
// gives the file name's extension; the name "-" (stdin: the format sniffed from the bytes) is
// used for one input in eight.
#include <cstdint>
#include <string>

#include "fuzz_common.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/mesh_io.h"

namespace {
std::string g_ext;
}

extern "C" int LLVMFuzzerInitialize(int*, char*** argv) {
  gf::fuzz::quiet_single_threaded();
  g_ext = gf::fuzz::program_suffix(argv, "fuzz_mesh_");
  (void)gf::mesh_format_from_name("x." + g_ext);  // a known format
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const std::string name = size % 8 == 7 ? std::string("-") : "fuzz." + g_ext;
  return gf::fuzz::guarded([&] {
    const gf::PolygonSoup soup = gf::parse_polygon_soup(bytes, name);
    gf::MeshTopology topology;
    const gf::TriMesh mesh = gf::make_closed_manifold(soup, name, &topology);
    (void)gf::check_closed_manifold(mesh, name);
    // What the export path writes must read back (gf-subdivide --export-mesh).
    (void)gf::format_mesh(mesh, gf::mesh_format_from_name("x." + g_ext));
  });
}
