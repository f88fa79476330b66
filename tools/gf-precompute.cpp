// gf-precompute: a gf-mesh file -> the Green's functions of its reference problem (gf-greens).
#include <unistd.h>

#include <string>

#include "formats/greens_file.h"
#include "formats/mesh_file.h"
#include "gf/atomic_file.h"
#include "gf/dense_lu.h"
#include "gf/green_functions.h"
#include "gf/memory.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{"Precompute the Green's functions of a model's reference problem by a linear collocation boundary\n"
               "element method on its finest mesh: one dense LU, then one solve per GF column.\n\n"
               "Examples:\n"
               "  gf-precompute sphere3.mesh.h5 -o sphere3.greens.h5\n"
               "  gf-precompute rabbit4.mesh.h5 --youngs 1e5 --poisson 0.45 --float32 -o rabbit4.greens.h5\n"
               "  gf-subdivide base.obj -l 2 --fix 'z<0' -o - | gf-precompute - -o model.greens.h5\n"
               "  gf-precompute dragon3.mesh.h5 --max-memory 20G --threads 2 -o dragon3.greens.h5",
               "gf-precompute"};
  std::string input, output, columns = "free", max_memory, rhs_file, timings_json;
  double youngs = 1.0, poisson = 0.3;
  bool float32 = false, no_body_force = false;
  int threads = 0;
  app.add_option("input", input, "gf-mesh file with a support ('-' reads stdin)")->required();
  app.add_option("-o,--output", output, "Output gf-greens file ('-' writes stdout)")->required();
  app.add_option("--youngs", youngs, "Young's modulus E, in any pressure unit used consistently (default 1)");
  app.add_option("--poisson", poisson, "Poisson's ratio nu, in (-1, 0.5) (default 0.3)");
  app.add_option("--columns", columns, "GF columns: free (responses to unit tractions at free vertices), all, none")
      ->check(CLI::IsMember({"free", "all", "none"}));
  app.add_option("--rhs", rhs_file,
                 "HDF5 file with a dataset /specified (k, 3n) of specified-value fields (E-scaled, vertex order): "
                 "their responses are stored in /greens/responses");
  app.add_flag("--no-body-force", no_body_force, "Skip the body-force (gravity) sensitivity B");
  app.add_flag("--float32", float32, "Store the GFs in float32 (half the size)");
  app.add_option("--threads", threads, "Threads for assembly and LAPACK (0: all cores)")->check(CLI::Range(0, 1024));
  app.add_option("--timings-json", timings_json,
                 "Write the assembly, factorisation and solve times (s) and the predicted memory to this JSON file "
                 "(kept out of the GF file so that it stays byte-identical for the same input)");
  app.add_option("--max-memory", max_memory, "Refuse to run when the predicted memory exceeds this (e.g. 8G); "
                                              "default: the machine's available memory");

  return gf::tool::run(app, argc, argv, [&] {
    gf::Material material{youngs, poisson};
    gf::validate_material(material, "--youngs/--poisson");
    const std::string mesh_bytes_name = input;
    gf::h5::Reader reader(input);
    reader.require_format(gf::formats::mesh_format, gf::formats::mesh_format_version);
    gf::formats::MeshFile mesh_file = gf::formats::read_mesh_groups(reader);
    if (!mesh_file.support)
      throw gf::Error(fmt::format("{}: the mesh has no support (run gf-subdivide with --fix)", input));
    const gf::Support support = *mesh_file.support;
    const gf::TriMesh mesh = mesh_file.mesh.finest_mesh();
    const std::int64_t n = mesh.num_vertices();

    gf::GreenRequest request;
    request.columns = columns == "free" ? gf::GreenColumns::free_nodes
                      : columns == "all" ? gf::GreenColumns::all_nodes
                                         : gf::GreenColumns::none;
    request.body_force = !no_body_force;
    std::string rhs_hash;
    if (!rhs_file.empty()) {
      gf::h5::Reader rr(rhs_file);
      const gf::h5::Dims d = rr.dims("/specified");
      if (d.size() != 2 || d[1] != static_cast<std::uint64_t>(3 * n))
        throw gf::Error(fmt::format("{}: /specified must have shape (k, {})", rhs_file, 3 * n));
      const auto v = rr.read<double>("/specified");
      request.specified = Eigen::Map<const Eigen::MatrixXd>(v.data(), 3 * n, static_cast<Eigen::Index>(d[0]));
      rhs_hash = rr.sha256();
    }

    gf::GreenOptions options;
    options.assembly.threads = threads;
    options.blas_threads = threads;
    if (isatty(STDERR_FILENO) && gf::verbosity() >= gf::Verbosity::normal) options.assembly.progress_label = "assembly";

    // Plan the memory before allocating anything: the solver's own figure, plus the row reorder
    // buffer and HDF5's conversion buffers (small).
    const gf::GreenMemory need = gf::predict_green_memory(n, support.num_fixed(), request.columns,
                                                          request.specified.cols(), request.body_force, options);
    const std::int64_t total = need.total() + 3 * n * 8 + (16 << 20);
    std::int64_t limit = gf::available_memory_bytes();
    std::string limit_source = "available on this machine";
    if (!max_memory.empty()) {
      const std::int64_t m = gf::parse_byte_size(max_memory, "--max-memory");
      if (limit < 0 || m < limit) {
        limit = m;
        limit_source = "allowed by --max-memory";
      }
    }
    gf::notice("{}: {} vertices ({} free, {} fixed): needs {} (system matrix {}, right-hand sides {})", input, n,
               support.num_free(), support.num_fixed(), gf::format_bytes(static_cast<double>(total)),
               gf::format_bytes(static_cast<double>(need.system_bytes)), gf::format_bytes(static_cast<double>(need.rhs_bytes)));
    if (limit > 0 && total > limit)
      throw gf::Error(fmt::format("{}: precomputation needs {} of memory, but only {} is {}", input,
                                  gf::format_bytes(static_cast<double>(total)), gf::format_bytes(static_cast<double>(limit)),
                                  limit_source));

    gf::GreenFunctions gfs = gf::compute_green_functions(mesh, support.fixed, material, request, options);

    const gf::BemQuadrature& q = options.assembly.quadrature;
    const std::string discretisation = gf::h5::JsonObject()
                                           .add("elements", "flat linear triangles (hat functions for u and p)")
                                           .add("collocation", "vertices")
                                           .add("duffy_points", q.duffy_points)
                                           .add("skinny_ratio", q.skinny_ratio)
                                           .add("near_factor", q.near_factor)
                                           .add("max_near_depth", q.max_near_depth)
                                           .add("far_rule", "7-point")
                                           .add("solver", "LAPACK dgetrf/dgetrs (OpenBLAS)")
                                           .str();
    const gf::formats::GreensFile out =
        gf::formats::make_greens_file(std::move(mesh_file), std::move(gfs), columns, float32, discretisation);

    gf::h5::Provenance prov;
    prov.writer = gf::tool::writer_name("gf-precompute");
    prov.command_line = gf::tool::command_line(argc, argv);
    prov.parameters = gf::h5::JsonObject()
                          .add("youngs", youngs)
                          .add("poisson", poisson)
                          .add("columns", columns)
                          .add("body_force", !no_body_force)
                          .add("float32", float32)
                          .add("rhs", rhs_file)
                          .str();
    prov.inputs.emplace_back(input, reader.sha256());
    if (!rhs_file.empty()) prov.inputs.emplace_back(rhs_file, rhs_hash);
    gf::formats::write_greens_file(output, out, prov);
    if (!timings_json.empty())
      gf::write_file_atomic(timings_json, gf::h5::JsonObject()
                                              .add("vertices", n)
                                              .add("free", support.num_free())
                                              .add("gf_columns", static_cast<std::int64_t>(3 * out.column_vertices.size()))
                                              .add("assembly_seconds", out.timings.assembly_seconds)
                                              .add("factor_seconds", out.timings.factor_seconds)
                                              .add("solve_seconds", out.timings.solve_seconds)
                                              .add("predicted_bytes", total)
                                              .str() + "\n");
    gf::notice("{}: {} GF columns; assembly {:.2f} s, LU {:.2f} s, solve {:.2f} s; cond_1(A) ~ {:.3g}", output,
               out.column_vertices.size() * 3, out.timings.assembly_seconds, out.timings.factor_seconds,
               out.timings.solve_seconds, out.rcond_1 > 0 ? 1.0 / out.rcond_1 : 0.0);
  });
}
