#include "gf/runtime/greens_operator.h"

#include <algorithm>
#include <cstring>
#include <type_traits>
#if defined(__AVX__)
#include <immintrin.h>
#endif

#include <fmt/core.h>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/hier_greens_file.h"
#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/core/error.h"
#include "gf/models/hierarchical_model.h"
#include "gf/wavelets/selective_reconstruction.h"

namespace gf {

namespace {

// Mesh, support, material and the rows; the columns are registered per level by the caller.
void init_common(const formats::GreensFile& g, MultiresMesh& mesh, Support& support, Eigen::VectorXd& area, double& E,
                 double& nu, std::string& method, std::vector<std::int32_t>& row_of_vertex, std::int64_t& num_free,
                 std::string* discretisation = nullptr) {
  method = g.method;
  if (discretisation) *discretisation = g.discretisation;
  if (!g.mesh.support) throw Error("the model has no support");
  mesh = g.mesh.mesh;
  support = *g.mesh.support;
  area = g.nodal_area;
  E = g.material.youngs_modulus;
  nu = g.material.poisson_ratio;
  const std::int64_t n = mesh.num_vertices();
  row_of_vertex.assign(static_cast<std::size_t>(n), -1);
  for (std::size_t r = 0; r < g.row_vertices.size(); ++r)
    row_of_vertex[g.row_vertices[r]] = static_cast<std::int32_t>(r);
  num_free = g.num_free;
}

int file_level(const formats::GreensFile& g) {
  const int L = g.mesh.mesh.levels;
  return g.level < 0 || g.level >= L ? L : g.level;
}

}  // namespace

void GreensOperator::add_level(int level, const std::vector<std::int32_t>& column_vertices,
                               Eigen::VectorXd phi_integral) {
  const std::int64_t n = num_vertices();
  if (static_cast<int>(column_of_vertex_.size()) <= level) {
    column_of_vertex_.resize(static_cast<std::size_t>(level) + 1);
    phi_integral_.resize(static_cast<std::size_t>(level) + 1);
  }
  std::vector<std::int32_t>& cov = column_of_vertex_[static_cast<std::size_t>(level)];
  cov.assign(static_cast<std::size_t>(n), -1);
  for (std::size_t c = 0; c < column_vertices.size(); ++c) {
    const std::int32_t v = column_vertices[c];
    if (v < 0 || v >= n)
      throw Error(fmt::format("GF column {} of level {} belongs to vertex {}, not in the mesh", c, level, v));
    // The runtime switches free vertices only: columns of fixed vertices (--columns all) are not used.
    if (!support_.fixed[v]) cov[v] = static_cast<std::int32_t>(c);
  }
  if (level < mesh_.levels && phi_integral.size() != static_cast<Eigen::Index>(column_vertices.size()))
    throw Error(
        fmt::format("level {}: {} basis integrals for {} columns", level, phi_integral.size(), column_vertices.size()));
  phi_integral_[static_cast<std::size_t>(level)] = std::move(phi_integral);
  top_level_ = std::max(top_level_, level);
}

void GreensOperator::build_bases(HierarchicalFilter filter) {
  free_domain_ = support_.free_domain();
  basis_.assign(column_of_vertex_.size(), {});
  bool any = false;
  for (std::size_t l = 0; l < column_of_vertex_.size(); ++l)
    any |= !column_of_vertex_[l].empty() && static_cast<int>(l) < mesh_.levels;
  if (!any) return;
  const HierarchicalBasis H(mesh_, support_, filter);
  for (std::size_t l = 0; l < column_of_vertex_.size(); ++l)
    if (!column_of_vertex_[l].empty() && static_cast<int>(l) < mesh_.levels) {
      basis_[l] = H.basis(static_cast<int>(l));
      if (phi_integral_[l].size() == 0) phi_integral_[l] = H.integrals(static_cast<int>(l), nodal_area_);
    }
}

std::int32_t GreensOperator::column_index(std::int32_t vertex, int level) const {
  level = resolve_level(level);
  if (vertex < 0 || vertex >= num_vertices())
    throw Error(fmt::format("vertex {} is not in the mesh ({} vertices)", vertex, num_vertices()));
  if (!has_level(level))
    throw Error(fmt::format("the model has no GFs of constraint level {} (levels stored: {})", level, levels_text()));
  const std::int32_t c = column_of_vertex_[static_cast<std::size_t>(level)][vertex];
  if (c < 0) {
    if (is_fixed(vertex)) throw Error(fmt::format("vertex {} is fixed by the support", vertex));
    if (level < mesh_.levels && mesh_.level_of(vertex) > level)
      throw Error(fmt::format("vertex {} is not a level-{} vertex (it appears at level {})", vertex, level,
                              mesh_.level_of(vertex)));
    throw Error(fmt::format("vertex {} has no GF column of level {} in this model", vertex, level));
  }
  return c;
}

std::string GreensOperator::levels_text() const {
  std::string t;
  for (std::size_t l = 0; l < column_of_vertex_.size(); ++l)
    if (!column_of_vertex_[l].empty()) t += (t.empty() ? "" : ", ") + std::to_string(l);
  return t.empty() ? "none" : t;
}

double GreensOperator::phi_integral(std::int32_t vertex, int level) const {
  level = resolve_level(level);
  const std::int32_t c = column_index(vertex, level);
  if (level >= mesh_.levels) return nodal_area_[vertex];
  return phi_integral_[static_cast<std::size_t>(level)][c];
}

void GreensOperator::basis_function(std::int32_t vertex, int level,
                                    std::vector<std::pair<std::int32_t, double>>& out) const {
  out.clear();
  level = resolve_level(level);
  const std::int32_t c = column_index(vertex, level);
  if (level >= mesh_.levels) {
    out.emplace_back(vertex, 1.0);
    return;
  }
  const auto& B = basis_[static_cast<std::size_t>(level)];
  for (Eigen::SparseMatrix<double>::InnerIterator it(B, c); it; ++it)
    if (it.value() != 0) out.emplace_back(free_domain_[static_cast<std::size_t>(it.row())], it.value());
}

double GreensOperator::column_error(std::int32_t vertex, int level) const {
  level = resolve_level(level);
  const std::int32_t c = column_index(vertex, level);
  if (static_cast<std::size_t>(level) >= column_error_.size()) return 0;
  const Eigen::VectorXd& e = column_error_[static_cast<std::size_t>(level)];
  return c < e.size() ? e[c] : 0.0;
}

Eigen::Matrix3d GreensOperator::block(std::int32_t row, std::int32_t column, int level) const {
  Eigen::MatrixXd out(3, 3);
  column_blocks(column, {row}, out, level);
  return out;
}

// ---------------------------------------------------------------------------------------------
// Dense

class DenseAccumulator final : public GreensAccumulator {
 public:
  explicit DenseAccumulator(const DenseGreensOperator& op) : op_(op), v_(Eigen::VectorXd::Zero(3 * op.num_vertices())) {
    pending_.reserve(kMaxPending + 1);
    slot_.resize(op.xi_.size());
    for (std::size_t l = 0; l < op.xi_.size(); ++l)
      if (op.xi_[l]) slot_[l].assign(static_cast<std::size_t>(op.xi_[l]->cols() / 3), -1);
  }

