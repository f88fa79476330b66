// gf-subdivide: a closed triangle mesh -> a multiresolution Loop mesh with its support (gf-mesh).
#include <optional>
#include <string>
#include <vector>

#include "formats/mesh_file.h"
#include "gf/core/atomic_file.h"
#include "gf/core/sha256.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/mesh_summary.h"
#include "gf/mesh/scan_repair.h"
#include "gf/mesh/subdivide_surface.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{
      "Loop-subdivide a closed triangle mesh into a multiresolution mesh and choose its support.\n"
      "Every level is checked: a surface that intersects itself is refused (exit 1, no output).\n\n"
      "Examples:\n"
      "  gf-subdivide examples/sphere.obj --levels 3 --fix 'z<-0.7' -o sphere3.h5\n"
      "  gf-subdivide base.off --levels 2 --fix lowest:0.1 -o - | gf-precompute - -o model.h5\n"
      "  gf-subdivide torus.obj --levels 2 --export-mesh torus2.obj -o torus2.h5\n"
      "  gf-subdivide bunny_scan.obj --fit --base-vertices 12 --levels 4 --fix lowest:0.1,y -o rabbit4.h5",
      "gf-subdivide"};
  std::string input, output, export_mesh, weights = "loop";
  int levels = 2;
  bool fit = false;
  std::int64_t base_vertices = 100;
  std::vector<std::string> fix;
  app.add_option("input", input, "Closed triangle mesh: OBJ, OFF, PLY or STL ('-' reads stdin)")->required();
  app.add_option("-o,--output", output, "Output gf-mesh file (HDF5; '-' writes stdout)")->required();
  app.add_option("-l,--levels", levels, "Subdivision levels L (0 keeps the input mesh)")->check(CLI::Range(0, 10));
  app.add_option("--weights", weights, "Even-vertex rule: loop (Loop's original, as CGAL) or warren")
      ->check(CLI::IsMember({"loop", "warren"}));
  app.add_option("--fix", fix,
                 "Fixed-vertex predicate (repeatable, united): 'z<0.1', box:X0,Y0,Z0,X1,Y1,Z1, "
                 "sphere:CX,CY,CZ,R, lowest:FRACTION[,AXIS], highest:FRACTION[,AXIS], file:PATH");
  app.add_flag("--fit", fit,
               "Reparameterise a dense scan: simplify it to a base mesh, subdivide, move the new vertices onto "
               "the scan, report the fit");
  app.add_option("--base-vertices", base_vertices,
                 "With --fit: vertices of the base mesh (V_L = 4^L (V_0 - chi) + chi)")
      ->check(CLI::Range(std::int64_t{4}, std::int64_t{10000000}));
  app.add_option("--export-mesh", export_mesh,
                 "Also write the finest mesh (OBJ, OFF, PLY or STL) in gf's vertex order");

  return gf::tool::run(app, argc, argv, [&] {
    const std::string bytes = gf::read_file_bytes(input);
    const gf::PolygonSoup soup = gf::parse_polygon_soup(bytes, input);

    gf::formats::MeshFile file;
    // A fit uses the scan only as its target surface: its defects are repaired (scan_repair.h).
    const gf::TriMesh base =
        fit ? gf::repair_scan(soup, input, &file.topology) : gf::make_closed_manifold(soup, input, &file.topology);
    // Subdivided or fitted, then checked: a level that intersects itself is refused (Error).
    gf::SubdivideOptions options;
    options.levels = levels;
    options.weights = gf::loop_weights_from_string(weights);
    options.fit = fit;
    options.base_vertices = base_vertices;
    gf::SubdividedSurface surface = gf::subdivide_surface(base, file.topology, input, options);
    file.mesh = std::move(surface.mesh);
    file.topology = surface.topology;
    file.fit = std::move(surface.fit);
    if (!fix.empty()) {
      file.support = gf::select_support(file.mesh, fix, input);
    } else {
      gf::notice("{}: no --fix given: the file has no support, so gf-precompute will refuse it", input);
    }

    const gf::h5::JsonObject parameters = gf::h5::JsonObject()
                                              .add("levels", levels)
                                              .add("weights", weights)
                                              .add("fix", fix)
                                              .add("fit", fit)
                                              .add("base_vertices", fit ? base_vertices : std::int64_t{0});

    // Both outputs or neither: the exported mesh is removed if the mesh file cannot be written.
    std::optional<gf::PendingOutput> exported;
    if (!export_mesh.empty()) {
      gf::write_mesh(export_mesh, file.mesh.finest_mesh());
      exported.emplace(export_mesh);
    }
    gf::formats::write_mesh_file(output, file,
                                 gf::tool::provenance(app, argc, argv, parameters, {{input, gf::sha256_hex(bytes)}}));
    if (exported) exported->keep();
    if (gf::verbosity() >= gf::Verbosity::normal) {
      if (file.fit) fmt::print(stderr, "{}", gf::fit_summary(*file.fit));
      fmt::print(stderr, "{}", gf::mesh_summary(file.mesh, file.topology, file.support ? &*file.support : nullptr));
    }
  });
}
