// gf-precompute: a gf-mesh file -> the Green's functions of its reference problem (gf-greens), or,
// with --epsilon / --rms-target, their compressed model written directly (gf-sparse-greens: the
// streamed compression, gf/precompute/precompute.h).
#include <unistd.h>

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <fmt/core.h>

#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "formats/mesh_file.h"
#include "formats/sparse_greens_file.h"
#ifdef GF_MPI
#include "gf/cluster/shared_precompute.h"
#endif
#include "gf/core/atomic_file.h"
#include "gf/core/memory.h"
#include "gf/core/support_sensitivity.h"
#include "gf/precompute/error_estimate.h"
#include "gf/precompute/precompute.h"
#include "gf/wavelets/coefficient_selection.h"
#include "tool_main.h"

namespace {

struct Flags {
  std::string input, output, columns = "free", max_memory, rhs_file, timings_json, check_error_estimate;
  double youngs = 1.0, poisson = 0.3;
  bool float32 = false, no_body_force = false, error_estimate = false, no_error_estimate = false;
  int threads = 0,
      level = -1;  // --level l < L: only the hierarchical columns of level l (docs/algorithms.md §10, paper §7.3)
  std::string hier_filter = "linear", method = "bem", orthotropic, solver = "dense";
  double hmatrix_epsilon = gf::HMatrixOptions{}.epsilon;
  std::vector<std::string> material_rules;
  gf::TetMeshOptions tets;
  double tet_max_volume = 0;                 // --tet-max-volume, when given (else the automatic bound)
  std::vector<const CLI::Option*> fem_only;  // the flags that need --method fem
  // The streamed compression (gf-threshold's flags, and the batches).
  std::string selection, scheme = "lifted-linear", scratch;
  double epsilon = 0, rms_target = 0;
  int quantize = 0, near_field = gf::SparseModelOptions{}.near_field_rings;
  std::int64_t batch = 256;
  bool hierarchy = false;          // --hierarchy: every constraint level (gf-hier-greens)
  std::string finest_output;       // --finest-output: with --hierarchy, the finest model too
  std::int64_t sample_errors = 0;  // --sample-errors K
  std::uint64_t sample_seed = 1;   // --sample-seed
  CLI::Option* sample_seed_opt = nullptr;
  CLI::Option *epsilon_opt = nullptr, *rms_target_opt = nullptr;
  std::vector<const CLI::Option*> compression_only;  // the flags that need --epsilon or --rms-target
  bool compressed() const { return epsilon_opt->count() > 0 || rms_target_opt->count() > 0; }
};

void add_flags(CLI::App& app, Flags& f) {
  app.add_option("input", f.input, "gf-mesh file with a support ('-' reads stdin)")->required();
  app.add_option("-o,--output", f.output, "Output gf-greens file ('-' writes stdout)")->required();
  app.add_option("--youngs", f.youngs, "Young's modulus E, in any pressure unit used consistently (default 1)");
  app.add_option("--poisson", f.poisson, "Poisson's ratio nu, in (-1, 0.5) (default 0.3)");
  app.add_option("--columns", f.columns, "GF columns: free (responses to unit tractions at free vertices), all, none")
      ->check(CLI::IsMember({"free", "all", "none"}));
  app.add_option("--rhs", f.rhs_file,
                 "HDF5 file with a dataset /specified (k, 3n) of specified-value fields (E-scaled, vertex order): "
                 "their responses are stored in /greens/responses");
  app.add_option(
      "--level", f.level,
      "Only the 3 |K(l) & free| hierarchical columns of level l, 0 <= l < L (responses to the traction fields "
      "phi[l,k] e_axis; L is the normal run), for models too large for all columns; then gf-hier");
  app.add_option("--filter", f.hier_filter,
                 "With --level or --hierarchy: the hierarchical basis, linear (default) or butterfly subdivision")
      ->check(CLI::IsMember({"linear", "butterfly"}));
  app.add_flag("--no-body-force", f.no_body_force, "Skip the body-force (gravity) sensitivity B");
  app.add_flag("--float32", f.float32, "Store the GFs in float32 (half the size)");
  app.add_flag("--error-estimate", f.error_estimate,
               "Require the discretisation-error estimate (made by default when L >= 1: the same smooth loads solved "
               "on levels L-1 and L-2, Richardson; /greens/error_estimate): refuse a mesh with L = 0");
  app.add_flag("--no-error-estimate", f.no_error_estimate, "Skip the discretisation-error estimate")
      ->excludes("--error-estimate");
  app.add_option("--check-error-estimate", f.check_error_estimate,
                 "Validation (scripts/error_estimate.py): also solve the estimate's loads on every level 0..L (L >= 3) "
                 "and write to this JSON file each level's estimate and its true error against the Richardson limit "
                 "of levels L-1 and L");
  app.add_option("--threads", f.threads, "Threads for assembly and LAPACK (0: all cores)")->check(CLI::Range(0, 1024));
  app.add_option("--timings-json", f.timings_json,
                 "Write the assembly, factorisation and solve times (s) and the predicted memory to this JSON file "
                 "(kept out of the GF file so that it stays byte-identical for the same input)");
  app.add_option("--max-memory", f.max_memory,
                 "Refuse to run when the predicted memory exceeds this (e.g. 8G); "
                 "default: the machine's available memory");
  app.add_option(
         "--solver", f.solver,
         "The BEM's solver: dense (default: LAPACK LU of the dense system) or hmatrix (the system as a "
         "hierarchical matrix, ACA+ and H-LU by hmat-oss: memory about n log n, for models beyond dense memory)")
      ->check(CLI::IsMember({"dense", "hmatrix"}));
  app.add_option("--hmatrix-epsilon", f.hmatrix_epsilon,
                 "With --solver hmatrix: relative tolerance of the blocks and of the H-LU, in (0, 0.1) (default 1e-4); "
                 "every solve's residual is checked against exact rows of the system");
  app.add_option("--method", f.method, "bem (default): collocation BEM; fem: finite elements on tetrahedra")
      ->check(CLI::IsMember({"bem", "fem"}));
  f.fem_only = {
      app.add_option("--tet-quality", f.tets.radius_edge_ratio,
                     "fem: TetGen radius-edge ratio bound (-q, >= 1; default 1.5)"),
      app.add_option("--tet-max-volume", f.tet_max_volume,
                     "fem: TetGen maximum tetrahedron volume (-a, mesh units^3; 0: none; default: 8 regular "
                     "tetrahedra of the mean surface edge length, so the interior is refined with the surface)"),
      app.add_option("--tet-order", f.tets.order,
                     "fem: 1 (linear) or 2 (quadratic, default) tetrahedra; --tet-order 1 --tet-max-volume 0 is the "
                     "earlier, coarser default (docs/validation.md, FEM accuracy)"),
      app.add_option("--material-rule", f.material_rules,
                     "fem: REGION=E,NU or REGION=ortho:EX,EY,EZ,NUXY,NUXZ,NUYZ,GXY,GXZ,GYZ, tested at each "
                     "tetrahedron's centroid, later rules win; REGION: all, x<V (y, z; <, <=, >, >=), "
                     "box:X0,Y0,Z0,X1,Y1,Z1, sphere:CX,CY,CZ,R. Repeatable. E in the unit of --youngs, which "
                     "stays the reference modulus of the E-scaled file"),
      app.add_option("--orthotropic", f.orthotropic,
                     "fem: the base material is orthotropic along x, y, z: EX,EY,EZ,NUXY,NUXZ,NUYZ,GXY,GXZ,GYZ")};
  f.epsilon_opt = app.add_option("-e,--epsilon", f.epsilon,
                                 "Write the compressed model (gf-sparse-greens) directly, by the paper's rule at this "
                                 "eps >= 0 (as gf-threshold --epsilon)")
                      ->check(gf::tool::finite_non_negative);
  f.rms_target_opt = app.add_option("--rms-target", f.rms_target,
                                    "Write the compressed model directly, by the RMS budget R in [0, 1) (as "
                                    "gf-threshold --rms-target: the default selection)");
  f.compression_only = {
      app.add_option("--selection", f.selection, "With --epsilon/--rms-target: budget or paper (as gf-threshold)")
          ->check(CLI::IsMember({"paper", "budget"})),
      app.add_option("--scheme", f.scheme,
                     "With --epsilon/--rms-target: the wavelet scheme (lifted-linear, linear, lifted-butterfly, "
                     "butterfly)")
          ->check(CLI::IsMember({"lifted-linear", "linear", "lifted-butterfly", "butterfly"})),
      app.add_option("--quantize", f.quantize, "With --epsilon/--rms-target: 8- or 16-bit blocks (as gf-threshold)")
          ->check(CLI::IsMember({8, 16})),
      app.add_option("--near-field", f.near_field,
                     "With --epsilon/--rms-target: the near field's rings (as gf-threshold; default 4)")
          ->check(CLI::Range(0, 16)),
      app.add_flag("--hierarchy", f.hierarchy,
                   "With --epsilon/--rms-target: the hierarchy of every constraint level (gf-hier-greens, as gf-hier "
                   "makes of the dense GFs), each level's columns solved directly from its traction fields"),
      app.add_option("--finest-output", f.finest_output,
                     "With --hierarchy: also write the finest level's compressed model (gf-sparse-greens, as "
                     "without --hierarchy: near field and error model) to this file, from the same solves"),
      app.add_option("--sample-errors", f.sample_errors,
                     "With --epsilon/--rms-target: measure the compressed model's errors (eq. 70-71) exactly on K "
                     "of its free block columns drawn at random, as gf-stats --sample measures them against the "
                     "dense GFs (the same draw: the same figures), for models whose dense GFs are never written "
                     "(memory: 72 n bytes each); on stderr and in --timings-json")
          ->check(CLI::PositiveNumber),
      f.sample_seed_opt = app.add_option("--sample-seed", f.sample_seed,
                                         "With --sample-errors: the seed of the draw (default 1, as gf-stats)"),
      app.add_option("--batch", f.batch,
                     "With --epsilon/--rms-target: GF block columns solved and compressed at a time (default 256; "
                     "memory: 72 n bytes each)"),
      app.add_option("--scratch", f.scratch,
                     "With --rms-target: directory of the scratch file of transformed columns the budget reads "
                     "(default: the output's directory; unlinked at once, nothing is left behind)")};
}

// The library's options from the flags, checked as flags (their names in the messages). The
// --level range needs the mesh: check_level().
gf::PrecomputeOptions options_from_flags(const CLI::App& app, Flags& f) {
  gf::PrecomputeOptions o;
  o.material = gf::Material{f.youngs, f.poisson};
  gf::validate_material(o.material, "--youngs/--poisson");
  o.method = f.method == "fem" ? gf::PrecomputeMethod::fem : gf::PrecomputeMethod::bem;
  for (const CLI::Option* opt : f.fem_only)
    if (o.method != gf::PrecomputeMethod::fem && opt->count() > 0)
      throw gf::UsageError(fmt::format("{} needs --method fem", opt->get_name()));
  if (o.method == gf::PrecomputeMethod::fem) {
    if (app.count("--tet-max-volume")) f.tets.max_volume = f.tet_max_volume;
    gf::validate_tet_options(f.tets, "--tet-quality/--tet-max-volume/--tet-order");
    o.tets = f.tets;
    if (!f.orthotropic.empty()) o.base_material = gf::parse_orthotropic(f.orthotropic, "--orthotropic");
    for (const std::string& rule : f.material_rules)
      o.material_regions.push_back(gf::parse_material_rule(rule, "--material-rule"));
  }
  o.solver = gf::bem_solver_from_string(f.solver);
  if (app.count("--hmatrix-epsilon") && o.solver != gf::BemSolver::hmatrix)
    throw gf::UsageError("--hmatrix-epsilon needs --solver hmatrix");
  o.hmatrix.epsilon = f.hmatrix_epsilon;
  o.columns = gf::greens_columns_from_string(f.columns);
  o.body_force = !f.no_body_force;
  o.level = app.count("--level") ? f.level : -1;
  o.filter = gf::hierarchical_filter_from_string(f.hier_filter);
  o.float32 = f.float32;
  o.error_estimate = f.no_error_estimate ? gf::ErrorEstimateMode::off
                     : f.error_estimate  ? gf::ErrorEstimateMode::required
                                         : gf::ErrorEstimateMode::automatic;
  o.threads = f.threads;
  if (!f.max_memory.empty()) o.max_memory_bytes = gf::parse_byte_size(f.max_memory, "--max-memory");
  o.max_memory_name = "--max-memory";
  for (const CLI::Option* opt : f.compression_only)
    if (!f.compressed() && opt->count() > 0)
      throw gf::UsageError(
          fmt::format("{} needs --epsilon or --rms-target (the streamed compression)", opt->get_name()));
  if (f.compressed()) {
    if (f.float32)
      throw gf::UsageError("--float32 is for dense GF files; the compressed model stores its blocks in float32 anyway");
    if (!f.rhs_file.empty()) throw gf::UsageError("--rhs responses are not kept in a compressed model");
    if (!f.finest_output.empty() && !f.hierarchy)
      throw gf::UsageError("--finest-output needs --hierarchy (without it -o is the finest model)");
    if (f.hierarchy && f.finest_output.empty() && !f.timings_json.empty())
      throw gf::UsageError(
          "--timings-json with --hierarchy needs --finest-output: the JSON gives the finest model's figures");
    if (f.hierarchy && f.finest_output.empty() && f.sample_errors > 0)
      throw gf::UsageError("--sample-errors with --hierarchy needs --finest-output: the sample measures that model");
    if (!f.finest_output.empty() && f.finest_output == f.output)
      throw gf::UsageError(fmt::format("--finest-output and -o are the same file ({})", f.output));
    if (f.sample_seed_opt->count() > 0 && f.sample_errors == 0)
      throw gf::UsageError("--sample-seed needs --sample-errors");
  }
  o.progress = isatty(STDERR_FILENO) && gf::verbosity() >= gf::Verbosity::normal;
  o.name = f.input;
  return o;
}

// --level against the mesh's levels; a hierarchical run takes the free columns only.
void check_level(const CLI::App& app, const Flags& f, int finest) {
  if (!app.count("--level")) return;
  if (f.level < 0 || f.level > finest)
    throw gf::Error(fmt::format("--level {}: {} has levels 0..{} ({} = the finest: the normal run)", f.level, f.input,
                                finest, finest));
  if (f.level < finest && f.columns != "free")
    throw gf::UsageError("--level gives the hierarchical columns of the free vertices; --columns does not apply");
}

// The resolved parameters for the file's provenance (BEM files keep theirs, byte for byte).
gf::h5::JsonObject parameters_json(const Flags& f, const gf::PrecomputeOptions& o, int finest) {
  gf::h5::JsonObject p;
  p.add("youngs", f.youngs).add("poisson", f.poisson).add("columns", f.columns).add("body_force", !f.no_body_force);
  p.add("float32", f.float32).add("rhs", f.rhs_file);
  if (o.solver == gf::BemSolver::hmatrix) p.add("solver", f.solver).add("hmatrix_epsilon", f.hmatrix_epsilon);
  if (o.level >= 0 && o.level < finest) p.add("level", o.level).add("filter", f.hier_filter);
  if (f.hierarchy) p.add("hierarchy", true).add("filter", f.hier_filter);
  if (o.method == gf::PrecomputeMethod::fem) {
    p.add("method", f.method).add("tet_quality", f.tets.radius_edge_ratio);
    if (f.tets.max_volume)
      p.add("tet_max_volume", *f.tets.max_volume);
    else
      p.add("tet_max_volume", "automatic");  // the bound itself is in the discretisation record
    p.add("tet_order", f.tets.order).add("material_rules", f.material_rules).add("orthotropic", f.orthotropic);
  }
  if (f.compressed()) {
    const gf::Selection sel =
        gf::resolve_selection(f.selection, f.epsilon_opt->count() > 0, f.rms_target_opt->count() > 0);
    p.add("scheme", f.scheme).add("selection", gf::to_string(sel));
    if (sel == gf::Selection::paper)
      p.add("epsilon", f.epsilon);
    else
      p.add("rms_target", f.rms_target);
    p.add("quantize", f.quantize).add("near_field", f.near_field).add("batch", f.batch);
  }
  return p;
}

// The streamed compression's options from the flags (the scratch file beside the output by default).
gf::StreamedCompressionOptions compression_from_flags(const Flags& f) {
  gf::StreamedCompressionOptions c;
  c.batch_columns = f.batch;
  c.model.scheme = gf::wavelet_scheme_from_string(f.scheme);
  c.model.sparse.selection =
      gf::resolve_selection(f.selection, f.epsilon_opt->count() > 0, f.rms_target_opt->count() > 0);
  c.model.sparse.epsilon = f.epsilon;
  c.model.sparse.rms_target = f.rms_target;
  c.model.sparse.quantize_bits = f.quantize;
  c.model.sparse.near_field_rings = f.near_field;
  c.sample_columns = f.sample_errors;
  c.sample_seed = f.sample_seed;
  c.finest_model = !f.finest_output.empty();
  if (!f.scratch.empty()) {
    c.model.scratch_directory = f.scratch;
  } else {
    const std::string::size_type slash = f.output.rfind('/');
    c.model.scratch_directory = f.output == "-" || slash == std::string::npos ? "." : f.output.substr(0, slash + 1);
  }
  return c;
}

void report_compressed(const gf::CompressedPrecomputeResult& r, const Flags& f, const std::string& output) {
  const gf::formats::SparseGreensFile& s = r.sparse;
  const gf::BlockFigures& ff = s.counts.free_free;
  gf::notice("{}: {} GF columns in batches of {}; assembly {:.2f} s, LU {:.2f} s, solve {:.2f} s, compression {:.2f} s",
             output, s.greens.column_vertices.size() * 3, f.batch, r.timings.assembly_seconds, r.timings.factor_seconds,
             r.timings.solve_seconds, r.compression_seconds);
  const std::string rule = s.sparse.selection == gf::Selection::paper
                               ? fmt::format("eps {}", f.epsilon)
                               : fmt::format("budget R {} (cut {:.4g})", f.rms_target, s.sparse.epsilon);
  gf::notice("{}: {} ({}): free-free block {} of {} blocks kept, compression {:.4g}; {} blocks in all", output, rule,
             gf::to_string(s.scheme), ff.kept_blocks, ff.dense_blocks, ff.compression(),
             s.sparse.free.nnz() + s.sparse.fixed.nnz());
  gf::notice("{}: near field of {} rings: {} blocks; free-free RMS error {:.4g}, MAX error {:.4g} (eq. 70-71)", output,
             s.error_model.near_field_rings, s.error_model.near_field_blocks, s.error_model.rms_error,
             s.error_model.max_error);
  if (const std::optional<gf::SampledErrors>& e = r.sampled)
    gf::notice(
        "{}: sampled errors on {} of {} free block columns (seed {}): RMS {:.4g} (95% interval {:.4g} to {:.4g}), "
        "MAX at least {:.4g}",
        output, e->columns, e->population, e->seed, e->rms_error, e->rms_low, e->rms_high, e->max_error);
}

// The hierarchical-matrix solver's compression, factor memory, time per right-hand side and residual.
void report_hmatrix(const std::optional<gf::HMatrixReport>& h, const gf::GreensTimings& t, const Flags& f) {
  if (!h) return;
  const auto dense = static_cast<double>(h->dense_entries);
  gf::notice(
      "{}: H-matrix ({}, eps {:g}): the system in {:.3g}% of its dense entries ({:.3g} GB; dense {:.3g} GB), its "
      "H-LU factors in {:.3g}% ({:.3g} GB); {} right-hand sides, {:.3g} ms each; largest sampled relative "
      "residual {:.3g} ({} rows of the exact system)",
      f.output, h->library, h->epsilon, 100.0 * static_cast<double>(h->assembled_entries) / dense,
      8e-9 * static_cast<double>(h->assembled_entries), 8e-9 * dense,
      100.0 * static_cast<double>(h->factor_entries) / dense, 8e-9 * static_cast<double>(h->factor_entries),
      h->solved_columns, h->solved_columns > 0 ? 1e3 * t.solve_seconds / static_cast<double>(h->solved_columns) : 0.0,
      h->max_residual, 3 * h->residual_vertices);
}

void report_tetrahedra(const gf::PrecomputeResult& r, const Flags& f) {
  if (r.fem) {
    const gf::FemStatistics& st = *r.fem;
    gf::notice(
        "{}: {} tetrahedra, {} nodes ({} dofs), radius-edge ratio <= {:.3g}, min dihedral {:.2f} deg; "
        "nnz(L) {} ({:.2f} GB peak)",
        f.input, st.tets, st.nodes, st.dofs, st.quality.max_radius_edge_ratio, st.quality.min_dihedral_degrees,
        st.factor_nonzeros, static_cast<double>(st.factor_peak_bytes) / 1e9);
  }
}

void report_columns(const gf::PrecomputeResult& r, const Flags& f) {
  const gf::formats::GreensFile& g = r.greens;
  if (g.error_estimate) {
    const gf::formats::GreensErrorEstimate& e = *g.error_estimate;
    gf::notice(
        "{}: discretisation error estimate (levels {}..{}, order {}): free-free {:.3g}, support {:.3g} (relative RMS); "
        "coarse solves {:.2f} s",
        f.output, e.coarsest_level, e.level, e.order_observed ? "observed" : "assumed 1", e.free_free, e.support,
        r.error_estimate_seconds);
  }
  if (r.fem)
    gf::notice("{}: {} GF columns; mesh and assembly {:.2f} s, Cholesky {:.2f} s, solve {:.2f} s", f.output,
               g.column_vertices.size() * 3, g.timings.assembly_seconds, g.timings.factor_seconds,
               g.timings.solve_seconds);
  else if (r.hmatrix)  // no condition estimate: the sampled residuals instead (report_hmatrix)
    gf::notice("{}: {} GF columns; assembly {:.2f} s, H-LU {:.2f} s, solve {:.2f} s", f.output,
               g.column_vertices.size() * 3, g.timings.assembly_seconds, g.timings.factor_seconds,
               g.timings.solve_seconds);
  else
    gf::notice("{}: {} GF columns; assembly {:.2f} s, LU {:.2f} s, solve {:.2f} s; cond_1(A) ~ {:.3g}", f.output,
               g.column_vertices.size() * 3, g.timings.assembly_seconds, g.timings.factor_seconds,
               g.timings.solve_seconds, g.rcond_1 > 0 ? 1.0 / g.rcond_1 : 0.0);
  if (r.fem) gf::notice("{}: cond_1(K) ~ {:.3g}", f.output, g.rcond_1 > 0 ? 1.0 / g.rcond_1 : 0.0);
  if (!std::isnan(g.rim_change))
    gf::notice("{}: freeing the support's rim ({} vertices) changes the free-free GFs by {:.3g} (warns above {:.3g})",
               f.output, g.rim_vertices, g.rim_change, gf::SupportConditioning::max_rim_change);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Precompute the Green's functions of a model's reference problem by a linear collocation boundary\n"
      "element method on its finest mesh: one dense LU, then one solve per GF column. --method fem: by\n"
      "finite elements on a TetGen mesh of the interior (surface kept): one sparse Cholesky (CHOLMOD),\n"
      "then multi-right-hand-side solves; same file, same meaning (inhomogeneous/orthotropic materials).\n"
      "With --epsilon or --rms-target: the compressed model (gf-sparse-greens) written directly, the same file\n"
      "as gf-precompute | gf-wavelet | gf-threshold, without ever holding the dense GFs: the columns are solved,\n"
      "transformed and thresholded --batch at a time (the budget keeps the transformed columns in a scratch\n"
      "file until its cut is found). Memory: the BEM system and one batch.\n\n"
      "Examples:\n"
      "  gf-precompute sphere3.mesh.h5 -o sphere3.greens.h5\n"
      "  gf-precompute rabbit4.mesh.h5 --youngs 1e5 --poisson 0.45 --float32 -o rabbit4.greens.h5\n"
      "  gf-subdivide base.obj -l 2 --fix 'z<0' -o - | gf-precompute - -o model.greens.h5\n"
      "  gf-precompute dragon3.mesh.h5 --max-memory 20G --threads 2 -o dragon3.greens.h5\n"
      "  gf-precompute sphere3.mesh.h5 --method fem -o sphere3.fem.greens.h5\n"
      "  gf-precompute sphere3.mesh.h5 --method fem --material-rule 'sphere:0,0,0,0.5=100,0.3' -o core.greens.h5\n"
      "  gf-precompute dragon3.mesh.h5 --rms-target 0.05 -o dragon3.sparse.h5        # streamed, the budget\n"
      "  gf-precompute rabbit4.mesh.h5 --epsilon 0.05 --batch 512 -o rabbit4.paper.sparse.h5\n"
      "  gf-precompute dragon4.mesh.h5 --solver hmatrix --epsilon 0.05 --hierarchy --finest-output dragon4.sparse.h5 "
      "\\\n"
      "      --sample-errors 200 --timings-json dragon4.precompute.json -o dragon4.hier.h5   # one solve, both models"
#ifdef GF_MPI
      "\n  mpirun -np 4 gf-precompute rabbit4.mesh.h5 --epsilon 0.05 -o rabbit4.sparse.h5   # columns shared by 4 "
      "ranks\n"
      "\nThis build runs under mpirun (docs/cluster.md): the ranks share the streamed compression's GF columns\n"
      "(--epsilon), each factoring the system itself; rank 0 gathers the parts and writes the same file as one\n"
      "process would."
#endif
      ,
      "gf-precompute"};
  Flags f;
  add_flags(app, f);
#ifdef GF_MPI
  // Made before anything else and finalised last; a rank that fails ends the job (below), since rank
  // 0 would wait for its part.
  gf::cluster::MpiSession mpi(argc, argv);
  if (!mpi.is_root()) app.name(fmt::format("gf-precompute (rank {} of {})", mpi.rank(), mpi.ranks()));
#endif