  void clear() override {
    if (!v_zero_) v_.setZero();  // a sum never flushed is still zero: 3n writes saved per rebuild
    v_zero_ = true;
    forget_pending();
    pending_body_.setZero();
  }
  void add(std::int32_t vertex, const Eigen::Vector3d& w, int level) override {
    level = op_.resolve_level(level);
    const std::int32_t c = op_.column_index(vertex, level);
    // A column already pending takes the new weight into its entry: the list stays as long as
    // the distinct columns changed since the last flush, however often they change (a probe
    // re-aims every contact normal each round), and a row costs that many blocks.
    std::int32_t& slot = slot_[static_cast<std::size_t>(level)][static_cast<std::size_t>(c)];
    if (slot >= 0) {
      pending_[static_cast<std::size_t>(slot)].w += w;
      return;
    }
    slot = static_cast<std::int32_t>(pending_.size());
    pending_.push_back({&op_.xi(level), c, level, w});
    // Sums are deferred so that a few rows cost only their blocks (selective evaluation); a long
    // list is summed now, which costs what a later all() would.
    if (pending_.size() > kMaxPending) flush();
  }
  void add_body_force(const Eigen::Vector3d& b) override {
    if (!op_.has_body_force()) throw Error("the model has no body-force columns (precomputed with --no-body-force)");
    pending_body_ += b;
  }
  Eigen::Vector3d row(std::int32_t vertex) override {
    const std::int64_t r = 3 * static_cast<std::int64_t>(op_.row_of_vertex_[vertex]);
    Eigen::Vector3d x = v_.segment<3>(r);
    for (const Term& t : pending_) x.noalias() += t.xi->block<3, 3>(r, 3 * static_cast<Eigen::Index>(t.column)) * t.w;
    if (pending_body_.squaredNorm() > 0) x.noalias() += op_.body_force_->block<3, 3>(r, 0) * pending_body_;
    return x;
  }
  void rows(const std::vector<std::int32_t>& vertices, Eigen::Ref<Eigen::MatrixXd> out) override {
    for (std::size_t a = 0; a < vertices.size(); ++a)
      out.row(static_cast<Eigen::Index>(a)) = row(vertices[a]).transpose();
  }
  void up_to_level(int level, Eigen::Ref<Eigen::MatrixXd> out) override {
    flush();
    const std::int64_t nl = op_.mesh().level_count[static_cast<std::size_t>(level)];
    for (std::int64_t v = 0; v < nl; ++v)
      out.row(v) = v_.segment<3>(3 * static_cast<std::int64_t>(op_.row_of_vertex_[v])).transpose();
  }
  void all(Eigen::Ref<Eigen::MatrixXd> out) override {
    flush();
    const std::int64_t n = op_.num_vertices();
    for (std::int64_t v = 0; v < n; ++v)
      out.row(v) = v_.segment<3>(3 * static_cast<std::int64_t>(op_.row_of_vertex_[v])).transpose();
  }

