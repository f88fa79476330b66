#include "gf/bem/bem_greens_functions.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <memory>

#include <fmt/core.h>
#include <Eigen/Geometry>

#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/core/support_sensitivity.h"

namespace gf {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::vector<std::int32_t> column_nodes_of(const std::vector<std::uint8_t>& fixed, GreensColumns columns) {
  std::vector<std::int32_t> nodes;
  for (std::size_t j = 0; j < fixed.size(); ++j)
    if (columns == GreensColumns::all_nodes || (columns == GreensColumns::free_nodes && !fixed[j]))
      nodes.push_back(static_cast<std::int32_t>(j));
  return nodes;
}

void check_support(const std::vector<std::uint8_t>& fixed, int num_vertices) {
  if (fixed.size() != static_cast<std::size_t>(num_vertices))
    throw Error(fmt::format("support: {} fixed/free flags for {} vertices", fixed.size(), num_vertices));
  for (std::uint8_t f : fixed)
    if (f) return;
  throw Error(
      "support: no vertex is fixed; the reference problem needs at least one fixed vertex, otherwise "
      "rigid motions are free and the BEM system is singular");
}

void check_request(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed, const Material& material,
                   const GreensRequest& request) {
  validate_material(material);
  const int n = mesh.num_vertices();
  check_support(fixed, n);
  const Eigen::Index m = 3 * static_cast<Eigen::Index>(n);
  if (request.specified.size() > 0 && request.specified.rows() != m)
    throw Error(
        fmt::format("specified values: {} rows, expected 3 x {} vertices = {}", request.specified.rows(), n, m));
}

}  // namespace

// The factored A: LAPACK's dense LU, or hmat-oss's H-LU with the residual check of every solve.
class BemFactor {
 public:
  explicit BemFactor(const GreensOptions& options) : options_(options) {}
  bool hmatrix() const { return options_.solver == BemSolver::hmatrix; }

  void factor_dense(Eigen::MatrixXd a) { lu_.factor(std::move(a)); }
  double rcond_1() const { return hmatrix() ? std::numeric_limits<double>::quiet_NaN() : lu_.rcond_1(); }
  void factor_hmatrix(const TriMesh& mesh, const RbvpBlocks& blocks, SampledResidual residual) {
    h_ = std::make_unique<HMatrixLU>(mesh, blocks, options_.hmatrix);
    report_ = h_->report();
    report_.residual_vertices = static_cast<std::int64_t>(residual.row_vertices().size());
    residual_ = std::move(residual);
  }
  const HMatrixReport& report() const { return report_; }
  // Another process's solves with its own copy of this factor (StreamedGreensFunctions::merge_share).
  void merge_solves(std::int64_t right_hand_sides, double max_residual) {
    if (!h_) return;
    report_.solved_columns += right_hand_sides;
    report_.max_residual = std::max(report_.max_residual, max_residual);
  }

  void solve_in_place(Eigen::MatrixXd& x) {
    if (!h_) {
      lu_.solve_in_place(x);
      return;
    }
    const SampledResidual::Before before = residual_.before(x);
    h_->solve_in_place(x);
    const double r = residual_.residual(before, x);
    report_.solved_columns += x.cols();
    report_.max_residual = std::max(report_.max_residual, r);
    const double bound = options_.hmatrix.max_residual_factor * options_.hmatrix.epsilon;
    if (!(r <= bound))
      throw Error(fmt::format(
          "hierarchical-matrix solver: a solve of {} right-hand sides left a relative residual of {:.3g} against the "
          "exact operator (sampled on {} rows), above {:g} x the tolerance {:g}: the H-LU is not as accurate as "
          "asked; use a smaller --hmatrix-epsilon or the dense solver",
          x.cols(), r, report_.residual_vertices, options_.hmatrix.max_residual_factor, options_.hmatrix.epsilon));
  }

 private:
  GreensOptions options_;
  DenseLU lu_;
  std::unique_ptr<HMatrixLU> h_;
  SampledResidual residual_;
  HMatrixReport report_;
};

