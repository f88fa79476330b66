// A program outside the project: find_package(gf), link gf::gf, subdivide, write and read a file.
#include <formats/mesh_file.h>
#include <gf/mesh/loop_subdivide.h>
#include <gf/mesh/shapes.h>
#include <cstdio>

int main(int argc, char** argv) {
  gf::formats::MeshFile m;
  const gf::TriMesh base = gf::make_icosahedron();
  m.topology = gf::check_closed_manifold(base, "icosahedron");
  m.mesh = gf::loop_subdivide(base, 2);
  gf::formats::write_mesh_file(argv[1], m, {});
  const auto back = gf::formats::read_mesh_file(argv[1]);
  std::printf("%ld\n", static_cast<long>(back.mesh.num_vertices()));
  return back.mesh.num_vertices() == 162 ? 0 : 1;
}