 private:
  static constexpr std::size_t kMaxPending = 256;
  struct Term {
    const Eigen::MatrixXd* xi;
    std::int32_t column;
    int level;
    Eigen::Vector3d w;
  };
  void forget_pending() {
    for (const Term& t : pending_) slot_[static_cast<std::size_t>(t.level)][static_cast<std::size_t>(t.column)] = -1;
    pending_.clear();
  }
  void flush() {
    if (!pending_.empty() || pending_body_.squaredNorm() > 0) v_zero_ = false;
    for (const Term& t : pending_) v_.noalias() += t.xi->middleCols<3>(3 * static_cast<Eigen::Index>(t.column)) * t.w;
    if (pending_body_.squaredNorm() > 0) v_.noalias() += *op_.body_force_ * pending_body_;
    forget_pending();
    pending_body_.setZero();
  }

  const DenseGreensOperator& op_;
  Eigen::VectorXd v_;  // materialised sum, domain order
  std::vector<Term> pending_;
  std::vector<std::vector<std::int32_t>> slot_;  // [level][column] -> index into pending_, -1
  bool v_zero_ = true;                           // v_ is all zero (nothing flushed since clear)
  Eigen::Vector3d pending_body_ = Eigen::Vector3d::Zero();
};

DenseGreensOperator::DenseGreensOperator(std::shared_ptr<const formats::GreensFile> greens) {
  const formats::GreensFile& g = *greens;
  init_common(g, mesh_, support_, nodal_area_, youngs_modulus_, poisson_ratio_, method_, row_of_vertex_, num_free_,
              &discretisation_);
  if (g.xi.cols() != 3 * static_cast<Eigen::Index>(g.column_vertices.size()) || g.xi.rows() != 3 * num_vertices())
    throw Error("the dense model's GF columns are not in memory");
  const int level = file_level(g);
  add_level(level, g.column_vertices);
  xi_.assign(static_cast<std::size_t>(level) + 1, nullptr);
  xi_[static_cast<std::size_t>(level)] = &g.xi;
  has_body_force_ = g.body_force.size() > 0;
  body_force_ = &g.body_force;
  build_bases(g.filter);
  files_.push_back(std::move(greens));
}

DenseGreensOperator::DenseGreensOperator(const formats::HierGreensFile& h) {
  if (!h.dense) throw Error("the hierarchy is stored as thresholded wavelet blocks: use the wavelet operator");
  init_common(h.greens, mesh_, support_, nodal_area_, youngs_modulus_, poisson_ratio_, method_, row_of_vertex_,
              num_free_, &discretisation_);
  xi_.assign(h.levels.size(), nullptr);
  for (std::size_t l = 0; l < h.levels.size(); ++l) {
    auto g = std::make_shared<formats::GreensFile>(level_greens_file(h, static_cast<int>(l)));
    add_level(static_cast<int>(l), h.levels[l].column_vertices,
              static_cast<int>(l) < mesh_.levels ? h.levels[l].phi_integral : Eigen::VectorXd());
    xi_[l] = &g->xi;
    if (!body_force_ && g->body_force.size() > 0) body_force_ = &g->body_force;
    files_.push_back(std::move(g));
  }
  has_body_force_ = body_force_ != nullptr;
  build_bases(h.filter);
}

std::unique_ptr<GreensAccumulator> DenseGreensOperator::accumulator() const {
  return std::make_unique<DenseAccumulator>(*this);
}

void DenseGreensOperator::column_blocks(std::int32_t column, const std::vector<std::int32_t>& rows,
                                        Eigen::Ref<Eigen::MatrixXd> out, int level) const {
  level = resolve_level(level);
  const std::int64_t c = 3 * static_cast<std::int64_t>(column_index(column, level));
  const Eigen::MatrixXd& X = xi(level);
  for (std::size_t a = 0; a < rows.size(); ++a)
    out.block<3, 3>(3 * static_cast<Eigen::Index>(a), 0) =
        X.block<3, 3>(3 * static_cast<std::int64_t>(row_of_vertex_[rows[a]]), c);
}

std::int64_t DenseGreensOperator::storage_bytes() const {
  std::int64_t b = body_force_ ? body_force_->size() * 8 : 0;
  for (const auto* x : xi_)
    if (x) b += x->size() * 8;
  return b;
}

// ---------------------------------------------------------------------------------------------
// Wavelet

// Per domain: CSC of 3x3 blocks with local rows, column-major within a block, so that the
// fast-summation kernel does each block as three 4-wide multiply-adds (one per block column)
// into a 4-double accumulator slot. float64 blocks (unthresholded models) are padded to 3 x 4
// (12 values, the 4th row zero); float32 blocks (thresholded models, streamed every frame) are
// not: 9 values, each block column read 4 wide with its neighbour's first value in the 4th lane,
// which the kernel multiplies by zero. pf has 3 zeros after the last block for that read.
struct DomainColumns {
  std::int64_t block_rows = 0;
  std::vector<std::int64_t> col_ptr{0};
  std::vector<std::int32_t> row;
  std::vector<float> pf;   // 9 per block and 3 zeros, or empty
  std::vector<double> pd;  // 12 per block, or empty
  bool is_double() const { return !pd.empty(); }
  std::int64_t nnz() const { return col_ptr.back(); }
  double at(std::int64_t k, int r, int c) const {
    return is_double() ? pd[12 * k + 4 * c + r] : static_cast<double>(pf[9 * k + 3 * c + r]);
  }
};

struct WaveletGreensOperator::Columns {
  DomainColumns free, fixed;
};
// For column_blocks: a zeroed buffer of one 3x3 block per vertex per domain (scatter) and its
// reconstructions (not thread-safe).
struct WaveletGreensOperator::Scratch : GreensOperator::ColumnScratch {
  std::vector<double> free, fixed;
  std::unique_ptr<SelectiveReconstruction> rec_free, rec_fixed;
};

namespace {

DomainColumns from_sparse(const SparseBlockColumns& s) {
  DomainColumns d;
  d.block_rows = s.block_rows;
  d.col_ptr = s.col_ptr;
  d.row = s.row;
  const std::int64_t nnz = s.nnz();
  // The file's float32 values as they are (widened to double exactly when summed): 36 bytes a
  // block against 96 for padded float64, and the fast summation of a held patch reads them every
  // frame.
  d.pf.assign(static_cast<std::size_t>(9 * nnz + 3), 0.0f);
  for (std::int64_t k = 0; k < nnz; ++k)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) d.pf[9 * k + 3 * c + r] = s.blocks[9 * k + 3 * r + c];
  return d;
}

// Every block of the rows [r0, r0 + rows) of a dense 3n x 3c matrix, float64.
DomainColumns from_dense(const Eigen::MatrixXd& X, std::int64_t r0, std::int64_t rows) {
  DomainColumns d;
  d.block_rows = rows;
  const std::int64_t c = X.cols() / 3;
  d.col_ptr.resize(static_cast<std::size_t>(c) + 1);
  d.row.resize(static_cast<std::size_t>(rows * c));
  d.pd.assign(static_cast<std::size_t>(12 * rows * c), 0.0);
  std::int64_t k = 0;
  for (std::int64_t j = 0; j < c; ++j) {
    d.col_ptr[j] = k;
    for (std::int64_t i = 0; i < rows; ++i, ++k) {
      d.row[k] = static_cast<std::int32_t>(i);
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) d.pd[12 * k + 4 * b + a] = X(3 * (r0 + i) + a, 3 * j + b);
    }
  }
  d.col_ptr[c] = k;
  return d;
}