namespace {

// What compute_greens_functions() and StreamedGreensFunctions share: A assembled with `rbvp`'s R
// columns, the caller's fields and the body force's particular data, factored into `factor`, and all
// of them solved. The body force solves the homogeneous problem for the data minus the particular
// field's data, then adds the particular unknowns back (docs/algorithms.md §4): B = v_p + A^-1 R (-vbar_p).
// With the hierarchical-matrix solver the same sweep of whole rows keeps A's diagonal blocks and
// the residual check's rows instead of A, whose H-matrix is then assembled block by block.
// Fills out's timings, rcond_1, responses and body force (out.material set); returns R's columns solved.
Eigen::MatrixXd assemble_and_solve(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed,
                                   const GreensRequest& request, RbvpRequest rbvp, const GreensOptions& options,
                                   BemFactor& factor, GreensFunctions& out) {
  BodyForceParticular particular;
  Eigen::MatrixXd minus_particular_data;
  if (request.specified.size() > 0) rbvp.specified.emplace_back(request.specified);
  if (request.body_force) {
    out.body_force_origin = vertex_centroid(mesh);
    particular = body_force_particular(mesh, fixed, out.material.poisson_ratio, out.body_force_origin);
    minus_particular_data = -particular.specified;
    rbvp.specified.emplace_back(minus_particular_data);
  }
  if (factor.hmatrix()) {
    validate_hmatrix_options(options.hmatrix, "hierarchical-matrix solver");
    require_hmatrix();  // before the sweep of whole rows, not after it
    rbvp.form_a = false;
    rbvp.a_row_nodes = residual_sample(mesh.num_vertices(), options.hmatrix.residual_vertices);
  }
  auto t0 = std::chrono::steady_clock::now();
  RbvpSystem sys = assemble_rbvp(mesh, fixed, out.material.poisson_ratio, rbvp, options.assembly);
  out.timings.assembly_seconds = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  if (factor.hmatrix()) {
    const RbvpBlocks blocks(mesh, fixed, out.material.poisson_ratio, std::move(sys.a_diagonal),
                            options.assembly.quadrature);
    factor.factor_hmatrix(mesh, blocks, SampledResidual(rbvp.a_row_nodes, std::move(sys.a_rows)));
    out.timings.assembly_seconds += factor.report().entries_seconds;
    out.timings.factor_seconds = seconds_since(t0) - factor.report().entries_seconds;
  } else {
    factor.factor_dense(std::move(sys.A));
    out.timings.factor_seconds = seconds_since(t0);
  }
  out.rcond_1 = factor.rcond_1();
  t0 = std::chrono::steady_clock::now();
  factor.solve_in_place(sys.r_columns);
  for (Eigen::MatrixXd& block : sys.r_specified) factor.solve_in_place(block);
  out.timings.solve_seconds = seconds_since(t0);
  std::size_t b = 0;
  if (request.specified.size() > 0) out.responses = std::move(sys.r_specified[b++]);
  if (request.body_force) out.body_force = std::move(sys.r_specified[b++]) + particular.unknowns;
  return std::move(sys.r_columns);
}

}  // namespace

