#include "gf/precompute/precompute.h"

#include <algorithm>
#include <chrono>
#include <functional>
#include <memory>
#include <utility>

#include <fmt/core.h>

#include "formats/hdf5_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/core/memory.h"
#include "gf/core/support_sensitivity.h"
#include "gf/precompute/discretisation.h"
#include "gf/precompute/error_estimate.h"
#include "gf/wavelets/hierarchical_greens.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf {

namespace {

// The memory plan: the solver's own figure (the FEM's dense data are its outputs; it checks its
// factor itself once known), plus the row reorder buffer and HDF5's conversion buffers (small).
struct MemoryPlan {
  std::int64_t total = 0;
  std::int64_t limit = -1;  // <= 0: none known
};

// Refuses a plan above the machine's available memory or the caller's limit.
MemoryPlan check_memory(std::int64_t total, const PrecomputeOptions& options) {
  MemoryPlan plan;
  plan.total = total;
  plan.limit = available_memory_bytes();
  std::string limit_source = "available on this machine";
  if (options.max_memory_bytes && (plan.limit < 0 || *options.max_memory_bytes < plan.limit)) {
    plan.limit = *options.max_memory_bytes;
    limit_source = "allowed by " + options.max_memory_name;
  }
  if (plan.limit > 0 && plan.total > plan.limit)
    throw Error(fmt::format("{}: precomputation needs {} of memory, but only {} is {}", options.name,
                            format_bytes(static_cast<double>(plan.total)),
                            format_bytes(static_cast<double>(plan.limit)), limit_source));
  return plan;
}

MemoryPlan plan_memory(std::int64_t n, const Support& support, const GreensRequest& request, const GreensOptions& bem,
                       const PrecomputeOptions& options) {
  GreensMemory need =
      predict_greens_memory(n, support.num_fixed(), request.columns, request.specified.cols(), request.body_force, bem);
  if (options.method == PrecomputeMethod::fem) {
    need.system_bytes = 0;
    need.workspace_bytes = 0;
  }
  notice("{}: {} vertices ({} free, {} fixed): needs {} (system matrix {}, right-hand sides {})", options.name, n,
         support.num_free(), support.num_fixed(),
         format_bytes(static_cast<double>(need.total() + 3 * n * 8 + (16 << 20))),
         bem.solver == BemSolver::hmatrix ? std::string("as an H-matrix: reported once assembled")
                                          : format_bytes(static_cast<double>(need.system_bytes)),
         format_bytes(static_cast<double>(need.rhs_bytes)));
  return check_memory(need.total() + 3 * n * 8 + (16 << 20), options);
}

// The solver's options are checked before anything is read or solved: a bad tolerance, a build
// without hmat-oss and the FEM (whose sparse Cholesky has no use for an H-matrix) fail at once.
void check_solver(const PrecomputeOptions& options) {
  if (options.solver != BemSolver::hmatrix) return;
  if (options.method == PrecomputeMethod::fem)
    throw Error(
        fmt::format("{}: the hierarchical-matrix solver is the BEM's; the FEM solves with CHOLMOD", options.name));
  validate_hmatrix_options(options.hmatrix, options.name);
  require_hmatrix();
}

GreensOptions bem_options(const PrecomputeOptions& options) {
  GreensOptions bem;
  bem.assembly.threads = options.threads;
  bem.blas_threads = options.threads;
  if (options.progress) bem.assembly.progress_label = "assembly";
  bem.solver = options.solver;
  bem.hmatrix = options.hmatrix;
  return bem;
}

FemGreensOptions fem_options(const PrecomputeOptions& options, const MemoryPlan& plan) {
  FemGreensOptions fem;
  fem.tets = options.tets;
  if (options.base_material) {
    fem.use_reference_as_base = false;
    fem.materials.base = *options.base_material;
  } else {
    fem.materials.base = isotropic_material(options.material.youngs_modulus, options.material.poisson_ratio);
  }
  fem.materials.regions = options.material_regions;
  fem.name = options.name;
  fem.blas_threads = options.threads;
  fem.solve_threads = options.threads;
  fem.max_memory_bytes = plan.limit > 0 ? plan.limit : 0;
  if (options.progress) fem.progress_label = "FEM columns";
  return fem;
}

// The error estimate's loads on level L are solved with the GFs, after the caller's fields.
void append_error_estimate_loads(GreensRequest& request, const formats::MeshFile& mesh_file) {
  const Eigen::MatrixXd loads = error_estimate_loads(mesh_file.mesh, *mesh_file.support, mesh_file.mesh.levels);
  if (request.specified.cols() == 0) {
    request.specified = loads;
    return;
  }
  Eigen::MatrixXd fields(loads.rows(), request.specified.cols() + loads.cols());
  fields << request.specified, loads;
  request.specified = std::move(fields);
}

// The estimate from the responses to those loads, which are then dropped from gfs.responses.
std::optional<formats::GreensErrorEstimate> take_error_estimate(GreensFunctions& gfs, Eigen::Index caller_fields,
                                                                const formats::MeshFile& mesh_file,
                                                                const PrecomputeOptions& options, double& seconds) {
  const Eigen::MatrixXd u_finest = gfs.responses.rightCols(error_estimate_num_loads);
  if (caller_fields > 0)
    gfs.responses = gfs.responses.leftCols(caller_fields).eval();
  else
    gfs.responses.resize(0, 0);
  try {
    return estimate_discretisation_error(mesh_file, u_finest, options, seconds);
  } catch (const Error& e) {  // the model is still good: say why it comes without an estimate
    if (options.error_estimate == ErrorEstimateMode::required) throw;
    notice("{}: no error estimate: {}", options.name, e.what());
  }
  return std::nullopt;
}

// The conditioning check (gf/core/support_sensitivity.h): warn when the support is too small.
void warn_about_support(const GreensFunctions& gfs, const std::string& name) {
  for (const std::string& w :
       support_warnings(SupportConditioning{gfs.rcond_1, gfs.rim_change, gfs.rim_vertices}, name))
    notice("{}", w);
}

}  // namespace