typedef double v4d __attribute__((vector_size(32)));
typedef float v4f __attribute__((vector_size(16)));

// 4 floats at b (any alignment) widened to 4 doubles. With AVX this is one vcvtps2pd from memory:
// written generically, GCC 12's tuning for -march=native splits it into two 2-wide conversions and
// an insert per 4 values, which made float32 blocks no faster to sum than float64 ones.
// (Through a reference: a vector returned by value changes the ABI when AVX is off.)
inline void widen4(const float* b, v4d& out) {
#if defined(__AVX__)
  out = reinterpret_cast<v4d>(_mm256_cvtps_pd(_mm_loadu_ps(b)));
#else
  v4f f;
  std::memcpy(&f, b, sizeof f);
  out = __builtin_convertvector(f, v4d);
#endif
}

// g4[4 row .. +3] += block * w over the column's kept blocks (fast summation, §8 steps 3 and 6):
// three 4-wide multiply-adds per block. The weights' 4th lane is zero, so the 4th slot of g4 stays
// zero whatever the 4th lane of a block column holds (padding, or the next value of a float32
// block: finite, the readers check).
template <class T>
void axpy_blocks(const DomainColumns& d, const T* __restrict blocks, std::int64_t j, const Eigen::Vector3d& w,
                 double* __restrict g4) {
  const v4d w0 = {w[0], w[0], w[0], 0}, w1 = {w[1], w[1], w[1], 0}, w2 = {w[2], w[2], w[2], 0};
  const std::int32_t* __restrict row = d.row.data();
  const std::int64_t end = d.col_ptr[j + 1];
  for (std::int64_t k = d.col_ptr[j]; k < end; ++k) {
    v4d c0, c1, c2;
    if constexpr (std::is_same_v<T, float>) {
      const float* __restrict b = blocks + 9 * k;
      widen4(b, c0);
      widen4(b + 3, c1);
      widen4(b + 6, c2);
    } else {
      const double* __restrict b = blocks + 12 * k;
      std::memcpy(&c0, b, 32);
      std::memcpy(&c1, b + 4, 32);
      std::memcpy(&c2, b + 8, 32);
    }
    double* y = g4 + 4 * static_cast<std::int64_t>(row[k]);
    v4d acc;
    std::memcpy(&acc, y, 32);
    acc += c0 * w0 + c1 * w1 + c2 * w2;
    std::memcpy(y, &acc, 32);
  }
}