BodyForceParticular body_force_particular(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed,
                                          double poisson_ratio, const Eigen::Vector3d& origin) {
  const int n = mesh.num_vertices();
  // Area-weighted mean normals: sum of (area x unit normal) = half the cross products.
  MatrixX3d area_normal = MatrixX3d::Zero(n, 3);
  Eigen::VectorXd area = Eigen::VectorXd::Zero(n);
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::RowVector3d p0 = mesh.V.row(mesh.F(f, 0)), p1 = mesh.V.row(mesh.F(f, 1)),
                             p2 = mesh.V.row(mesh.F(f, 2));
    const Eigen::RowVector3d c = 0.5 * (p1 - p0).cross(p2 - p0);
    for (int k = 0; k < 3; ++k) {
      area_normal.row(mesh.F(f, k)) += c;
      area[mesh.F(f, k)] += c.norm();
    }
  }
  BodyForceParticular out{Eigen::MatrixXd(3 * n, 3), Eigen::MatrixXd(3 * n, 3)};
  const double a = 1.0 - 2.0 * poisson_ratio;
  for (int c = 0; c < 3; ++c) {
    const Eigen::Vector3d b = Eigen::Vector3d::Unit(c);
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector3d x = mesh.V.row(j).transpose() - origin;
      const Eigen::Vector3d up = -a * (b.dot(x) * x - 0.5 * x.squaredNorm() * b);
      const Eigen::Vector3d normal = area_normal.row(j).transpose() / area[j];
      const Eigen::Vector3d pp = -b.dot(x) * normal;
      const bool is_fixed = fixed[static_cast<std::size_t>(j)] != 0;
      out.specified.block<3, 1>(3 * j, c) = is_fixed ? up : pp;
      out.unknowns.block<3, 1>(3 * j, c) = is_fixed ? pp : up;
    }
  }
  return out;
}

GreensMemory predict_greens_memory(std::int64_t num_vertices, std::int64_t num_fixed, GreensColumns columns,
                                   std::int64_t num_specified, bool body_force, const GreensOptions& options) {
  const std::int64_t m = 3 * num_vertices, d = sizeof(double);
  const std::int64_t column_nodes = columns == GreensColumns::all_nodes    ? num_vertices
                                    : columns == GreensColumns::free_nodes ? num_vertices - num_fixed
                                                                           : 0;
  const std::int64_t body = body_force ? 3 : 0;
  GreensMemory mem;
  mem.system_bytes = DenseLU::bytes(m);
  mem.rhs_bytes = m * (3 * column_nodes + num_specified + body) * d;
  // Assembly rows (g, h, r per thread) and the particular solution's two 3n x 3 matrices.
  mem.workspace_bytes =
      rbvp_assembly_bytes(num_vertices, 0, 0, options.assembly.threads) - m * m * d + (body_force ? 2 * m * 3 * d : 0);
  mem.input_bytes = m * num_specified * d;
  if (options.solver == BemSolver::hmatrix)  // A's H-matrix is reported once assembled, not predicted
    mem.system_bytes = 3 * m * d + 3 * std::int64_t{options.hmatrix.residual_vertices} * m * d;
  return mem;
}

GreensFunctions compute_greens_functions(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed,
                                         const Material& material, const GreensRequest& request,
                                         const GreensOptions& options) {
  check_request(mesh, fixed, material, request);
  if (options.solver == BemSolver::hmatrix) {  // every column in one batch of the streamed solver
    StreamedGreensFunctions streamed(mesh, fixed, material, request, options);
    Eigen::MatrixXd xi = streamed.solve(0, streamed.block_columns());
    GreensFunctions out = streamed.finish();
    out.xi = std::move(xi);
    return out;
  }
  set_blas_threads(options.blas_threads);

  GreensFunctions out;
  out.material = material;
  out.column_nodes = column_nodes_of(fixed, request.columns);
  RbvpRequest rbvp;
  rbvp.r_column_nodes = out.column_nodes;
  // The conditioning check's rim columns (unit displacements at the support's rim), appended
  // unless the request has them: 3 |rim| more solves with the same LU.
  std::vector<std::int32_t> rim;
  std::vector<Eigen::Index> free_columns, rim_columns;
  for (std::size_t c = 0; c < out.column_nodes.size(); ++c)
    if (!fixed[static_cast<std::size_t>(out.column_nodes[c])]) free_columns.push_back(static_cast<Eigen::Index>(c));
  if (!free_columns.empty()) {
    rim = support_rim(mesh, fixed);
    for (std::int32_t v : rim) {
      const auto it = std::lower_bound(out.column_nodes.begin(), out.column_nodes.end(), v);
      if (it != out.column_nodes.end() && *it == v) {
        rim_columns.push_back(it - out.column_nodes.begin());
      } else {
        rim_columns.push_back(static_cast<Eigen::Index>(rbvp.r_column_nodes.size()));
        rbvp.r_column_nodes.push_back(v);
      }
    }
  }
  BemFactor factor(options);
  Eigen::MatrixXd r_columns = assemble_and_solve(mesh, fixed, request, std::move(rbvp), options, factor, out);
  if (!free_columns.empty()) {
    out.rim_change = rim_release_change(r_columns, free_columns, rim_columns, rim, fixed);
    out.rim_vertices = static_cast<std::int64_t>(rim.size());
  }
  r_columns.conservativeResize(Eigen::NoChange, 3 * static_cast<Eigen::Index>(out.column_nodes.size()));
  out.xi = std::move(r_columns);
  detail(
      "BEM Green's functions: {} vertices, {} columns, rcond_1(A) {:.3g}, rim change {:.3g}; "
      "assembly {:.2f} s, LU {:.2f} s, solve {:.2f} s",
      mesh.num_vertices(), out.xi.cols(), out.rcond_1, out.rim_change, out.timings.assembly_seconds,
      out.timings.factor_seconds, out.timings.solve_seconds);
  return out;
}

