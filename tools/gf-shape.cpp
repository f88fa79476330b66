// gf-shape: write one of the project's procedural closed meshes (for examples and tests).
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/shapes.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{
      "Write a procedural closed triangle mesh (OBJ, OFF, PLY or STL by extension; '-' writes OBJ).\n\n"
      "Examples:\n"
      "  gf-shape icosahedron -o examples/icosahedron.obj\n"
      "  gf-shape icosphere --levels 3 -o sphere642.obj\n"
      "  gf-shape torus --major 2 --minor 0.6 --nu 24 --nv 12 -o torus.off\n"
      "  gf-shape double-torus -o genus2.obj",
      "gf-shape"};
  std::string kind, output;
  int levels = 2, nu = 24, nv = 12;
  double radius = 1.0, major = 2.0, minor = 0.6, sx = 1, sy = 1, sz = 1;
  app.add_option("kind", kind, "icosahedron, icosphere, torus, double-torus or box")
      ->required()
      ->check(CLI::IsMember({"icosahedron", "icosphere", "torus", "double-torus", "box"}));
  app.add_option("-o,--output", output, "Output mesh file")->required();
  app.add_option("--levels", levels, "icosphere: flat 1->4 refinements, projected to the sphere")
      ->check(CLI::Range(0, 8));
  app.add_option("--radius", radius, "icosahedron/icosphere radius")->check(CLI::PositiveNumber);
  app.add_option("--major", major, "torus major radius")->check(CLI::PositiveNumber);
  app.add_option("--minor", minor, "torus minor radius")->check(CLI::PositiveNumber);
  app.add_option("--nu", nu, "torus segments around the axis")->check(CLI::Range(3, 100000));
  app.add_option("--nv", nv, "torus segments around the tube")->check(CLI::Range(3, 100000));
  app.add_option("--sx", sx, "box size x")->check(CLI::PositiveNumber);
  app.add_option("--sy", sy, "box size y")->check(CLI::PositiveNumber);
  app.add_option("--sz", sz, "box size z")->check(CLI::PositiveNumber);
  return gf::tool::run(app, argc, argv, [&] {
    if (kind == "torus" && minor >= major) throw gf::UsageError("--minor must be smaller than --major");
    gf::TriMesh m;
    if (kind == "icosahedron")
      m = gf::make_icosahedron(radius);
    else if (kind == "icosphere")
      m = gf::make_icosphere(levels, radius);
    else if (kind == "torus")
      m = gf::make_torus(major, minor, nu, nv);
    else if (kind == "double-torus")
      m = gf::make_double_torus();
    else
      m = gf::make_box(sx, sy, sz);
    gf::write_mesh(output, m);
  });
}