std::string to_string(GreensColumns columns) {
  return columns == GreensColumns::free_nodes ? "free" : columns == GreensColumns::all_nodes ? "all" : "none";
}

GreensColumns greens_columns_from_string(const std::string& text) {
  if (text == "free") return GreensColumns::free_nodes;
  if (text == "all") return GreensColumns::all_nodes;
  if (text == "none") return GreensColumns::none;
  throw UsageError(fmt::format("unknown GF columns '{}' (free, all or none)", text));
}

PrecomputeResult precompute(formats::MeshFile mesh_file, PrecomputeOptions options) {
  if (!mesh_file.support)
    throw Error(fmt::format("{}: the mesh has no support (run gf-subdivide with --fix)", options.name));
  const int finest = mesh_file.mesh.levels;
  if (options.level < -1 || options.level > finest)
    throw Error(fmt::format("level {}: {} has levels 0..{}", options.level, options.name, finest));
  const bool hierarchical = options.level >= 0 && options.level < finest;
  check_solver(options);
  if (hierarchical && options.columns != GreensColumns::free_nodes)
    throw UsageError("the hierarchical columns are those of the free vertices: only with the free columns");
  const Support& support = *mesh_file.support;
  const TriMesh mesh = mesh_file.mesh.finest_mesh();
  // The FEM's automatic volume bound, from this surface's spacing (recorded as resolved).
  std::string max_volume_from;
  if (options.method == PrecomputeMethod::fem) {
    if (!options.tets.max_volume)
      max_volume_from = fmt::format("automatic: {:.6g} regular tetrahedra of the mean surface edge length {:.6g}",
                                    options.tets.volume_factor, mean_edge_length(mesh));
    else
      max_volume_from = *options.tets.max_volume > 0 ? "given" : "none (0 given)";
    options.tets = resolve_tet_options(options.tets, mesh);
  }

  GreensRequest request;
  request.columns = options.columns;
  request.body_force = options.body_force;
  request.specified = std::move(options.specified);
  // The hierarchical traction fields replace the nodal columns (docs/algorithms.md §10).
  std::optional<HierarchicalBasis> basis;
  if (hierarchical) basis.emplace(mesh_file.mesh, support, options.filter);
  const std::int64_t hier_columns = hierarchical ? add_hierarchical_fields(request, *basis, options.level) : 0;
  const bool estimate = error_estimate_wanted(mesh_file, options, hierarchical);
  const Eigen::Index caller_fields = request.specified.cols();
  if (estimate) append_error_estimate_loads(request, mesh_file);

  const GreensOptions bem = bem_options(options);
  PrecomputeResult result;
  const MemoryPlan plan = plan_memory(mesh.num_vertices(), support, request, bem, options);
  result.planned_bytes = plan.total;
  GreensFunctions gfs;
  std::string discretisation;
  if (options.method == PrecomputeMethod::fem) {
    FemGreensFunctions r =
        compute_fem_greens_functions(mesh, support.fixed, options.material, request, fem_options(options, plan));
    gfs = std::move(r.gfs);
    discretisation =
        to_json(fem_discretisation(r.stats, options.tets, options.material.youngs_modulus, max_volume_from));
    result.fem = std::move(r.stats);
  } else {
    gfs = compute_greens_functions(mesh, support.fixed, options.material, request, bem);
    discretisation = to_json(BemDiscretisation{bem.assembly.quadrature, gfs.hmatrix});
  }
  result.hmatrix = gfs.hmatrix;
  if (hierarchical) take_hierarchical_columns(gfs, *basis, options.level, hier_columns);
  std::optional<formats::GreensErrorEstimate> error_estimate;
  if (estimate)
    error_estimate = take_error_estimate(gfs, caller_fields, mesh_file, options, result.error_estimate_seconds);
  warn_about_support(gfs, options.name);
  result.greens = formats::make_greens_file(std::move(mesh_file), std::move(gfs),
                                            hierarchical ? "hierarchical" : to_string(options.columns), options.float32,
                                            discretisation);
  result.greens.error_estimate = error_estimate;
  if (hierarchical) {
    result.greens.level = options.level;
    result.greens.filter = options.filter;
  }
  if (options.method == PrecomputeMethod::fem) result.greens.method = fem_method_name(options.tets.order);
  return result;
}