StreamedGreensFunctions::StreamedGreensFunctions(const TriMesh& mesh, std::vector<std::uint8_t> fixed,
                                                 const Material& material, const GreensRequest& request,
                                                 const GreensOptions& options)
    : mesh_(mesh), fixed_(std::move(fixed)), options_(options) {
  check_request(mesh_, fixed_, material, request);
  set_blas_threads(options.blas_threads);
  out_.material = material;
  out_.column_nodes = column_nodes_of(fixed_, request.columns);
  for (std::size_t c = 0; c < out_.column_nodes.size(); ++c)
    if (!fixed_[static_cast<std::size_t>(out_.column_nodes[c])]) free_columns_.push_back(static_cast<Eigen::Index>(c));
  // As compute_greens_functions(), but R's block columns of the GF nodes are left to solve():
  // only the rim's (the conditioning check) are assembled with A.
  RbvpRequest rbvp;
  if (!free_columns_.empty()) rbvp.r_column_nodes = support_rim(mesh_, fixed_);
  std::vector<std::int32_t> rim = rbvp.r_column_nodes;
  factor_ = std::make_unique<BemFactor>(options_);
  Eigen::MatrixXd rim_columns = assemble_and_solve(mesh_, fixed_, request, std::move(rbvp), options_, *factor_, out_);
  if (!free_columns_.empty()) {
    out_.rim_vertices = static_cast<std::int64_t>(rim.size());
    rim_change_ = std::make_unique<RimReleaseChange>(std::move(rim_columns), std::move(rim), fixed_);
  }
  options_.assembly.progress_label.clear();  // the caller reports the batches
}

Eigen::MatrixXd StreamedGreensFunctions::solve(Eigen::Index first, Eigen::Index count) {
  if (first < 0 || count < 0 || first + count > block_columns())
    throw Error(fmt::format("streamed GFs: block columns [{}, {}) of {}", first, first + count, block_columns()));
  const auto begin = out_.column_nodes.begin() + first;
  const std::vector<std::int32_t> nodes(begin, begin + count);
  auto t0 = std::chrono::steady_clock::now();
  Eigen::MatrixXd x = assemble_r_columns(mesh_, fixed_, out_.material.poisson_ratio, nodes, options_.assembly);
  out_.timings.assembly_seconds += seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  factor_->solve_in_place(x);
  out_.timings.solve_seconds += seconds_since(t0);
  if (rim_change_) {
    std::vector<Eigen::Index> loads;
    for (Eigen::Index c = first; c < first + count; ++c)
      if (std::binary_search(free_columns_.begin(), free_columns_.end(), c)) loads.push_back(c - first);
    rim_change_->add(x, loads);
  }
  solved_ += count;
  right_hand_sides_ += x.cols();
  return x;
}