void axpy_column(const DomainColumns& d, std::int64_t j, const Eigen::Vector3d& w, double* g4) {
  if (d.is_double())
    axpy_blocks(d, d.pd.data(), j, w, g4);
  else
    axpy_blocks(d, d.pf.data(), j, w, g4);
}

// Scatters column j into a zeroed buffer of one 3x3 block per vertex (9 doubles, column-major:
// vertex i's (r, c) at 9 i + r + 3 c, which selective reconstruction reads with vertex stride 9
// and column stride 3); unscatter zeroes it again. A block is one or two cache lines here, where
// a 3|D| x 3 column-major buffer spread it over three (the scatter dominated a column read).
void scatter(const DomainColumns& d, std::int64_t j, std::vector<double>& buf) {
  for (std::int64_t k = d.col_ptr[j]; k < d.col_ptr[j + 1]; ++k) {
    double* out = buf.data() + 9 * static_cast<std::int64_t>(d.row[k]);
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) out[r + 3 * c] = d.at(k, r, c);
  }
}
void unscatter(const DomainColumns& d, std::int64_t j, std::vector<double>& buf) {
  for (std::int64_t k = d.col_ptr[j]; k < d.col_ptr[j + 1]; ++k)
    std::fill_n(buf.data() + 9 * static_cast<std::int64_t>(d.row[k]), 9, 0.0);
}

}  // namespace

// The coefficients g are kept 4 doubles per vertex (domain order; the 4th slot is padding), which
// selective reconstruction reads with a vertex stride of 4.
class WaveletAccumulator final : public GreensAccumulator {
 public:
  explicit WaveletAccumulator(const WaveletGreensOperator& op)
      : op_(op), g4_(Eigen::VectorXd::Zero(4 * op.num_vertices())), rec_free_(*op.free_w_), rec_fixed_(*op.fixed_w_) {}

