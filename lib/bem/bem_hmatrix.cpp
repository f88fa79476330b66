#include "gf/bem/bem_hmatrix.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>

#include <fmt/core.h>

#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/core/log.h"

#ifdef GF_HAVE_HMAT
#include <hmat/hmat.h>
#endif

namespace gf {

std::string to_string(BemSolver solver) { return solver == BemSolver::hmatrix ? "hmatrix" : "dense"; }

BemSolver bem_solver_from_string(const std::string& text) {
  if (text == "dense") return BemSolver::dense_lu;
  if (text == "hmatrix") return BemSolver::hmatrix;
  throw UsageError(fmt::format("unknown BEM solver '{}' (dense or hmatrix)", text));
}

void validate_hmatrix_options(const HMatrixOptions& o, const std::string& name) {
  if (!(o.epsilon > 0 && o.epsilon < 0.1))
    throw Error(fmt::format("{}: the hierarchical-matrix tolerance {} is outside (0, 0.1)", name, o.epsilon));
  if (!(o.eta > 0)) throw Error(fmt::format("{}: the admissibility parameter eta {} is not positive", name, o.eta));
  if (o.leaf_size < 3) throw Error(fmt::format("{}: a cluster-tree leaf of {} unknowns is below 3", name, o.leaf_size));
  if (o.residual_vertices < 1)
    throw Error(fmt::format("{}: the residual check needs at least one vertex, not {}", name, o.residual_vertices));
  if (!(o.max_residual_factor >= 1))
    throw Error(fmt::format("{}: the residual bound factor {} is below 1", name, o.max_residual_factor));
}

std::vector<std::int32_t> residual_sample(std::int32_t num_vertices, int count) {
  std::vector<std::int32_t> out;
  const std::int64_t k = std::min<std::int64_t>(count, num_vertices);
  for (std::int64_t c = 0; c < k; ++c) out.push_back(static_cast<std::int32_t>((2 * c + 1) * num_vertices / (2 * k)));
  return out;
}

SampledResidual::SampledResidual(std::vector<std::int32_t> row_vertices, Eigen::MatrixXd a_rows)
    : rows_(std::move(row_vertices)), a_rows_(std::move(a_rows)) {
  if (a_rows_.rows() != 3 * static_cast<Eigen::Index>(rows_.size()) || a_rows_.cols() % 3 != 0)
    throw Error(
        fmt::format("residual check: {} x {} rows of A for {} vertices", a_rows_.rows(), a_rows_.cols(), rows_.size()));
}

SampledResidual::Before SampledResidual::before(const Eigen::MatrixXd& b) const {
  Before out;
  out.rows.resize(3 * static_cast<Eigen::Index>(rows_.size()), b.cols());
  for (std::size_t r = 0; r < rows_.size(); ++r)
    out.rows.middleRows<3>(3 * static_cast<Eigen::Index>(r)) = b.middleRows<3>(3 * static_cast<Eigen::Index>(rows_[r]));
  out.norm2 = b.squaredNorm();
  return out;
}

double SampledResidual::residual(const Before& b, const Eigen::MatrixXd& x) const {
  if (rows_.empty() || !(b.norm2 > 0)) return 0.0;
  const double n = static_cast<double>(a_rows_.cols() / 3);
  const double r2 = (a_rows_ * x - b.rows).squaredNorm();
  return std::sqrt(n / static_cast<double>(rows_.size()) * r2 / b.norm2);
}

#ifdef GF_HAVE_HMAT

bool hmatrix_available() { return true; }
void require_hmatrix() {}
std::string hmatrix_library() { return std::string("hmat-oss ") + hmat_get_version(); }

namespace {

// One block of the H-matrix being assembled: its rows and columns in the caller's numbering, and
// the last whole row / column vertex integrated (ACA+ asks for the three unknowns of a vertex one
// after another; a vertex's three rows cost the same integrals as one).
struct BlockJob {
  const RbvpBlocks* blocks = nullptr;
  std::exception_ptr* failure = nullptr;
  std::mutex* failure_mutex = nullptr;
  int row_start = 0, row_count = 0, col_start = 0, col_count = 0;
  const int* row_client = nullptr;  // hmat index -> scalar unknown
  const int* col_client = nullptr;
  std::int32_t cached_row_vertex = -1, cached_col_vertex = -1;
  Eigen::MatrixXd cached_row, cached_col;  // 3 x 3|col vertices|, 3|row vertices| x 3
  std::vector<std::int32_t> all_row_vertices, all_col_vertices;
  std::vector<int> row_slot, col_slot;  // per block row / column: its vertex's place in all_*_vertices
};

// The distinct vertices of scalar unknowns client[start .. start + count), in order of appearance,
// and each unknown's place among them.
void vertices_of(const int* client, int start, int count, std::vector<std::int32_t>& vertices, std::vector<int>& slot) {
  vertices.clear();
  slot.resize(static_cast<std::size_t>(count));
  for (int k = 0; k < count; ++k) {
    const std::int32_t v = client[start + k] / 3;
    const auto it = std::find(
        vertices.end() - std::min<std::ptrdiff_t>(3, static_cast<std::ptrdiff_t>(vertices.size())), vertices.end(), v);
    if (it != vertices.end()) {
      slot[static_cast<std::size_t>(k)] = static_cast<int>(it - vertices.begin());
    } else {
      slot[static_cast<std::size_t>(k)] = static_cast<int>(vertices.size());
      vertices.push_back(v);
    }
  }
}

void release_job(void* data) { delete static_cast<BlockJob*>(data); }

void prepare_block(int row_start, int row_count, int col_start, int col_count, int* row_hmat2client,
                   int* /*row_client2hmat*/, int* col_hmat2client, int* /*col_client2hmat*/, void* context,
                   hmat_block_info_t* info) {
  auto* job = new BlockJob(*static_cast<const BlockJob*>(context));
  job->row_start = row_start;
  job->row_count = row_count;
  job->col_start = col_start;
  job->col_count = col_count;
  job->row_client = row_hmat2client;
  job->col_client = col_hmat2client;
  info->user_data = job;
  info->release_user_data = release_job;
  info->block_type = hmat_block_full;
}

void compute_block(void* data, int row0, int nrows, int col0, int ncols, void* values) {
  auto& job = *static_cast<BlockJob*>(data);
  double* out = static_cast<double*>(values);
  try {
    // Block rows row0.. of this job are hmat rows job.row_start + row0..; their vertices' blocks
    // are integrated once, then each scalar entry is picked from its vertex block.
    std::vector<std::int32_t> rv, cv;
    std::vector<int> rslot, cslot;
    Eigen::MatrixXd block;
    if (nrows == 1 && ncols == job.col_count) {  // one whole row (ACA+)
      const std::int32_t v = job.row_client[job.row_start + row0] / 3;
      if (job.all_col_vertices.empty())
        vertices_of(job.col_client, job.col_start, job.col_count, job.all_col_vertices, job.col_slot);
      if (v != job.cached_row_vertex) {
        job.blocks->blocks({v}, job.all_col_vertices, job.cached_row);
        job.cached_row_vertex = v;
      }
      const int axis = job.row_client[job.row_start + row0] % 3;
      for (int c = 0; c < ncols; ++c)
        out[c] =
            job.cached_row(axis, 3 * job.col_slot[static_cast<std::size_t>(c)] + job.col_client[job.col_start + c] % 3);
      return;
    }
    if (ncols == 1 && nrows == job.row_count) {  // one whole column (ACA+)
      const std::int32_t v = job.col_client[job.col_start + col0] / 3;
      if (job.all_row_vertices.empty())
        vertices_of(job.row_client, job.row_start, job.row_count, job.all_row_vertices, job.row_slot);
      if (v != job.cached_col_vertex) {
        job.blocks->blocks(job.all_row_vertices, {v}, job.cached_col);
        job.cached_col_vertex = v;
      }
      const int axis = job.col_client[job.col_start + col0] % 3;
      for (int r = 0; r < nrows; ++r)
        out[r] =
            job.cached_col(3 * job.row_slot[static_cast<std::size_t>(r)] + job.row_client[job.row_start + r] % 3, axis);
      return;
    }
    vertices_of(job.row_client, job.row_start + row0, nrows, rv, rslot);
    vertices_of(job.col_client, job.col_start + col0, ncols, cv, cslot);
    job.blocks->blocks(rv, cv, block);
    for (int c = 0; c < ncols; ++c) {
      const Eigen::Index col = 3 * cslot[static_cast<std::size_t>(c)] + job.col_client[job.col_start + col0 + c] % 3;
      for (int r = 0; r < nrows; ++r)
        out[static_cast<std::size_t>(c) * static_cast<std::size_t>(nrows) + static_cast<std::size_t>(r)] =
            block(3 * rslot[static_cast<std::size_t>(r)] + job.row_client[job.row_start + row0 + r] % 3, col);
    }
  } catch (...) {
    // No exception may cross hmat-oss's C frames: the first is kept and rethrown after assembly.
    std::lock_guard<std::mutex> lock(*job.failure_mutex);
    if (!*job.failure) *job.failure = std::current_exception();
    std::fill(out, out + static_cast<std::size_t>(nrows) * static_cast<std::size_t>(ncols), 0.0);
  }
}

hmat_interface_t& hmat_interface() {
  static hmat_interface_t iface;
  static std::once_flag once;
  std::call_once(once, [] {
    hmat_init_default_interface(&iface, HMAT_DOUBLE_PRECISION);
    if (iface.init() != 0) throw Error("hmat-oss: the library failed to initialise");
  });
  return iface;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

struct HMatrixLU::Impl {
  hmat_interface_t* iface = nullptr;
  hmat_cluster_tree_t* tree = nullptr;
  hmat_matrix_t* matrix = nullptr;
  Eigen::Index size = 0;
  HMatrixReport report;
  ~Impl() {
    if (matrix) iface->destroy(matrix);
    if (tree) hmat_delete_cluster_tree(tree);
  }
};

namespace {
// hmat-oss assembles and factors sequentially, calling BLAS on leaf-sized blocks: a second OpenBLAS
// thread only spins beside it (Dragon 3: 261 s of system time). One thread while this scope lasts,
// then the caller's count again: the solves' products span a whole batch of right-hand sides, and
// there OpenBLAS's threads pay.
class OneBlasThread {
 public:
  OneBlasThread() : before_(blas_threads()) { set_blas_threads(1); }
  ~OneBlasThread() { set_blas_threads(before_); }
  OneBlasThread(const OneBlasThread&) = delete;
  OneBlasThread& operator=(const OneBlasThread&) = delete;

 private:
  int before_;
};
}  // namespace

HMatrixLU::HMatrixLU(const TriMesh& mesh, const RbvpBlocks& blocks, const HMatrixOptions& options)
    : impl_(std::make_unique<Impl>()) {
  validate_hmatrix_options(options, "hierarchical-matrix solver");
  const OneBlasThread sequential;
  const int n = mesh.num_vertices();
  if (blocks.num_vertices() != n)
    throw Error(
        fmt::format("hierarchical-matrix solver: entries of {} vertices for a mesh of {}", blocks.num_vertices(), n));
  Impl& d = *impl_;
  d.iface = &hmat_interface();
  d.size = 3 * static_cast<Eigen::Index>(n);
  const auto t0 = std::chrono::steady_clock::now();

  hmat_settings_t settings;
  hmat_get_parameters(&settings);
  settings.maxLeafSize = options.leaf_size;
  if (hmat_set_parameters(&settings) != 0) throw Error("hmat-oss: rejected the cluster-tree leaf size");
  // Three unknowns per vertex, at the vertex.
  std::vector<double> points(static_cast<std::size_t>(3 * d.size));
  for (Eigen::Index s = 0; s < d.size; ++s)
    for (int a = 0; a < 3; ++a) points[static_cast<std::size_t>(3 * s + a)] = mesh.V(s / 3, a);
  hmat_clustering_algorithm_t* median = hmat_create_clustering_median();
  hmat_clustering_algorithm_t* clustering = hmat_create_clustering_max_dof(median, options.leaf_size);
  d.tree = hmat_create_cluster_tree(points.data(), 3, static_cast<int>(d.size), clustering);
  hmat_delete_clustering(clustering);
  hmat_delete_clustering(median);
  if (!d.tree) throw Error("hmat-oss: the cluster tree could not be built");
  hmat_admissibility_t* admissibility = hmat_create_admissibility_standard(options.eta);
  d.matrix = d.iface->create_empty_hmatrix_admissibility(d.tree, d.tree, 0, admissibility);
  hmat_delete_admissibility(admissibility);
  if (!d.matrix) throw Error("hmat-oss: the H-matrix could not be created");
  d.iface->set_low_rank_epsilon(d.matrix, options.epsilon);

  std::exception_ptr failure;
  std::mutex failure_mutex;
  BlockJob prototype;
  prototype.blocks = &blocks;
  prototype.failure = &failure;
  prototype.failure_mutex = &failure_mutex;
  hmat_assemble_context_t assemble;
  hmat_assemble_context_init(&assemble);
  assemble.user_context = &prototype;
  assemble.prepare = prepare_block;
  assemble.block_compute = compute_block;
  assemble.compression = hmat_create_compression_aca_plus(options.epsilon);
  assemble.lower_symmetric = 0;
  assemble.factorization = hmat_factorization_none;
  assemble.progress = nullptr;  // hmat-oss would print to stdout, which is the tools' data
  const int assembled = d.iface->assemble_generic(d.matrix, &assemble);
  hmat_delete_compression(assemble.compression);
  if (failure) std::rethrow_exception(failure);
  if (assembled != 0) throw Error(fmt::format("hmat-oss: the H-matrix assembly failed (code {})", assembled));

  hmat_info_t info;
  d.iface->get_info(d.matrix, &info);
  HMatrixReport& r = d.report;
  r.library = hmatrix_library();
  r.epsilon = options.epsilon;
  r.eta = options.eta;
  r.leaf_size = options.leaf_size;
  r.dense_entries = static_cast<std::int64_t>(d.size) * static_cast<std::int64_t>(d.size);
  r.assembled_entries = static_cast<std::int64_t>(info.compressed_size);
  r.full_blocks = static_cast<std::int64_t>(info.full_count);
  r.low_rank_blocks = static_cast<std::int64_t>(info.rk_count);
  r.entries_seconds = seconds_since(t0);

  hmat_factorization_context_t factor;
  hmat_factorization_context_init(&factor);
  factor.factorization = hmat_factorization_lu;
  factor.progress = nullptr;
  const int factored = d.iface->factorize_generic(d.matrix, &factor);
  if (factored != 0) throw Error(fmt::format("hmat-oss: the H-LU factorisation failed (code {})", factored));
  d.iface->get_info(d.matrix, &info);
  r.factor_entries = static_cast<std::int64_t>(info.compressed_size);
  // A large model's run is hours long and prints its figures at the end: these now.
  const auto dense = static_cast<double>(r.dense_entries);
  notice(
      "hierarchical-matrix solver: the system in {:.3g}% of its dense entries ({:.3g} GB), its H-LU factors in "
      "{:.3g}% ({:.3g} GB); entries and factorisation {:.0f} s",
      100.0 * static_cast<double>(r.assembled_entries) / dense, 8e-9 * static_cast<double>(r.assembled_entries),
      100.0 * static_cast<double>(r.factor_entries) / dense, 8e-9 * static_cast<double>(r.factor_entries),
      seconds_since(t0));
}

HMatrixLU::~HMatrixLU() = default;

Eigen::Index HMatrixLU::size() const { return impl_->size; }

void HMatrixLU::solve_in_place(Eigen::MatrixXd& rhs) const {
  if (rhs.rows() != impl_->size)
    throw Error(fmt::format("hierarchical-matrix solve: {} rows, expected {}", rhs.rows(), impl_->size));
  if (rhs.cols() == 0) return;
  if (impl_->iface->solve_systems(impl_->matrix, rhs.data(), static_cast<int>(rhs.cols())) != 0)
    throw Error("hmat-oss: the H-LU solve failed");
}

const HMatrixReport& HMatrixLU::report() const { return impl_->report; }

#else  // built without hmat-oss

bool hmatrix_available() { return false; }
std::string hmatrix_library() { return ""; }

struct HMatrixLU::Impl {};

void require_hmatrix() {
  throw Error(
      "this build of gf lacks the hierarchical-matrix solver: hmat-oss (Debian's libhmat-oss-dev) was not found "
      "when it was configured; install it and reconfigure, or use the dense solver");
}

HMatrixLU::HMatrixLU(const TriMesh&, const RbvpBlocks&, const HMatrixOptions&) { require_hmatrix(); }
HMatrixLU::~HMatrixLU() = default;
Eigen::Index HMatrixLU::size() const { return 0; }
void HMatrixLU::solve_in_place(Eigen::MatrixXd&) const {}
const HMatrixReport& HMatrixLU::report() const {
  static const HMatrixReport none;
  return none;
}

#endif

}  // namespace gf