Eigen::MatrixXd StreamedGreensFunctions::solve_fields(const std::vector<std::int32_t>& nodes,
                                                      const Eigen::Ref<const Eigen::MatrixXd>& fields_at_nodes) {
  auto t0 = std::chrono::steady_clock::now();
  Eigen::MatrixXd x =
      assemble_r_products(mesh_, fixed_, out_.material.poisson_ratio, nodes, fields_at_nodes, options_.assembly);
  out_.timings.assembly_seconds += seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  factor_->solve_in_place(x);
  out_.timings.solve_seconds += seconds_since(t0);
  right_hand_sides_ += x.cols();
  return x;
}

StreamedGreensFunctions::Share StreamedGreensFunctions::share() const {
  Share s;
  if (rim_change_) s.rim = rim_change_->sums();
  s.solved_columns = solved_;
  s.right_hand_sides = right_hand_sides_;
  if (factor_->hmatrix()) s.hmatrix_max_residual = factor_->report().max_residual;
  return s;
}

void StreamedGreensFunctions::merge_share(const Share& other) {
  if (rim_change_) rim_change_->merge(other.rim);
  solved_ += other.solved_columns;
  right_hand_sides_ += other.right_hand_sides;
  factor_->merge_solves(other.right_hand_sides, other.hmatrix_max_residual);
}

StreamedGreensFunctions::~StreamedGreensFunctions() = default;

GreensFunctions StreamedGreensFunctions::finish() {
  if (rim_change_ && solved_ == block_columns()) out_.rim_change = rim_change_->value();
  if (factor_ && factor_->hmatrix()) {
    out_.hmatrix = factor_->report();
    const HMatrixReport& h = *out_.hmatrix;
    detail(
        "hierarchical-matrix solver ({}, epsilon {:g}): A stored in {:.3g}% of its dense entries, its H-LU in "
        "{:.3g}%; {} right-hand sides, largest sampled relative residual {:.3g}",
        h.library, h.epsilon, 100.0 * static_cast<double>(h.assembled_entries) / static_cast<double>(h.dense_entries),
        100.0 * static_cast<double>(h.factor_entries) / static_cast<double>(h.dense_entries), h.solved_columns,
        h.max_residual);
  }
  detail(
      "BEM Green's functions (streamed): {} vertices, {} block columns, rcond_1(A) {:.3g}, rim change {:.3g}; "
      "assembly {:.2f} s, LU {:.2f} s, solve {:.2f} s",
      mesh_.num_vertices(), block_columns(), out_.rcond_1, out_.rim_change, out_.timings.assembly_seconds,
      out_.timings.factor_seconds, out_.timings.solve_seconds);
  return std::move(out_);
}

std::int64_t predict_streamed_greens_memory(std::int64_t num_vertices, std::int64_t num_rim, std::int64_t num_specified,
                                            bool body_force, std::int64_t batch_columns, const GreensOptions& options) {
  const std::int64_t m = 3 * num_vertices, d = sizeof(double);
  const std::int64_t body = body_force ? 3 : 0;
  // A and its rows of assembly, the rim's R columns, R * specified (and the particular data).
  std::int64_t bytes = rbvp_assembly_bytes(num_vertices, num_rim, num_specified + body, options.assembly.threads);
  bytes += 4 * m;                                            // the pivots
  bytes += m * num_specified * d;                            // the caller's specified fields
  bytes += body_force ? 2 * m * 3 * d : 0;                   // the particular solution
  bytes += m * 3 * batch_columns * d;                        // one batch
  bytes += m * 3 * num_rim * d + 9 * num_rim * num_rim * d;  // X kept for the rim change, X_RR's LU
  if (options.solver == BemSolver::hmatrix) {
    bytes -= m * m * d + 4 * m;  // no dense A: its diagonal blocks and the residual check's rows instead
    bytes += 3 * m * d + 3 * std::int64_t{options.hmatrix.residual_vertices} * m * d;
  }
  return bytes;
}

}  // namespace gf