  void clear() override {
    g4_.setZero();
    dirty_ = true;
  }
  void add(std::int32_t vertex, const Eigen::Vector3d& w, int level) override {
    level = op_.resolve_level(level);
    const std::int32_t c = op_.column_index(vertex, level);
    const WaveletGreensOperator::Columns& cols = *op_.columns_[static_cast<std::size_t>(level)];
    axpy_column(cols.free, c, w, g4_.data());
    axpy_column(cols.fixed, c, w, g4_.data() + 4 * op_.num_free_);
    dirty_ = true;
  }
  void add_body_force(const Eigen::Vector3d& b) override {
    if (!op_.has_body_force()) throw Error("the model has no body-force columns (precomputed with --no-body-force)");
    const std::int64_t n = op_.num_vertices();
    for (std::int64_t r = 0; r < n; ++r) g4_.segment<3>(4 * r).noalias() += op_.body_force_.block<3, 3>(3 * r, 0) * b;
    dirty_ = true;
  }
  Eigen::Vector3d row(std::int32_t vertex) override {
    refresh();
    const std::int64_t r = op_.row_of_vertex_[vertex];
    Eigen::Vector3d x;
    if (r < op_.num_free_)
      rec_free_.value(r, x.data());
    else
      rec_fixed_.value(r - op_.num_free_, x.data());
    return x;
  }
  void rows(const std::vector<std::int32_t>& vertices, Eigen::Ref<Eigen::MatrixXd> out) override {
    for (std::size_t a = 0; a < vertices.size(); ++a)
      out.row(static_cast<Eigen::Index>(a)) = row(vertices[a]).transpose();
  }
  void up_to_level(int level, Eigen::Ref<Eigen::MatrixXd> out) override {
    const std::int64_t n = op_.num_vertices(), nf = op_.num_free_;
    work_.resize(3 * n);
    for (std::int64_t r = 0; r < n; ++r) work_.segment<3>(3 * r) = g4_.segment<3>(4 * r);
    op_.free_w_->inverse_to_level(work_.data(), level);
    op_.fixed_w_->inverse_to_level(work_.data() + 3 * nf, level);
    const std::int64_t nl = op_.mesh().level_count[static_cast<std::size_t>(level)];
    for (std::int64_t v = 0; v < nl; ++v)
      out.row(v) = work_.segment<3>(3 * static_cast<std::int64_t>(op_.row_of_vertex_[v])).transpose();
  }
  void all(Eigen::Ref<Eigen::MatrixXd> out) override {
    // One inverse transform per domain (§8 step 7) on a copy in the same 4-per-vertex layout (g
    // stays the coefficients), then from domain order to vertex order, a column at a time.
    const std::int64_t n = op_.num_vertices(), nf = op_.num_free_;
    work4_ = g4_;
    op_.free_w_->inverse_padded(work4_.data());
    op_.fixed_w_->inverse_padded(work4_.data() + 4 * nf);
    const std::int32_t* row_of_vertex = op_.row_of_vertex_.data();
    const double* w = work4_.data();
    double *x = &out(0, 0), *y = &out(0, 1), *z = &out(0, 2);
    for (std::int64_t v = 0; v < n; ++v) {
      const double* u = w + 4 * static_cast<std::int64_t>(row_of_vertex[v]);
      x[v] = u[0];
      y[v] = u[1];
      z[v] = u[2];
    }
  }

 private:
  void refresh() {
    if (!dirty_) return;
    const std::int64_t n = op_.num_vertices(), nf = op_.num_free_;
    rec_free_.set_coefficients(g4_.data(), 1, 4 * nf, 4);
    rec_fixed_.set_coefficients(g4_.data() + 4 * nf, 1, 4 * (n - nf), 4);
    dirty_ = false;
  }

  const WaveletGreensOperator& op_;
  // Wavelet coefficients (4 per vertex, domain order); inverse transform scratch (3 and 4 per vertex).
  Eigen::VectorXd g4_, work_, work4_;
  SelectiveReconstruction rec_free_, rec_fixed_;
  bool dirty_ = true;
};

void WaveletGreensOperator::build_transforms(LiftingIntegrals integrals) {
  free_w_ = std::make_unique<SurfaceWaveletTransform>(mesh_, support_.free_domain(), scheme_, integrals);
  fixed_w_ = std::make_unique<SurfaceWaveletTransform>(mesh_, support_.fixed_domain(), scheme_, integrals);
  if (free_w_->size() != num_free_) throw Error("the model's free domain does not match its support");
  scratch_.reset(static_cast<Scratch*>(column_scratch().release()));
  scratch_mutex_ = std::make_unique<std::mutex>();
}