namespace {
// What the streamed runs refuse, and their memory plan (the system, one batch, the budget's read
// buffer; the kept blocks are not known before).
void check_streamable(const formats::MeshFile& mesh_file, const PrecomputeOptions& options,
                      const StreamedCompressionOptions& compression) {
  if (!mesh_file.support)
    throw Error(fmt::format("{}: the mesh has no support (run gf-subdivide with --fix)", options.name));
  check_solver(options);
  if (compression.batch_columns < 1)
    throw Error(fmt::format("{}: the batch must hold at least one GF block column, not {}", options.name,
                            compression.batch_columns));
  if (compression.sample_columns < 0)
    throw Error(fmt::format("{}: a sample of {} columns; it must be 0 (none) or more", options.name,
                            compression.sample_columns));
  if (options.method != PrecomputeMethod::bem)
    throw Error(
        fmt::format("{}: the streamed compression solves by the BEM only; with --method fem write the dense "
                    "GFs and compress them with gf-wavelet | gf-threshold",
                    options.name));
  const int finest = mesh_file.mesh.levels;
  if (options.level >= 0 && options.level < finest)
    throw Error(
        fmt::format("{}: the streamed compression writes the finest level's model; for --level {} write the "
                    "dense hierarchical GFs",
                    options.name, options.level));
  if (options.columns == GreensColumns::none)
    throw Error(fmt::format("{}: --columns none leaves no GFs to compress", options.name));
  if (options.specified.size() > 0)
    throw Error(
        fmt::format("{}: a compressed model keeps no responses to given right-hand sides (--rhs)", options.name));
}

std::int64_t plan_streamed_memory(const TriMesh& mesh, const Support& support, const GreensRequest& request,
                                  const GreensOptions& bem, const PrecomputeOptions& options,
                                  const StreamedCompressionOptions& compression) {
  const std::int64_t n = mesh.num_vertices();
  const std::int64_t num_rim = static_cast<std::int64_t>(support_rim(mesh, support.fixed).size());
  const std::int64_t batch = compression.batch_columns;
  std::int64_t total =
      predict_streamed_greens_memory(n, num_rim, request.specified.cols(), request.body_force, batch, bem);
  if (compression.model.sparse.selection == Selection::budget)
    total += 3 * n * 3 * std::min<std::int64_t>(compression.model.read_batch, batch) * 8;
  if (compression.finest_model) total += 3 * n * 3 * batch * 8;  // the finest model's copy of a batch
  total += 3 * n * 3 * std::min<std::int64_t>(compression.sample_columns, support.num_free()) * 8;  // the sample
  total += 3 * n * 8 * 16 + (16 << 20);
  notice(
      "{}: {} vertices ({} free, {} fixed): the streamed compression needs {} besides the kept blocks (system "
      "matrix {}, a batch of {} block columns {})",
      options.name, n, support.num_free(), support.num_fixed(), format_bytes(static_cast<double>(total)),
      bem.solver == BemSolver::hmatrix ? std::string("as an H-matrix: reported once assembled")
                                       : format_bytes(static_cast<double>(DenseLU::bytes(3 * n))),
      batch, format_bytes(static_cast<double>(3 * n * 3 * batch * 8)));
  return check_memory(total, options).total;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// What both streamed runs hold: the request (with the error estimate's loads), the memory plan,
// the factored system and the rows' domain order.
struct StreamedRun {
  GreensRequest request;
  bool estimate = false;
  GreensOptions bem;
  std::int64_t planned_bytes = 0;
  std::unique_ptr<StreamedGreensFunctions> solver;
  std::vector<std::int32_t> row_vertices;
};

StreamedRun start_streamed(const formats::MeshFile& mesh_file, const TriMesh& mesh, const PrecomputeOptions& options,
                           const StreamedCompressionOptions& compression, GreensColumns columns) {
  StreamedRun run;
  const Support& support = *mesh_file.support;
  run.request.columns = columns;
  run.request.body_force = options.body_force;
  run.estimate = error_estimate_wanted(mesh_file, options, false);
  if (run.estimate) append_error_estimate_loads(run.request, mesh_file);
  run.bem = bem_options(options);
  run.planned_bytes = plan_streamed_memory(mesh, support, run.request, run.bem, options, compression);
  run.solver = std::make_unique<StreamedGreensFunctions>(mesh, support.fixed, options.material, run.request, run.bem);
  run.row_vertices = formats::domain_row_order(support);
  return run;
}

// The sampled columns as solved (domain order, untransformed), kept for sampled_errors().
struct ColumnSample {
  std::vector<std::int64_t> chosen;  // ascending
  std::vector<Eigen::MatrixXd> columns;
  std::uint64_t seed = 1;
  ColumnSample(const std::vector<bool>& free_column, const StreamedCompressionOptions& compression)
      : chosen(draw_free_columns(free_column, compression.sample_columns, compression.sample_seed)),
        seed(compression.sample_seed) {
    columns.reserve(chosen.size());
  }
  // Keeps the chosen columns of block columns [first, first + x.cols() / 3) of x.
  void keep(Eigen::Index first, const Eigen::MatrixXd& x) {
    const Eigen::Index end = first + x.cols() / 3;
    for (auto it = std::lower_bound(chosen.begin(), chosen.end(), first); it != chosen.end() && *it < end; ++it)
      columns.push_back(x.middleCols(3 * (*it - first), 3));
  }
  SampledErrors measure(const formats::SparseGreensFile& model) const {
    return sampled_errors(model, chosen, seed, [&](std::int64_t j) {
      return columns[static_cast<std::size_t>(std::lower_bound(chosen.begin(), chosen.end(), j) - chosen.begin())];
    });
  }
};

// The batch loop: block columns [first, first + k) from solve(first, k) (3n x 3k, vertex order) into
// every one of `models` in domain order (each transforms its own copy in place), the drawn columns
// into `sample` when given; the time spent outside the solver is added to `seconds`.
void stream_columns(const std::vector<StreamedSparseModel*>& models, ColumnSample* sample, const StreamedRun& run,
                    ColumnRange range, Eigen::Index batch, const std::string& label, bool progress_bar, double& seconds,
                    const std::function<Eigen::MatrixXd(Eigen::Index, Eigen::Index)>& solve) {
  std::unique_ptr<Progress> progress;
  if (progress_bar) progress = std::make_unique<Progress>(label, static_cast<std::size_t>(range.count));
  Eigen::MatrixXd copy;
  const Eigen::Index end = range.first + range.count;
  for (Eigen::Index first = range.first; first < end; first += batch) {
    const Eigen::Index k = std::min<Eigen::Index>(batch, end - first);
    Eigen::MatrixXd x = solve(first, k);
    const auto t0 = std::chrono::steady_clock::now();
    formats::permute_rows_to(run.row_vertices, x);
    if (sample) sample->keep(first, x);
    for (std::size_t m = 1; m < models.size(); ++m) {
      copy = x;
      models[m]->add(first, copy);
    }
    models.front()->add(first, x);
    seconds += seconds_since(t0);
    if (progress) progress->update(static_cast<std::size_t>(first + k - range.first));
  }
  if (progress) progress->finish();
}

// After the last solve: the system freed (before the error estimate's coarse solves), the estimate,
// the support's warnings, and the model's file content without its columns.
formats::GreensFile finish_streamed(StreamedRun& run, formats::MeshFile mesh_file, const PrecomputeOptions& options,
                                    const std::string& columns, GreensTimings& timings, double& estimate_seconds,
                                    std::optional<HMatrixReport>& hmatrix) {
  GreensFunctions gfs = run.solver->finish();
  run.solver.reset();
  hmatrix = gfs.hmatrix;
  std::optional<formats::GreensErrorEstimate> error_estimate;
  if (run.estimate) error_estimate = take_error_estimate(gfs, 0, mesh_file, options, estimate_seconds);
  warn_about_support(gfs, options.name);
  timings = gfs.timings;
  formats::GreensFile greens =
      formats::make_greens_file(std::move(mesh_file), std::move(gfs), columns, false,
                                to_json(BemDiscretisation{run.bem.assembly.quadrature, hmatrix}));
  greens.error_estimate = error_estimate;
  return greens;
}
}  // namespace

namespace {
void check_share(const StreamedCompressionOptions& compression, const PrecomputeOptions& options) {
  const ProcessShare* share = compression.share;
  if (!share) return;
  if (share->ranks < 1 || share->rank < 0 || share->rank >= share->ranks)
    throw Error(fmt::format("{}: rank {} of {} processes", options.name, share->rank, share->ranks));
  if (share->ranks > 1 && compression.model.sparse.selection == Selection::budget)
    throw UsageError(
        fmt::format("{}: the budget selection (--rms-target) needs every column at once (its cut is global); over "
                    "{} processes use the paper's rule (--epsilon)",
                    options.name, share->ranks));
}
}  // namespace

ColumnRange share_of(Eigen::Index columns, int rank, int ranks, Eigen::Index batch) {
  if (ranks < 1 || rank < 0 || rank >= ranks || batch < 1)
    throw Error(fmt::format("process share: rank {} of {} processes, batches of {}", rank, ranks, batch));
  const Eigen::Index batches = (columns + batch - 1) / batch;
  const Eigen::Index base = batches / ranks, extra = batches % ranks;
  const Eigen::Index first = rank * base + std::min<Eigen::Index>(rank, extra);
  const Eigen::Index count = base + (rank < extra ? 1 : 0);
  const Eigen::Index begin = std::min(columns, first * batch);
  return {begin, std::min(columns, (first + count) * batch) - begin};
}

CompressedPrecomputeResult precompute_compressed(formats::MeshFile mesh_file, PrecomputeOptions options,
                                                 const StreamedCompressionOptions& compression) {
  check_streamable(mesh_file, options, compression);
  check_share(compression, options);
  const TriMesh mesh = mesh_file.mesh.finest_mesh();
  StreamedRun run = start_streamed(mesh_file, mesh, options, compression, options.columns);
  StreamedGreensFunctions& solver = *run.solver;
  CompressedPrecomputeResult result;
  result.planned_bytes = run.planned_bytes;
  const ProcessShare* share = compression.share;
  const ColumnRange range = share
                                ? share_of(solver.block_columns(), share->rank, share->ranks, compression.batch_columns)
                                : ColumnRange{0, solver.block_columns()};
  StreamedSparseModel model(mesh_file.mesh, *mesh_file.support, solver.column_nodes(), compression.model, range);
  std::optional<ColumnSample> sample;
  if (compression.sample_columns > 0)
    sample.emplace(free_columns(solver.column_nodes(), *mesh_file.support), compression);
  double compression_seconds = 0;
  stream_columns({&model}, sample ? &*sample : nullptr, run, range, compression.batch_columns, "GF columns",
                 options.progress, compression_seconds,
                 [&](Eigen::Index first, Eigen::Index k) { return solver.solve(first, k); });
  if (share && share->rank > 0) {  // this rank's part to rank 0, which writes the model
    CompressedPart part;
    part.model = model.take_part();
    part.solves = solver.share();
    if (sample) part.sampled = std::move(sample->columns);
    GreensFunctions gfs = run.solver->finish();
    result.timings = gfs.timings;
    result.hmatrix = gfs.hmatrix;
    result.compression_seconds = compression_seconds;
    share->send(std::move(part));
    return result;
  }
  if (share)
    for (int r = 1; r < share->ranks; ++r) {
      CompressedPart part = share->receive(r);
      model.absorb(std::move(part.model));
      solver.merge_share(part.solves);
      if (sample)
        for (Eigen::MatrixXd& x : part.sampled) sample->columns.push_back(std::move(x));
    }
  formats::GreensFile greens = finish_streamed(run, std::move(mesh_file), options, to_string(options.columns),
                                               result.timings, result.error_estimate_seconds, result.hmatrix);
  const auto t0 = std::chrono::steady_clock::now();
  result.sparse = model.finish(std::move(greens));
  if (sample) result.sampled = sample->measure(result.sparse);
  result.compression_seconds = compression_seconds + seconds_since(t0);
  return result;
}

CompressedHierarchyResult precompute_compressed_hierarchy(formats::MeshFile mesh_file, PrecomputeOptions options,
                                                          const StreamedCompressionOptions& compression) {
  check_streamable(mesh_file, options, compression);
  check_share(compression, options);
  if (options.columns != GreensColumns::free_nodes)
    throw Error(fmt::format("{}: the hierarchy is made of the free vertices' columns (--columns free)", options.name));
  if (compression.sample_columns > 0 && !compression.finest_model)
    throw Error(fmt::format("{}: the sampled errors measure the finest level's compressed model; ask for it too",
                            options.name));
  const Support& support = *mesh_file.support;
  const TriMesh mesh = mesh_file.mesh.finest_mesh();
  const int L = mesh_file.mesh.levels;
  StreamedRun run = start_streamed(mesh_file, mesh, options, compression, GreensColumns::free_nodes);
  StreamedGreensFunctions& solver = *run.solver;
  CompressedHierarchyResult result;
  result.planned_bytes = run.planned_bytes;
  const HierarchicalBasis H(mesh_file.mesh, support, options.filter);
  const Eigen::VectorXd nodal_area = mesh_file.mesh.nodal_areas(L);
  // Every level as gf-hier thresholds it (fill_levels): the same rule, no near field, no error model.
  StreamedModelOptions level_options = compression.model;
  level_options.sparse.near_field_rings = 0;
  level_options.error_model = false;
  formats::HierGreensFile& h = result.hierarchy;
  h.scheme = compression.model.scheme;
  h.integrals = LiftingIntegrals::refinable;
  h.filter = options.filter;
  h.dense = false;
  const bool budget = compression.model.sparse.selection == Selection::budget;
  h.selection = compression.model.sparse.selection;
  h.epsilon = budget ? 0.0 : compression.model.sparse.epsilon;
  h.rms_target = budget ? compression.model.sparse.rms_target : 0.0;
  h.quantize_bits = compression.model.sparse.quantize_bits;
  h.top_level = L;
  h.levels.resize(static_cast<std::size_t>(L) + 1);
  const Eigen::Index batch = compression.batch_columns;
  double compression_seconds = 0;
  // The finest level's model as precompute_compressed() makes it, fed the same solves.
  // Shared among processes: every level's columns split by share_of(); each rank sends its parts in
  // the order they are made (level L, the finest model, level L - 1, ..., level 0), then its solves'
  // figures, and rank 0 absorbs them in the same order, rank by rank.
  const ProcessShare* share = compression.share;
  auto range_of = [&](Eigen::Index c) {
    return share ? share_of(c, share->rank, share->ranks, batch) : ColumnRange{0, c};
  };
  std::unique_ptr<StreamedSparseModel> finest;
  std::optional<ColumnSample> sample;
  if (compression.finest_model) {
    finest = std::make_unique<StreamedSparseModel>(mesh_file.mesh, support, solver.column_nodes(), compression.model,
                                                   range_of(solver.block_columns()));
    if (compression.sample_columns > 0) sample.emplace(free_columns(solver.column_nodes(), support), compression);
  }
  for (int l = L; l >= 0; --l) {
    formats::HierLevel& lev = h.levels[static_cast<std::size_t>(l)];
    lev.level = l;
    lev.column_vertices = H.level_vertices(l);
    lev.phi_integral = H.integrals(l, nodal_area);
    const auto c = static_cast<Eigen::Index>(lev.column_vertices.size());
    StreamedSparseModel model(mesh_file.mesh, support, lev.column_vertices, level_options, range_of(c));
    const Eigen::SparseMatrix<double> phi = l < L ? H.basis(l) : Eigen::SparseMatrix<double>();
    std::vector<StreamedSparseModel*> models{&model};
    if (l == L && finest) models.push_back(finest.get());
    stream_columns(models, l == L && sample ? &*sample : nullptr, run, range_of(c), batch,
                   fmt::format("level {} columns", l), options.progress, compression_seconds,
                   [&](Eigen::Index first, Eigen::Index k) -> Eigen::MatrixXd {
                     if (l == L) return solver.solve(first, k);
                     // The batch's traction fields φ[l,q] e_b at the free vertices where they do not vanish.
                     std::vector<std::int32_t> nodes;
                     for (Eigen::Index q = first; q < first + k; ++q)
                       for (Eigen::SparseMatrix<double>::InnerIterator it(phi, q); it; ++it)
                         nodes.push_back(H.domain()[static_cast<std::size_t>(it.row())]);
                     std::sort(nodes.begin(), nodes.end());
                     nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
                     Eigen::MatrixXd fields = Eigen::MatrixXd::Zero(3 * static_cast<Eigen::Index>(nodes.size()), 3 * k);
                     for (Eigen::Index q = first; q < first + k; ++q)
                       for (Eigen::SparseMatrix<double>::InnerIterator it(phi, q); it; ++it) {
                         const std::int32_t v = H.domain()[static_cast<std::size_t>(it.row())];
                         const auto at = std::lower_bound(nodes.begin(), nodes.end(), v) - nodes.begin();
                         for (Eigen::Index b = 0; b < 3; ++b) fields(3 * at + b, 3 * (q - first) + b) = it.value();
                       }
                     return solver.solve_fields(nodes, fields);
                   });
    if (share && share->rank > 0) {
      CompressedPart part;
      part.model = model.take_part();
      share->send(std::move(part));
      if (l == L && finest) {
        CompressedPart f;
        f.model = finest->take_part();
        if (sample) f.sampled = std::move(sample->columns);
        share->send(std::move(f));
      }
      continue;
    }
    if (share)
      for (int r = 1; r < share->ranks; ++r) {
        model.absorb(share->receive(r).model);
        if (l == L && finest) {
          CompressedPart f = share->receive(r);
          finest->absorb(std::move(f.model));
          if (sample)
            for (Eigen::MatrixXd& x : f.sampled) sample->columns.push_back(std::move(x));
        }
      }
    const auto t0 = std::chrono::steady_clock::now();
    formats::SparseGreensFile s = model.finish(formats::GreensFile{});
    compression_seconds += seconds_since(t0);
    lev.sparse = std::move(s.sparse);
    lev.quantized = std::move(s.quantized);
    lev.counts = s.counts;
  }
  if (share && share->rank > 0) {  // the solves' figures last; rank 0 writes the files
    CompressedPart last;
    last.solves = solver.share();
    GreensFunctions gfs = run.solver->finish();
    result.timings = gfs.timings;
    result.hmatrix = gfs.hmatrix;
    result.compression_seconds = compression_seconds;
    share->send(std::move(last));
    return result;
  }
  if (share)
    for (int r = 1; r < share->ranks; ++r) solver.merge_share(share->receive(r).solves);
  formats::GreensFile greens = finish_streamed(run, std::move(mesh_file), options, "free", result.timings,
                                               result.error_estimate_seconds, result.hmatrix);
  if (finest) {
    CompressedPrecomputeResult& f = result.finest.emplace();
    f.planned_bytes = result.planned_bytes;
    f.timings = result.timings;
    f.error_estimate_seconds = result.error_estimate_seconds;
    f.hmatrix = result.hmatrix;
    const auto t0 = std::chrono::steady_clock::now();
    f.sparse = finest->finish(greens);  // a copy: the hierarchy's record is made of `greens` below
    finest.reset();
    if (sample) f.sampled = sample->measure(f.sparse);
    compression_seconds += seconds_since(t0);
    f.compression_seconds = compression_seconds;
  }
  // The file's model as build_hierarchical_model() leaves it: B~ = W B, the top level's columns.
  if (greens.body_force.size() > 0)
    DomainWavelets(greens.mesh.mesh, *greens.mesh.support, h.scheme, h.integrals).forward(greens.body_force);
  result.compression_seconds = compression_seconds;
  greens.responses.resize(0, 0);
  greens.column_vertices = h.levels.back().column_vertices;
  greens.level = L;
  greens.columns = "free";
  greens.filter = h.filter;
  h.greens = std::move(greens);
  return result;
}

// The hierarchical-matrix solver's figures at the end of a --timings-json object.
h5::JsonObject& add_hmatrix(h5::JsonObject& o, const std::optional<HMatrixReport>& h) {
  if (!h) return o;
  return o.add("hmatrix_epsilon", h->epsilon)
      .add("hmatrix_dense_entries", h->dense_entries)
      .add("hmatrix_assembled_entries", h->assembled_entries)
      .add("hmatrix_factor_entries", h->factor_entries)
      .add("hmatrix_entries_seconds", h->entries_seconds)
      .add("solved_columns", h->solved_columns)
      .add("max_residual", h->max_residual);
}

std::string compressed_timings_json(const CompressedPrecomputeResult& result) {
  const formats::SparseGreensFile& s = result.sparse;
  h5::JsonObject o;
  o.add("vertices", s.greens.mesh.mesh.num_vertices())
      .add("free", s.greens.mesh.support->num_free())
      .add("gf_columns", static_cast<std::int64_t>(3 * s.greens.column_vertices.size()))
      .add("assembly_seconds", result.timings.assembly_seconds)
      .add("factor_seconds", result.timings.factor_seconds)
      .add("solve_seconds", result.timings.solve_seconds)
      .add("compression_seconds", result.compression_seconds)
      .add("predicted_bytes", result.planned_bytes)
      .add("kept_blocks", s.sparse.free.nnz() + s.sparse.fixed.nnz())
      .add("error_estimate_seconds", result.error_estimate_seconds)
      .add("peak_resident_bytes", peak_resident_bytes());
  if (const std::optional<SampledErrors>& e = result.sampled) {
    o.add("sampled_columns", e->columns)
        .add("sampled_population", e->population)
        .add("sampled_seed", static_cast<std::int64_t>(e->seed))
        .add("sampled_rms_error", e->rms_error)
        .add("sampled_rms_ci95_low", e->rms_low)
        .add("sampled_rms_ci95_high", e->rms_high)
        .add("sampled_max_error_lower_bound", e->max_error)
        .add("sampled_max_quantile", e->max_quantile);
  }
  return add_hmatrix(o, result.hmatrix).str() + "\n";
}

std::string precompute_timings_json(const PrecomputeResult& result) {
  const formats::GreensFile& g = result.greens;
  h5::JsonObject t;
  std::int64_t predicted = result.planned_bytes;
  if (result.fem) {
    const FemStatistics& st = *result.fem;
    t.add("method", "fem")
        .add("tetrahedra", static_cast<std::int64_t>(st.tets))
        .add("nodes", static_cast<std::int64_t>(st.nodes))
        .add("factor_nonzeros", st.factor_nonzeros)
        .add("factor_peak_bytes", st.factor_peak_bytes)
        .add("mesh_seconds", st.mesh_seconds);
    predicted = std::max(predicted, st.predicted_bytes);
  }
  t.add("vertices", g.mesh.mesh.num_vertices())
      .add("free", g.mesh.support->num_free())
      .add("gf_columns", static_cast<std::int64_t>(3 * g.column_vertices.size()))
      .add("assembly_seconds", g.timings.assembly_seconds)
      .add("factor_seconds", g.timings.factor_seconds)
      .add("solve_seconds", g.timings.solve_seconds)
      .add("predicted_bytes", predicted)
      .add("error_estimate_seconds", result.error_estimate_seconds)
      .add("peak_resident_bytes", peak_resident_bytes());
  return add_hmatrix(t, result.hmatrix).str() + "\n";
}

SpecifiedFields read_specified_fields(const std::string& path, std::int64_t num_vertices) {
  h5::Reader r(path);
  const h5::Dims d = r.dims("/specified");
  if (d.size() != 2 || d[1] != static_cast<std::uint64_t>(3 * num_vertices))
    throw Error(fmt::format("{}: /specified must have shape (k, {})", path, 3 * num_vertices));
  const auto v = r.read<double>("/specified");
  SpecifiedFields out;
  out.fields = Eigen::Map<const Eigen::MatrixXd>(v.data(), 3 * num_vertices, static_cast<Eigen::Index>(d[0]));
  out.sha256 = r.sha256();
  return out;
}

}  // namespace gf
