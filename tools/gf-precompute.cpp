// gf-precompute: a gf-mesh file -> the Green's functions of its reference problem (gf-greens).
#include <unistd.h>

#include <optional>
#include <string>

#include "formats/greens_file.h"
#include "formats/mesh_file.h"
#include "gf/atomic_file.h"
#include "gf/dense_lu.h"
#include "gf/fem_green_functions.h"
#include "gf/green_functions.h"
#include "gf/hierarchical_greens.h"
#include "gf/memory.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{"Precompute the Green's functions of a model's reference problem by a linear collocation boundary\n"
               "element method on its finest mesh: one dense LU, then one solve per GF column. --method fem: by\n"
               "finite elements on a TetGen mesh of the interior (surface kept): one sparse Cholesky (CHOLMOD),\n"
               "then multi-right-hand-side solves; same file, same meaning (inhomogeneous/orthotropic materials).\n\n"
               "Examples:\n"
               "  gf-precompute sphere3.mesh.h5 -o sphere3.greens.h5\n"
               "  gf-precompute rabbit4.mesh.h5 --youngs 1e5 --poisson 0.45 --float32 -o rabbit4.greens.h5\n"
               "  gf-subdivide base.obj -l 2 --fix 'z<0' -o - | gf-precompute - -o model.greens.h5\n"
               "  gf-precompute dragon3.mesh.h5 --max-memory 20G --threads 2 -o dragon3.greens.h5\n"
               "  gf-precompute sphere3.mesh.h5 --method fem --tet-order 2 -o sphere3.fem.greens.h5\n"
               "  gf-precompute sphere3.mesh.h5 --method fem --material-rule 'sphere:0,0,0,0.5=100,0.3' -o core.greens.h5",
               "gf-precompute"};
  std::string input, output, columns = "free", max_memory, rhs_file, timings_json;
  double youngs = 1.0, poisson = 0.3;
  bool float32 = false, no_body_force = false;
  int threads = 0;
  std::string method = "bem", orthotropic;
  std::vector<std::string> material_rules;
  gf::TetMeshOptions tet_options;
  app.add_option("input", input, "gf-mesh file with a support ('-' reads stdin)")->required();
  app.add_option("-o,--output", output, "Output gf-greens file ('-' writes stdout)")->required();
  app.add_option("--youngs", youngs, "Young's modulus E, in any pressure unit used consistently (default 1)");
  app.add_option("--poisson", poisson, "Poisson's ratio nu, in (-1, 0.5) (default 0.3)");
  app.add_option("--columns", columns, "GF columns: free (responses to unit tractions at free vertices), all, none")
      ->check(CLI::IsMember({"free", "all", "none"}));
  app.add_option("--rhs", rhs_file,
                 "HDF5 file with a dataset /specified (k, 3n) of specified-value fields (E-scaled, vertex order): "
                 "their responses are stored in /greens/responses");
  int level = -1;  // --level l < L: only the hierarchical columns of level l (algorithms.md §10, paper §7.3)
  std::string hier_filter = "linear";
  app.add_option("--level", level,
                 "Only the 3 |K(l) & free| hierarchical columns of level l, 0 <= l < L (responses to the traction fields "
                 "phi[l,k] e_axis; L is the normal run), for models too large for all columns; then gf-hier");
  app.add_option("--filter", hier_filter, "With --level: the hierarchical basis, linear (default) or butterfly subdivision")
      ->check(CLI::IsMember({"linear", "butterfly"}));
  app.add_flag("--no-body-force", no_body_force, "Skip the body-force (gravity) sensitivity B");
  app.add_flag("--float32", float32, "Store the GFs in float32 (half the size)");
  app.add_option("--threads", threads, "Threads for assembly and LAPACK (0: all cores)")->check(CLI::Range(0, 1024));
  app.add_option("--timings-json", timings_json,
                 "Write the assembly, factorisation and solve times (s) and the predicted memory to this JSON file "
                 "(kept out of the GF file so that it stays byte-identical for the same input)");
  app.add_option("--max-memory", max_memory, "Refuse to run when the predicted memory exceeds this (e.g. 8G); "
                                              "default: the machine's available memory");
  app.add_option("--method", method, "bem (default): collocation BEM; fem: finite elements on tetrahedra")
      ->check(CLI::IsMember({"bem", "fem"}));
  auto* tq = app.add_option("--tet-quality", tet_options.radius_edge_ratio,
                            "fem: TetGen radius-edge ratio bound (-q, >= 1; default 1.5)");
  auto* tv = app.add_option("--tet-max-volume", tet_options.max_volume,
                            "fem: TetGen maximum tetrahedron volume (-a, mesh units^3; default 0: none)");
  auto* to = app.add_option("--tet-order", tet_options.order, "fem: 1 (linear, default) or 2 (quadratic) tetrahedra");
  auto* mr = app.add_option("--material-rule", material_rules,
                            "fem: REGION=E,NU or REGION=ortho:EX,EY,EZ,NUXY,NUXZ,NUYZ,GXY,GXZ,GYZ, tested at each "
                            "tetrahedron's centroid, later rules win; REGION: all, x<V (y, z; <, <=, >, >=), "
                            "box:X0,Y0,Z0,X1,Y1,Z1, sphere:CX,CY,CZ,R. Repeatable. E in the unit of --youngs, which "
                            "stays the reference modulus of the E-scaled file");
  auto* orth = app.add_option("--orthotropic", orthotropic,
                              "fem: the base material is orthotropic along x, y, z: EX,EY,EZ,NUXY,NUXZ,NUYZ,GXY,GXZ,GYZ");

  return gf::tool::run(app, argc, argv, [&] {
    gf::Material material{youngs, poisson};
    gf::validate_material(material, "--youngs/--poisson");
    const bool fem = method == "fem";
    for (const CLI::Option* o : {tq, tv, to, mr, orth})
      if (!fem && o->count() > 0) throw gf::UsageError(fmt::format("{} needs --method fem", o->get_name()));
    gf::FemGreenOptions fem_options;
    if (fem) {
      gf::validate_tet_options(tet_options, "--tet-quality/--tet-max-volume/--tet-order");
      fem_options.tets = tet_options;
      if (!orthotropic.empty()) {
        fem_options.use_reference_as_base = false;
        fem_options.materials.base = gf::parse_orthotropic(orthotropic, "--orthotropic");
      } else {
        fem_options.materials.base = gf::isotropic_material(youngs, poisson);
      }
      for (const std::string& rule : material_rules)
        fem_options.materials.regions.push_back(gf::parse_material_rule(rule, "--material-rule"));
    }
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

    // --level l < L: the hierarchical traction fields replace the nodal columns.
    const int finest = mesh_file.mesh.levels;
    if (app.count("--level") && (level < 0 || level > finest))
      throw gf::Error(fmt::format("--level {}: {} has levels 0..{} ({} = the finest: the normal run)", level, input, finest, finest));
    const bool hierarchical = app.count("--level") && level < finest;
    if (hierarchical && columns != "free")
      throw gf::UsageError("--level gives the hierarchical columns of the free vertices; --columns does not apply");
    std::optional<gf::HierarchicalBasis> basis;
    if (hierarchical) basis.emplace(mesh_file.mesh, support, gf::hierarchical_filter_from_string(hier_filter));
    const std::int64_t hier_columns = hierarchical ? gf::add_hierarchical_fields(request, *basis, level) : 0;

    gf::GreenOptions options;
    options.assembly.threads = threads;
    options.blas_threads = threads;
    if (isatty(STDERR_FILENO) && gf::verbosity() >= gf::Verbosity::normal) options.assembly.progress_label = "assembly";

    // Plan the memory before allocating anything: the solver's own figure, plus the row reorder
    // buffer and HDF5's conversion buffers (small).
    gf::GreenMemory need = gf::predict_green_memory(n, support.num_fixed(), request.columns,
                                                    request.specified.cols(), request.body_force, options);
    if (fem) {
      // The FEM's dense data are its outputs (the factor is checked once known, below).
      need.system_bytes = 0;
      need.workspace_bytes = 0;
    }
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

    gf::GreenFunctions gfs;
    std::string discretisation;
    gf::FemStatistics fem_stats;
    if (fem) {
      fem_options.name = input;
      fem_options.blas_threads = threads;
      fem_options.solve_threads = threads;
      fem_options.max_memory_bytes = limit > 0 ? limit : 0;
      if (isatty(STDERR_FILENO) && gf::verbosity() >= gf::Verbosity::normal) fem_options.progress_label = "FEM columns";
      gf::FemGreenFunctions r = gf::compute_fem_green_functions(mesh, support.fixed, material, request, fem_options);
      gfs = std::move(r.gfs);
      fem_stats = r.stats;
      const gf::FemStatistics& st = fem_stats;
      gf::h5::JsonObject regions;
      std::vector<std::string> descriptions = st.material_descriptions;
      for (std::size_t m = 0; m < descriptions.size(); ++m)
        descriptions[m] += fmt::format(" ({} tetrahedra)", st.tets_per_material[m]);
      discretisation = gf::h5::JsonObject()
                           .add("elements", st.order == 2 ? "10-node quadratic tetrahedra (straight sides, 4-point rule)"
                                                          : "4-node linear tetrahedra")
                           .add("mesher", "TetGen 1.5 (surface kept: no Steiner points on the boundary)")
                           .add("tetgen_switches", gf::tetgen_switches(tet_options))
                           .add("radius_edge_ratio_bound", tet_options.radius_edge_ratio)
                           .add("max_volume_bound", tet_options.max_volume)
                           .add("tetrahedra", static_cast<std::int64_t>(st.tets))
                           .add("nodes", static_cast<std::int64_t>(st.nodes))
                           .add("dofs", st.dofs)
                           .add("constrained_dofs", st.constrained_dofs)
                           .add("max_radius_edge_ratio", st.quality.max_radius_edge_ratio)
                           .add("min_dihedral_degrees", st.quality.min_dihedral_degrees)
                           .add("volume", st.quality.total_volume)
                           .add("materials", descriptions)
                           .add("reference_youngs_modulus", youngs)
                           .add("loads", "consistent nodal forces of hat tractions (free columns), of the body force (B)")
                           .add("support_tractions", "M_ff p = reactions (hat-projected), M the boundary mass matrix")
                           .add("solver", "CHOLMOD supernodal Cholesky of the reduced stiffness (multi-RHS solves)")
                           .add("ordering", st.ordering)
                           .add("factor_nonzeros", st.factor_nonzeros)
                           .add("rcond", "CHOLMOD estimate (min diag L / max diag L)^2")
                           .str();
      gf::notice("{}: {} tetrahedra, {} nodes ({} dofs), radius-edge ratio <= {:.3g}, min dihedral {:.2f} deg; "
                 "nnz(L) {} ({:.2f} GB peak)", input, st.tets, st.nodes, st.dofs, st.quality.max_radius_edge_ratio,
                 st.quality.min_dihedral_degrees, st.factor_nonzeros, static_cast<double>(st.factor_peak_bytes) / 1e9);
    } else {
    gfs = gf::compute_green_functions(mesh, support.fixed, material, request, options);

    const gf::BemQuadrature& q = options.assembly.quadrature;
    discretisation = gf::h5::JsonObject()
                                           .add("elements", "flat linear triangles (hat functions for u and p)")
                                           .add("collocation", "vertices")
                                           .add("duffy_points", q.duffy_points)
                                           .add("skinny_ratio", q.skinny_ratio)
                                           .add("near_factor", q.near_factor)
                                           .add("max_near_depth", q.max_near_depth)
                                           .add("far_rule", "7-point")
                                           .add("solver", "LAPACK dgetrf/dgetrs (OpenBLAS)")
                                           .str();
    }
    if (hierarchical) gf::take_hierarchical_columns(gfs, *basis, level, hier_columns);
    gf::formats::GreensFile out = gf::formats::make_greens_file(std::move(mesh_file), std::move(gfs),
                                                                hierarchical ? "hierarchical" : columns, float32, discretisation);
    if (hierarchical) {
      out.level = level;
      out.filter = gf::hierarchical_filter_from_string(hier_filter);
    }
    if (fem) out.method = gf::fem_method_name(tet_options.order);

    gf::h5::Provenance prov;
    prov.writer = gf::tool::writer_name("gf-precompute");
    prov.command_line = gf::tool::command_line(argc, argv);
    gf::h5::JsonObject parameters;
    parameters.add("youngs", youngs)
        .add("poisson", poisson)
        .add("columns", columns)
        .add("body_force", !no_body_force)
        .add("float32", float32)
        .add("rhs", rhs_file);
    if (hierarchical) parameters.add("level", level).add("filter", hier_filter);
    if (fem)  // (BEM files keep their parameters, byte for byte)
      parameters.add("method", method)
          .add("tet_quality", tet_options.radius_edge_ratio)
          .add("tet_max_volume", tet_options.max_volume)
          .add("tet_order", tet_options.order)
          .add("material_rules", material_rules)
          .add("orthotropic", orthotropic);
    prov.parameters = parameters.str();
    prov.inputs.emplace_back(input, reader.sha256());
    if (!rhs_file.empty()) prov.inputs.emplace_back(rhs_file, rhs_hash);
    gf::formats::write_greens_file(output, out, prov);
    if (!timings_json.empty()) {
      gf::h5::JsonObject t;
      if (fem)
        t.add("method", method)
            .add("tetrahedra", static_cast<std::int64_t>(fem_stats.tets))
            .add("nodes", static_cast<std::int64_t>(fem_stats.nodes))
            .add("factor_nonzeros", fem_stats.factor_nonzeros)
            .add("factor_peak_bytes", fem_stats.factor_peak_bytes)
            .add("mesh_seconds", fem_stats.mesh_seconds);
      gf::write_file_atomic(timings_json, t
                                              .add("vertices", n)
                                              .add("free", support.num_free())
                                              .add("gf_columns", static_cast<std::int64_t>(3 * out.column_vertices.size()))
                                              .add("assembly_seconds", out.timings.assembly_seconds)
                                              .add("factor_seconds", out.timings.factor_seconds)
                                              .add("solve_seconds", out.timings.solve_seconds)
                                              .add("predicted_bytes", fem ? std::max(total, fem_stats.predicted_bytes) : total)
                                              .str() + "\n");
    }
    if (fem)
      gf::notice("{}: {} GF columns; mesh and assembly {:.2f} s, Cholesky {:.2f} s, solve {:.2f} s", output,
                 out.column_vertices.size() * 3, out.timings.assembly_seconds, out.timings.factor_seconds,
                 out.timings.solve_seconds);
    else
    gf::notice("{}: {} GF columns; assembly {:.2f} s, LU {:.2f} s, solve {:.2f} s; cond_1(A) ~ {:.3g}", output,
               out.column_vertices.size() * 3, out.timings.assembly_seconds, out.timings.factor_seconds,
               out.timings.solve_seconds, out.rcond_1 > 0 ? 1.0 / out.rcond_1 : 0.0);
  });
}