std::unique_ptr<GreensOperator::ColumnScratch> WaveletGreensOperator::column_scratch() const {
  auto s = std::make_unique<Scratch>();
  s->free.assign(static_cast<std::size_t>(9 * free_w_->size()), 0.0);
  s->fixed.assign(static_cast<std::size_t>(9 * fixed_w_->size()), 0.0);
  s->rec_free = std::make_unique<SelectiveReconstruction>(*free_w_);
  s->rec_fixed = std::make_unique<SelectiveReconstruction>(*fixed_w_);
  return s;
}

WaveletGreensOperator::WaveletGreensOperator(const formats::SparseGreensFile& s) {
  init_common(s.greens, mesh_, support_, nodal_area_, youngs_modulus_, poisson_ratio_, method_, row_of_vertex_,
              num_free_, &discretisation_);
  scheme_ = s.scheme;
  epsilon_ = s.sparse.epsilon;
  const int level = file_level(s.greens);
  add_level(level, s.greens.column_vertices);
  columns_.resize(static_cast<std::size_t>(level) + 1);
  columns_[static_cast<std::size_t>(level)] =
      std::make_unique<Columns>(Columns{from_sparse(s.sparse.free), from_sparse(s.sparse.fixed)});
  body_force_ = s.greens.body_force;
  has_body_force_ = body_force_.size() > 0;
  if (s.error_model.present()) {
    column_error_.resize(static_cast<std::size_t>(level) + 1);
    column_error_[static_cast<std::size_t>(level)] = s.error_model.column_error;
    threshold_rms_error_ = s.error_model.rms_error;
    has_error_model_ = true;
  }
  build_transforms(s.integrals);
  build_bases(s.greens.filter);
}

WaveletGreensOperator::WaveletGreensOperator(const formats::WaveletGreensFile& w) {
  init_common(w.greens, mesh_, support_, nodal_area_, youngs_modulus_, poisson_ratio_, method_, row_of_vertex_,
              num_free_, &discretisation_);
  if (w.greens.xi.rows() != 3 * num_vertices()) throw Error("the wavelet model's GF columns are not in memory");
  scheme_ = w.scheme;
  epsilon_ = 0;
  const int level = file_level(w.greens);
  add_level(level, w.greens.column_vertices);
  columns_.resize(static_cast<std::size_t>(level) + 1);
  columns_[static_cast<std::size_t>(level)] = std::make_unique<Columns>(
      Columns{from_dense(w.greens.xi, 0, num_free_), from_dense(w.greens.xi, num_free_, num_vertices() - num_free_)});
  body_force_ = w.greens.body_force;
  has_body_force_ = body_force_.size() > 0;
  build_transforms(w.integrals);
  build_bases(w.greens.filter);
}

WaveletGreensOperator::WaveletGreensOperator(const formats::HierGreensFile& h) {
  if (h.dense) throw Error("the hierarchy is stored dense: use the dense operator");
  init_common(h.greens, mesh_, support_, nodal_area_, youngs_modulus_, poisson_ratio_, method_, row_of_vertex_,
              num_free_, &discretisation_);
  scheme_ = h.scheme;
  epsilon_ = h.epsilon;
  columns_.resize(h.levels.size());
  for (std::size_t l = 0; l < h.levels.size(); ++l) {
    const formats::HierLevel& lev = h.levels[l];
    add_level(static_cast<int>(l), lev.column_vertices,
              static_cast<int>(l) < mesh_.levels ? lev.phi_integral : Eigen::VectorXd());
    columns_[l] = std::make_unique<Columns>(Columns{from_sparse(lev.sparse.free), from_sparse(lev.sparse.fixed)});
  }
  body_force_ = h.greens.body_force;
  has_body_force_ = body_force_.size() > 0;
  build_transforms(h.integrals);
  build_bases(h.filter);
}

WaveletGreensOperator::~WaveletGreensOperator() = default;

std::string WaveletGreensOperator::kind() const {
  return fmt::format("wavelet {} eps {}", to_string(scheme_), epsilon_);
}

std::unique_ptr<GreensAccumulator> WaveletGreensOperator::accumulator() const {
  return std::make_unique<WaveletAccumulator>(*this);
}