  const int rc = gf::tool::run(app, argc, argv, [&] {
#ifdef GF_MPI
    if (!mpi.is_root()) gf::set_verbosity(gf::Verbosity::quiet);
    if (mpi.ranks() > 1 && !f.compressed())
      throw gf::UsageError(
          fmt::format("under mpirun the {} ranks share the streamed compression's columns (--epsilon); the dense GFs "
                      "are made by one process (mpirun -np 1, or the serial build)",
                      mpi.ranks()));
    if (mpi.ranks() > 1 && f.input == "-")
      throw gf::UsageError("under mpirun every rank reads the mesh: give its file, not standard input (-)");
#endif
    gf::PrecomputeOptions options = options_from_flags(app, f);
    gf::h5::Reader reader(f.input);
    reader.require_format(gf::formats::mesh_format, gf::formats::mesh_format_version);
    gf::formats::MeshFile mesh = gf::formats::read_mesh_groups(reader);
    std::vector<std::pair<std::string, std::string>> inputs{{f.input, reader.sha256()}};
    if (!f.rhs_file.empty()) {
      gf::SpecifiedFields rhs = gf::read_specified_fields(f.rhs_file, mesh.mesh.num_vertices());
      options.specified = std::move(rhs.fields);
      inputs.emplace_back(f.rhs_file, rhs.sha256);
    }
    const int finest = mesh.mesh.levels;
    check_level(app, f, finest);
    const gf::h5::JsonObject parameters = parameters_json(f, options, finest);

    std::string checks;
#ifdef GF_MPI
    const bool writes = mpi.is_root();
#else
    const bool writes = true;
#endif
    if (!f.check_error_estimate.empty() && writes)
      checks = gf::error_estimate_checks_json(gf::check_error_estimates(mesh, options));
    if (f.hierarchy) {
#ifdef GF_MPI
      if (mpi.ranks() > 1) options.progress = options.progress && mpi.is_root();
      const gf::CompressedHierarchyResult result =
          mpi.ranks() > 1
              ? gf::cluster::precompute_compressed_hierarchy_shared(mpi, std::move(mesh), std::move(options),
                                                                    compression_from_flags(f))
              : gf::precompute_compressed_hierarchy(std::move(mesh), std::move(options), compression_from_flags(f));
      if (!mpi.is_root()) return;  // rank 0 writes
#else
      const gf::CompressedHierarchyResult result =
          gf::precompute_compressed_hierarchy(std::move(mesh), std::move(options), compression_from_flags(f));
#endif
      const gf::h5::Provenance provenance = gf::tool::provenance(app, argc, argv, parameters, inputs);
      gf::formats::write_hier_greens_file(f.output, result.hierarchy, provenance);
      if (result.finest) {
        gf::formats::write_sparse_greens_file(f.finest_output, result.finest->sparse, provenance);
        if (!f.timings_json.empty()) gf::write_file_atomic(f.timings_json, gf::compressed_timings_json(*result.finest));
      }
      if (!checks.empty()) gf::write_file_atomic(f.check_error_estimate, checks);
      for (const gf::formats::HierLevel& lev : result.hierarchy.levels)
        gf::notice("{}: level {}: {} columns, free-free block {} of {} blocks kept", f.output, lev.level,
                   lev.column_vertices.size() * 3, lev.counts.free_free.kept_blocks, lev.counts.free_free.dense_blocks);
      gf::notice("{}: assembly {:.2f} s, LU {:.2f} s, solve {:.2f} s, compression {:.2f} s", f.output,
                 result.timings.assembly_seconds, result.timings.factor_seconds, result.timings.solve_seconds,
                 result.compression_seconds);
      if (result.finest) report_compressed(*result.finest, f, f.finest_output);
      report_hmatrix(result.hmatrix, result.timings, f);
      return;
    }
    if (f.compressed()) {
#ifdef GF_MPI
      if (mpi.ranks() > 1) options.progress = options.progress && mpi.is_root();
      const gf::CompressedPrecomputeResult result =
          mpi.ranks() > 1 ? gf::cluster::precompute_compressed_shared(mpi, std::move(mesh), std::move(options),
                                                                      compression_from_flags(f))
                          : gf::precompute_compressed(std::move(mesh), std::move(options), compression_from_flags(f));
      if (!mpi.is_root()) return;  // rank 0 writes
#else
      const gf::CompressedPrecomputeResult result =
          gf::precompute_compressed(std::move(mesh), std::move(options), compression_from_flags(f));
#endif
      gf::formats::write_sparse_greens_file(f.output, result.sparse,
                                            gf::tool::provenance(app, argc, argv, parameters, inputs));
      if (!f.timings_json.empty()) gf::write_file_atomic(f.timings_json, gf::compressed_timings_json(result));
      if (!checks.empty()) gf::write_file_atomic(f.check_error_estimate, checks);
      report_compressed(result, f, f.output);
      report_hmatrix(result.hmatrix, result.timings, f);
      return;
    }
    const gf::PrecomputeResult result = gf::precompute(std::move(mesh), std::move(options));
    report_tetrahedra(result, f);
    gf::formats::write_greens_file(f.output, result.greens, gf::tool::provenance(app, argc, argv, parameters, inputs));
    if (!f.timings_json.empty()) gf::write_file_atomic(f.timings_json, gf::precompute_timings_json(result));
    if (!checks.empty()) gf::write_file_atomic(f.check_error_estimate, checks);
    report_columns(result, f);
    report_hmatrix(result.hmatrix, result.greens.timings, f);
  });
#ifdef GF_MPI
  if (rc != 0 && mpi.ranks() > 1) mpi.abort(rc);
#endif
  return rc;
}