void WaveletGreensOperator::column_blocks(std::int32_t column, const std::vector<std::int32_t>& rows,
                                          Eigen::Ref<Eigen::MatrixXd> out, int level) const {
  const std::lock_guard<std::mutex> lock(*scratch_mutex_);
  column_blocks_with(scratch_.get(), column, rows, out, level);
}

void WaveletGreensOperator::column_blocks_with(ColumnScratch* scratch, std::int32_t column,
                                               const std::vector<std::int32_t>& rows, Eigen::Ref<Eigen::MatrixXd> out,
                                               int level) const {
  level = resolve_level(level);
  const std::int64_t c = column_index(column, level);
  const Columns& C = *columns_[static_cast<std::size_t>(level)];
  Scratch& S = *static_cast<Scratch*>(scratch);
  bool scattered_free = false, scattered_fixed = false;
  for (std::size_t a = 0; a < rows.size(); ++a) {
    const std::int64_t r = row_of_vertex_[rows[a]];
    Eigen::Matrix3d b;  // column-major 3x3: value() writes out[3 col + row]
    if (r < num_free_) {
      if (!scattered_free) {
        scatter(C.free, c, S.free);
        S.rec_free->set_coefficients(S.free.data(), 3, 3, 9);
        scattered_free = true;
      }
      S.rec_free->value(r, b.data());
    } else {
      if (!scattered_fixed) {
        scatter(C.fixed, c, S.fixed);
        S.rec_fixed->set_coefficients(S.fixed.data(), 3, 3, 9);
        scattered_fixed = true;
      }
      S.rec_fixed->value(r - num_free_, b.data());
    }
    out.block<3, 3>(3 * static_cast<Eigen::Index>(a), 0) = b;
  }
  if (scattered_free) unscatter(C.free, c, S.free);
  if (scattered_fixed) unscatter(C.fixed, c, S.fixed);
}

std::int64_t WaveletGreensOperator::storage_bytes() const {
  auto bytes = [](const DomainColumns& d) {
    return static_cast<std::int64_t>(d.pf.size() * 4 + d.pd.size() * 8 + d.row.size() * 4 + d.col_ptr.size() * 8);
  };
  std::int64_t b = body_force_.size() * 8;
  for (const auto& c : columns_)
    if (c) b += bytes(c->free) + bytes(c->fixed);
  return b;
}

double WaveletGreensOperator::blocks_per_column() const {
  const Columns* top = columns_[static_cast<std::size_t>(top_level_)].get();
  const std::int64_t c = static_cast<std::int64_t>(top->free.col_ptr.size()) - 1;
  return c > 0 ? static_cast<double>(top->free.nnz() + top->fixed.nnz()) / static_cast<double>(c) : 0.0;
}

// ---------------------------------------------------------------------------------------------

std::shared_ptr<const GreensOperator> load_greens_operator(const h5::Reader& r) {
  const std::string& path = r.name();
  const std::string format = r.format();
  if (format == formats::sparse_greens_format)
    return std::make_shared<WaveletGreensOperator>(formats::read_sparse_greens(r));
  if (format == formats::wavelet_greens_format) {
    const formats::WaveletGreensFile w = formats::read_wavelet_greens(r, true);
    if (w.greens.column_vertices.empty())
      throw Error(fmt::format("{}: the model has no GF columns (precomputed with --columns none)", path));
    return std::make_shared<WaveletGreensOperator>(w);
  }
  if (format == formats::hier_greens_format) {
    const formats::HierGreensFile h = formats::read_hier_greens(r);
    if (h.dense) return std::make_shared<DenseGreensOperator>(h);
    return std::make_shared<WaveletGreensOperator>(h);
  }
  if (format == formats::greens_format) {
    r.require_format(formats::greens_format, formats::greens_format_version);
    auto g = std::make_shared<formats::GreensFile>(formats::read_greens_groups(r, true, true));
    if (g->column_vertices.empty())
      throw Error(fmt::format("{}: the model has no GF columns (precomputed with --columns none)", path));
    return std::make_shared<DenseGreensOperator>(std::move(g));
  }
  throw Error(
      fmt::format("{}: a '{}' file is not a model (gf-simulate reads gf-greens, gf-wavelet-greens, gf-sparse-greens or "
                  "gf-hier-greens)",
                  path, format.empty() ? "unknown" : format));
}

std::shared_ptr<const GreensOperator> load_greens_operator(const std::string& path) {
  h5::Reader r(path);
  return load_greens_operator(r);
}

}  // namespace gf
