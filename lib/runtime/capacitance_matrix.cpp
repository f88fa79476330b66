#include "gf/runtime/capacitance_matrix.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>

#include <fmt/core.h>
#include <Eigen/LU>

#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/runtime/thin_products.h"

namespace gf {

CapacitanceMatrix::CapacitanceMatrix(const GreensOperator& op, CapacitanceOptions options)
    : op_(op), options_(options) {
  offset_.assign(1, 0);
  ++counters_.factorisations;  // the empty set
  const std::size_t n = static_cast<std::size_t>(op_.num_vertices());
  seen_.assign(n, 0);
  current_.assign(n, -1);
  old_index_.assign(n, -1);
  one_row_.reserve(static_cast<std::size_t>(kMaxBlock));
  one_row_.assign(1, 0);
  row_block_.resize(3 * kMaxBlock, 3);
  gather_ = op_.column_scratch();
}

void CapacitanceMatrix::reset_to_empty() {
  if (!constraints_.empty())
    throw Error(fmt::format("reset_to_empty: {} constrained vertices are still in the set", constraints_.size()));
  lru_.clear();
  cache_.clear();
  cached_bytes_ = 0;
  counters_ = CapacitanceCounters{};
  ++counters_.factorisations;  // the empty set, as at construction
  updates_since_factor_ = 0;
  ++version_;
}

void CapacitanceMatrix::reserve_capacity(std::int64_t nodes, std::int64_t scalars) {
  capacity_nodes_ = nodes;
  capacity_scalars_ = scalars;
  reserve(nodes, scalars);
  const std::size_t s = static_cast<std::size_t>(nodes);
  constraints_.reserve(s);
  offset_.reserve(s + 1);
  keep_.reserve(s);
  additions_.reserve(s);
  previous_.reserve(s);
  removals_.reserve(s);
  positions_.reserve(s);
  vertices_.reserve(s + 1);
  one_row_.reserve(static_cast<std::size_t>(kMaxBlock));
  U_.resize(scalars, kMaxBlock);
  W_.resize(kMaxBlock, scalars);
  US_.resize(scalars, kMaxBlock);
  CT_.resize(scalars, kMaxBlock);
  ipiv_.resize(static_cast<std::size_t>(scalars));
  work_.resize(static_cast<std::size_t>(inverse_work_size(scalars)));
  Xold_.resize(3 * nodes, 3 * nodes);
  old_.reserve(s);
}

void CapacitanceMatrix::gather_block(std::int32_t row, std::int32_t column, int level,
                                     Eigen::Ref<Eigen::MatrixXd> out) {
  if (reuse_) {
    const std::int32_t r = old_index_[static_cast<std::size_t>(row)], c = old_index_[static_cast<std::size_t>(column)];
    if (r >= 0 && c >= 0 && old_[static_cast<std::size_t>(c)].level == level) {
      out = Xold_.block<3, 3>(3 * static_cast<Eigen::Index>(r), 3 * static_cast<Eigen::Index>(c));
      return;
    }
  }
  one_row_.assign(1, row);
  op_.column_blocks_with(gather_.get(), column, one_row_, row_block_.topRows(3), level);
  out = row_block_.topRows(3);
}

namespace {

// The checks of one constraint, in the order their messages take precedence: vertex in range, not
// fixed, a GF column of its level, not constrained twice (`is_repeat`, asked only of a vertex in
// range), a unit normal. validate (a whole set) and validate_one (a join) differ only in how they
// tell a repeat.
template <class IsRepeat>
void check_constraint(const GreensOperator& op, const Constraint& c, IsRepeat&& is_repeat) {
  const std::int64_t n = op.num_vertices();
  if (c.vertex < 0 || c.vertex >= n)
    throw Error(fmt::format("vertex {} is not in the mesh ({} vertices)", c.vertex, n));
  if (op.is_fixed(c.vertex))
    throw Error(fmt::format("vertex {} is fixed by the support; only free vertices can be constrained", c.vertex));
  if (!op.has_column(c.vertex, c.level)) {
    if (!op.has_level(c.level))
      throw Error(
          fmt::format("the model has no GFs of constraint level {} (levels stored: {})", c.level, op.levels_text()));
    throw Error(
        fmt::format("vertex {} has no GF column of level {} in this model", c.vertex, op.resolve_level(c.level)));
  }
  if (is_repeat()) throw Error(fmt::format("vertex {} is constrained twice", c.vertex));
  if (c.normal_only && !(c.normal.allFinite() && std::abs(c.normal.norm() - 1.0) < 1e-9))
    throw Error(fmt::format("the constraint normal at vertex {} is not a unit vector", c.vertex));
}

}  // namespace

void CapacitanceMatrix::validate(const std::vector<Constraint>& set) const {
  const std::int64_t n = op_.num_vertices();
  struct Unmark {  // seen_ is all 0 again however this leaves
    const std::vector<Constraint>& set;
    std::vector<char>& seen;
    std::int64_t n;
    ~Unmark() {
      for (const Constraint& c : set)
        if (c.vertex >= 0 && c.vertex < n) seen[static_cast<std::size_t>(c.vertex)] = 0;
    }
  } unmark{set, seen_, n};
  std::vector<char>& seen = seen_;
  for (const Constraint& c : set) check_constraint(op_, c, [&] { return seen[c.vertex]++ != 0; });
}

void CapacitanceMatrix::validate_one(const Constraint& c) const {
  check_constraint(op_, c, [&] {
    for (const Constraint& o : constraints_)
      if (o.vertex == c.vertex) return true;
    return false;
  });
}

void CapacitanceMatrix::recompute_offsets() {
  offset_.resize(constraints_.size() + 1);
  offset_[0] = 0;
  for (std::size_t i = 0; i < constraints_.size(); ++i) offset_[i + 1] = offset_[i] + constraints_[i].size();
  s_ = static_cast<std::int64_t>(constraints_.size());
  m_ = offset_.back();
}

void CapacitanceMatrix::reserve(std::int64_t nodes, std::int64_t scalars) {
  auto grow = [](Eigen::MatrixXd& A, std::int64_t active, std::int64_t need) {
    if (A.rows() >= need) return;
    const std::int64_t cap = std::max<std::int64_t>(need, 2 * A.rows());
    Eigen::MatrixXd B(cap, cap);
    B.topLeftCorner(active, active) = A.topLeftCorner(active, active);
    A.swap(B);
  };
  grow(X_, 3 * s_, 3 * nodes);
  grow(C_, m_, scalars);
  grow(inv_, m_, scalars);
  if (column_norm_.size() < scalars)
    column_norm_.conservativeResize(std::max<std::int64_t>(scalars, 2 * column_norm_.size()));
}

// C_ab = -D_a^T X_ab D_b (eq. 19 with normal selectors, docs/algorithms.md §5).
template <class Out>
void CapacitanceMatrix::project(const Constraint& a, const Constraint& b, const Eigen::Ref<const Eigen::Matrix3d>& Xab,
                                Out&& out) const {
  if (!a.normal_only && !b.normal_only)
    out = -Xab;
  else if (a.normal_only && b.normal_only)
    out(0, 0) = -a.normal.dot(Xab * b.normal);
  else if (a.normal_only)
    out = -(a.normal.transpose() * Xab);
  else
    out = -(Xab * b.normal);
}

void CapacitanceMatrix::update_column_norms() {
  column_norm_.head(m_) = C_.topLeftCorner(m_, m_).cwiseAbs().colwise().sum().transpose();
}

double CapacitanceMatrix::condition_1() const {
  if (m_ == 0) return 1.0;
  return matrix().cwiseAbs().colwise().sum().maxCoeff() * inverse().cwiseAbs().colwise().sum().maxCoeff();
}

void CapacitanceMatrix::check_condition(const char* what) {
  const double cond = condition_1();
  if (!(cond <= options_.max_condition))
    throw Error(fmt::format(
        "the capacitance matrix of {} constrained vertices is singular or ill-conditioned after {} (cond_1 = {:.3g}, "
        "limit {:.3g}): the constraints are (nearly) dependent, or more than the model can hold",
        constraints_.size(), what, cond, options_.max_condition));
}

void CapacitanceMatrix::restore(const State& st) {
  s_ = m_ = 0;  // nothing to keep: reserve must not copy
  reserve(static_cast<std::int64_t>(st.constraints.size()), st.inverse.rows());
  constraints_ = st.constraints;
  recompute_offsets();
  X_.topLeftCorner(3 * s_, 3 * s_) = st.blocks;
  C_.topLeftCorner(m_, m_) = st.matrix;
  inv_.topLeftCorner(m_, m_) = st.inverse;
  update_column_norms();
  ++version_;
}

void CapacitanceMatrix::invert_in_place(std::int64_t m) {
  // LAPACK's LU and inverse on C^-1's storage, with the pivots and workspace reserve_capacity sized
  // (Gauss-Jordan by rows on column-major storage used to take 65 ms at m = 300, against 2 ms).
  auto P = inv_.topLeftCorner(m, m);
  P = C_.topLeftCorner(m, m);
  try {
    gf::invert_in_place(P, ipiv_, work_);
  } catch (const Error&) {
    throw Error(
        fmt::format("the capacitance matrix of {} constrained vertices is singular (cond_1 = inf): the constraints "
                    "are dependent, or more than the model can hold",
                    constraints_.size()));
  }
}

void CapacitanceMatrix::refactor_in_place(const std::vector<Constraint>& set) {
  validate(set);
  std::int64_t m = 0;
  for (const Constraint& c : set) m += c.size();
  const std::int64_t s = static_cast<std::int64_t>(set.size());
  if (s > capacity_nodes_ || m > capacity_scalars_)
    throw CapacityError(fmt::format("{} constrained vertices ({} scalar constraints), more than the {} reserved", s, m,
                                    capacity_nodes_));
  if (!restoring_) previous_ = constraints_;
  try {
    constraints_ = set;
    recompute_offsets();
    vertices_.resize(set.size());
    for (std::size_t i = 0; i < set.size(); ++i) vertices_[i] = set[i].vertex;
    for (std::int64_t b = 0; b < s; ++b) {
      const std::int32_t ob = reuse_ ? old_index_[static_cast<std::size_t>(vertices_[b])] : -1;
      if (ob >= 0 && old_[static_cast<std::size_t>(ob)].level == set[b].level) {  // a column of the last set
        for (std::int64_t a = 0; a < s; ++a)
          gather_block(vertices_[a], vertices_[b], set[b].level, X_.block(3 * a, 3 * b, 3, 3));
      } else {
        op_.column_blocks_with(gather_.get(), vertices_[b], vertices_, X_.block(0, 3 * b, 3 * s, 3), set[b].level);
      }
    }
    for (std::int64_t b = 0; b < s; ++b)
      for (std::int64_t a = 0; a < s; ++a)
        project(set[a], set[b], X_.block<3, 3>(3 * a, 3 * b),
                C_.block(offset_[a], offset_[b], set[a].size(), set[b].size()));
    if (!C_.topLeftCorner(m, m).allFinite())
      throw Error("the capacitance matrix has non-finite entries (a corrupt model?)");
    if (m > 0) {
      invert_in_place(m);
      const double cond = condition_1();
      if (!(cond <= options_.max_condition))
        throw Error(fmt::format(
            "the capacitance matrix of {} constrained vertices is singular or ill-conditioned (cond_1 = {:.3g}, "
            "limit {:.3g}): the constraints are (nearly) dependent, or more than the model can hold",
            s, cond, options_.max_condition));
    }
  } catch (...) {
    if (restoring_) throw;
    restoring_ = true;  // the previous set factored before: it does again
    refactor_in_place(previous_);
    restoring_ = false;
    throw;
  }
  update_column_norms();
  ++version_;
  if (!restoring_) {
    ++counters_.factorisations;
    updates_since_factor_ = 0;
  }
}

void CapacitanceMatrix::refactor(const std::vector<Constraint>& set) {
  if (capacity_scalars_ > 0) {
    refactor_in_place(set);
    return;
  }
  validate(set);
  const std::int64_t s = static_cast<std::int64_t>(set.size());
  std::vector<std::int32_t> vertices(set.size());
  for (std::size_t i = 0; i < set.size(); ++i) vertices[i] = set[i].vertex;
  State st;
  st.constraints = set;
  st.blocks.resize(3 * s, 3 * s);
  for (std::int64_t b = 0; b < s; ++b) {
    const std::int32_t ob = reuse_ ? old_index_[static_cast<std::size_t>(vertices[b])] : -1;
    if (ob >= 0 && old_[static_cast<std::size_t>(ob)].level == set[b].level) {  // a column of the last set
      for (std::int64_t a = 0; a < s; ++a)
        gather_block(vertices[a], vertices[b], set[b].level, st.blocks.block(3 * a, 3 * b, 3, 3));
    } else {
      op_.column_blocks_with(gather_.get(), vertices[b], vertices, st.blocks.middleCols(3 * b, 3), set[b].level);
    }
  }
  std::vector<std::int64_t> off(set.size() + 1, 0);
  for (std::size_t i = 0; i < set.size(); ++i) off[i + 1] = off[i] + set[i].size();
  const std::int64_t m = off.back();
  st.matrix.resize(m, m);
  for (std::int64_t b = 0; b < s; ++b)
    for (std::int64_t a = 0; a < s; ++a)
      project(set[a], set[b], st.blocks.block<3, 3>(3 * a, 3 * b),
              st.matrix.block(off[a], off[b], set[a].size(), set[b].size()));
  if (!st.matrix.allFinite()) throw Error("the capacitance matrix has non-finite entries (a corrupt model?)");
  if (m > 0) {
    st.inverse = st.matrix;
    try {
      gf::invert_in_place(st.inverse, ipiv_, work_);
    } catch (const Error&) {
      throw Error(
          fmt::format("the capacitance matrix of {} constrained vertices is singular (cond_1 = inf): the constraints "
                      "are dependent, "
                      "or more than the model can hold",
                      s));
    }
    const double cond =
        st.matrix.cwiseAbs().colwise().sum().maxCoeff() * st.inverse.cwiseAbs().colwise().sum().maxCoeff();
    if (!(cond <= options_.max_condition))
      throw Error(fmt::format(
          "the capacitance matrix of {} constrained vertices is singular or ill-conditioned (cond_1 = {:.3g}, "
          "limit {:.3g}): the constraints are (nearly) dependent, or more than the model can hold",
          s, cond, options_.max_condition));
  }
  restore(st);
  ++counters_.factorisations;
  updates_since_factor_ = 0;
}

void CapacitanceMatrix::grow_workspace(std::int64_t rows) {
  if (U_.rows() >= rows) return;  // reserve_capacity's, or grown before
  const std::int64_t cap = std::max<std::int64_t>(rows, 2 * U_.rows());
  U_.resize(cap, kMaxBlock);
  W_.resize(kMaxBlock, cap);
  US_.resize(cap, kMaxBlock);
  CT_.resize(cap, kMaxBlock);
}

void CapacitanceMatrix::add(const Constraint& c) {
  validate_one(c);
  border(&c, 1);
}

void CapacitanceMatrix::border(const Constraint* added, std::size_t count) {
  const std::int64_t s = s_, m = m_, t = static_cast<std::int64_t>(count);
  std::int64_t k = 0;
  for (std::size_t i = 0; i < count; ++i) k += added[i].size();
  if (capacity_scalars_ > 0 && (s + t > capacity_nodes_ || m + k > capacity_scalars_))
    throw CapacityError(fmt::format("{} constrained vertices ({} scalar constraints), more than the {} reserved", s + t,
                                    m + k, capacity_nodes_));
  reserve(s + t, m + k);
  grow_workspace(m + k);
  // The new nodes' block columns (rows S ∪ new) and block rows, into X's spare border.
  std::vector<std::int32_t>& vertices = vertices_;
  vertices.resize(constraints_.size() + count);
  for (std::size_t i = 0; i < constraints_.size(); ++i) vertices[i] = constraints_[i].vertex;
  for (std::size_t i = 0; i < count; ++i) vertices[constraints_.size() + i] = added[i].vertex;
  for (std::int64_t e = 0; e < t; ++e) {
    const Constraint& c = added[e];
    const std::int64_t col = s + e;
    const std::int32_t oc = reuse_ ? old_index_[static_cast<std::size_t>(c.vertex)] : -1;
    if (oc >= 0 && old_[static_cast<std::size_t>(oc)].level == c.level) {  // a column of the last set
      for (std::int64_t a = 0; a < s + t; ++a)
        gather_block(vertices[a], c.vertex, c.level, X_.block(3 * a, 3 * col, 3, 3));
    } else {
      op_.column_blocks_with(gather_.get(), c.vertex, vertices, X_.block(0, 3 * col, 3 * (s + t), 3), c.level);
    }
  }
  // The new nodes' block rows at the old columns: one read of each old column for all the new
  // rows it lacks (on wavelet GFs a read scatters the column's kept blocks: once, not once per
  // new node), the rest copied from the last set.
  std::int32_t added_old[kMaxBlock];  // each new node's index in the last set, -1: none
  for (std::int64_t e = 0; e < t; ++e)
    added_old[e] = reuse_ ? old_index_[static_cast<std::size_t>(added[e].vertex)] : -1;
  for (std::int64_t b = 0; b < s; ++b) {
    const std::int32_t column = vertices[b];
    const int level = constraints_[b].level;
    const std::int32_t ob = reuse_ ? old_index_[static_cast<std::size_t>(column)] : -1;
    const bool column_kept = ob >= 0 && old_[static_cast<std::size_t>(ob)].level == level;
    one_row_.clear();
    for (std::int64_t e = 0; e < t; ++e) {
      if (column_kept && added_old[e] >= 0)
        X_.block<3, 3>(3 * (s + e), 3 * b) = Xold_.block<3, 3>(3 * static_cast<Eigen::Index>(added_old[e]), 3 * ob);
      else
        one_row_.push_back(added[e].vertex);
    }
    if (one_row_.empty()) continue;
    const Eigen::Index rows = 3 * static_cast<Eigen::Index>(one_row_.size());
    op_.column_blocks_with(gather_.get(), column, one_row_, row_block_.topRows(rows), level);
    for (std::int64_t e = 0, q = 0; e < t; ++e)
      if (!(column_kept && added_old[e] >= 0)) X_.block<3, 3>(3 * (s + e), 3 * b) = row_block_.block<3, 3>(3 * q++, 0);
  }
  // The border of C: b = C[:, new], c = C[new, :], d = C[new, new].
  for (std::int64_t e = 0, oe = m; e < t; oe += added[e].size(), ++e) {
    const Constraint& c = added[e];
    const std::int64_t ke = c.size();
    for (std::int64_t a = 0; a < s; ++a) {
      const Constraint& ca = constraints_[a];
      project(ca, c, X_.block<3, 3>(3 * a, 3 * (s + e)), C_.block(offset_[a], oe, ca.size(), ke));
      project(c, ca, X_.block<3, 3>(3 * (s + e), 3 * a), C_.block(oe, offset_[a], ke, ca.size()));
    }
    for (std::int64_t f = 0, of = m; f < t; of += added[f].size(), ++f)
      project(c, added[f], X_.block<3, 3>(3 * (s + e), 3 * (s + f)), C_.block(oe, of, ke, added[f].size()));
  }
  const auto bcol = C_.block(0, m, m, k);
  const auto crow = C_.block(m, 0, k, m);
  const Block d = C_.block(m, m, k, k);
  if (!bcol.allFinite() || !crow.allFinite() || !d.allFinite())
    throw Error("the capacitance matrix has non-finite entries (a corrupt model?)");
  // Bordering: with u = C^-1 b, w = c C^-1 and the Schur complement S = d - c u,
  //   [C b; c d]^-1 = [C^-1 + u S^-1 w, -u S^-1; -S^-1 w, S^-1],
  // u and w in one pass over C^-1, the rank-k update in another (thin_products.h).
  auto P = inv_.topLeftCorner(m, m);
  auto u = U_.topLeftCorner(m, k);
  auto w = W_.topLeftCorner(k, m);
  auto ct = CT_.topLeftCorner(m, k);
  ct = crow.transpose();
  thin_products(P, bcol, ct, u, w);
  Block schur = d;
  schur.noalias() -= crow * u;
  Eigen::FullPivLU<Block> slu(schur);
  auto who = [&] {
    return count == 1 ? fmt::format("adding vertex {}", added[0].vertex)
                      : fmt::format("adding {} vertices ({} first)", count, added[0].vertex);
  };
  if (!slu.isInvertible())
    throw Error(
        fmt::format("{} makes the capacitance matrix singular (cond_1 = inf): {} constraint depends on the others",
                    who(), count == 1 ? "its" : "their"));
  const Block sinv = slu.inverse();
  // Lower bound of the new cond_1 (S^-1 is a block of the new inverse), in O(m k).
  double norm_c = 0;
  for (std::int64_t j = 0; j < m; ++j) norm_c = std::max(norm_c, column_norm_[j] + crow.col(j).cwiseAbs().sum());
  for (std::int64_t j = 0; j < k; ++j)
    norm_c = std::max(norm_c, bcol.col(j).cwiseAbs().sum() + d.col(j).cwiseAbs().sum());
  const double bound = norm_c * sinv.cwiseAbs().colwise().sum().maxCoeff();
  if (!(bound <= options_.max_condition))
    throw Error(
        fmt::format("{} makes the capacitance matrix of {} vertices ill-conditioned (cond_1 >= {:.3g}, limit {:.3g}): "
                    "{} constraint (nearly) depends on the others",
                    who(), s + t, bound, options_.max_condition, count == 1 ? "its" : "their"));
  auto us = US_.topLeftCorner(m, k);
  us.noalias() = u * sinv;
  inv_.block(0, m, m, k) = -us;
  inv_.block(m, 0, k, m).noalias() = -sinv * w;
  inv_.block(m, m, k, k) = sinv;
  thin_update(P, us, w);
  for (std::int64_t j = 0; j < m; ++j) column_norm_[j] += crow.col(j).cwiseAbs().sum();
  for (std::int64_t j = 0; j < k; ++j) column_norm_[m + j] = bcol.col(j).cwiseAbs().sum() + d.col(j).cwiseAbs().sum();
  for (std::size_t i = 0; i < count; ++i) {
    constraints_.push_back(added[i]);
    offset_.push_back(offset_.back() + added[i].size());
  }
  s_ = s + t;
  m_ = m + k;
  ++version_;
  counters_.additions += t;
  updates_since_factor_ += static_cast<int>(t);
}

namespace {
// Removes rows and columns [b, b + k) of the active n x n corner of A in place.
void remove_band(Eigen::MatrixXd& A, std::int64_t n, std::int64_t b, std::int64_t k) {
  const std::int64_t tail = n - b - k;
  if (tail > 0) {
    // Columns left, then rows up (column-major: each column's tail moves within the column).
    for (std::int64_t j = b; j < b + tail; ++j) A.col(j).head(n) = A.col(j + k).head(n);
    for (std::int64_t j = 0; j < n - k; ++j) {
      double* col = A.col(j).data();
      std::memmove(col + b, col + b + k, static_cast<std::size_t>(tail) * sizeof(double));
    }
  }
}

// Moves rows and columns [from, from + k) of the active n x n corner of A onto [to, to + k) (to <
// from; the band at `to` is overwritten): columns first, then rows, so the corner block lands at
// (to, to). O(n k), against remove_band's O(n^2).
void move_band(Eigen::MatrixXd& A, std::int64_t n, std::int64_t from, std::int64_t to, std::int64_t k) {
  for (std::int64_t c = 0; c < k; ++c) A.col(to + c).head(n) = A.col(from + c).head(n);
  for (std::int64_t r = 0; r < k; ++r) A.row(to + r).head(n) = A.row(from + r).head(n);
}
}  // namespace

void CapacitanceMatrix::remove(std::int32_t vertex) {
  std::size_t i = 0;
  while (i < constraints_.size() && constraints_[i].vertex != vertex) ++i;
  if (i == constraints_.size()) throw Error(fmt::format("vertex {} is not constrained", vertex));
  std::size_t at[1] = {i};
  downdate(at, 1);
}

void CapacitanceMatrix::downdate(std::size_t* positions, std::size_t count) {
  const std::int64_t m = m_;
  // Downdating: with P = C^-1 split into kept (J) and removed (I) rows, the inverse of C_JJ is
  // P_JJ - P_JI P_II^-1 P_IJ: one rank-k update of all of P (thin_products.h), then the bands I
  // are cut out (rows and columns I of the updated P are zero).
  grow_workspace(m);
  std::int64_t k = 0;
  for (std::size_t e = 0; e < count; ++e) k += constraints_[positions[e]].size();
  auto pji = U_.topLeftCorner(m, k);
  auto pij = W_.topLeftCorner(k, m);
  Block pii(k, k);
  for (std::size_t e = 0, oe = 0; e < count; oe += static_cast<std::size_t>(constraints_[positions[e]].size()), ++e) {
    const std::int64_t be = offset_[positions[e]], ke = constraints_[positions[e]].size();
    pji.middleCols(static_cast<Eigen::Index>(oe), ke) = inv_.block(0, be, m, ke);
    pij.middleRows(static_cast<Eigen::Index>(oe), ke) = inv_.block(be, 0, ke, m);
  }
  // P_II: the removed rows (gathered in pij) at the removed columns.
  for (std::size_t f = 0, of = 0; f < count; of += static_cast<std::size_t>(constraints_[positions[f]].size()), ++f)
    pii.middleCols(static_cast<Eigen::Index>(of), constraints_[positions[f]].size()) =
        pij.middleCols(offset_[positions[f]], constraints_[positions[f]].size());
  Eigen::FullPivLU<Block> plu(pii);
  if (!plu.isInvertible())
    throw Error(
        fmt::format("removing vertex {} leaves a singular capacitance matrix", constraints_[positions[0]].vertex));
  auto pji_scaled = US_.topLeftCorner(m, k);
  pji_scaled.noalias() = -pji * plu.inverse();
  thin_update(inv_.topLeftCorner(m, m), pji_scaled, pij);
  for (std::size_t e = 0; e < count; ++e) {
    const std::int64_t be = offset_[positions[e]], ke = constraints_[positions[e]].size();
    for (std::int64_t j = 0; j < m; ++j) column_norm_[j] -= C_.block(be, j, ke, 1).cwiseAbs().sum();
  }
  // Cutting the bands out of C^-1, C and X, from the last position down: the last constraint
  // takes a removed one's place when it has as many rows (a symmetric permutation, so C^-1 of the
  // permuted set is C^-1 permuted: O(m k) moves), else everything after the band moves up (O(m^2)
  // moves, about 2 MB at m = 300, which used to dominate a removal). In descending order every
  // constraint after the one being cut is kept, so the one moved in is never a removed one.
  std::sort(positions, positions + count, std::greater<>());
  for (std::size_t e = 0; e < count; ++e) {
    const std::size_t i = positions[e], last = constraints_.size() - 1;
    const std::int64_t mm = m_, b0 = offset_[i], ki = constraints_[i].size();
    if (i == last) {
      // the band is at the end: nothing moves
    } else if (constraints_[last].size() == ki) {
      const std::int64_t bl = offset_[last];
      move_band(inv_, mm, bl, b0, ki);
      move_band(C_, mm, bl, b0, ki);
      move_band(X_, 3 * s_, 3 * static_cast<std::int64_t>(last), 3 * static_cast<std::int64_t>(i), 3);
      for (std::int64_t j = 0; j < ki; ++j) column_norm_[b0 + j] = column_norm_[bl + j];
      constraints_[i] = constraints_[last];
    } else {
      remove_band(inv_, mm, b0, ki);
      remove_band(C_, mm, b0, ki);
      remove_band(X_, 3 * s_, 3 * static_cast<std::int64_t>(i), 3);
      for (std::int64_t j = b0; j < mm - ki; ++j) column_norm_[j] = column_norm_[j + ki];
      std::rotate(constraints_.begin() + static_cast<std::ptrdiff_t>(i),
                  constraints_.begin() + static_cast<std::ptrdiff_t>(i) + 1, constraints_.end());
    }
    constraints_.pop_back();
    recompute_offsets();
  }
  ++version_;
  counters_.removals += static_cast<std::int64_t>(count);
  updates_since_factor_ += static_cast<int>(count);
}

std::string CapacitanceMatrix::key_of(std::vector<Constraint> set) {
  std::sort(set.begin(), set.end(), [](const Constraint& a, const Constraint& b) { return a.vertex < b.vertex; });
  std::string key;
  key.reserve(set.size() * 29);
  for (const Constraint& c : set) {
    key.append(reinterpret_cast<const char*>(&c.vertex), sizeof c.vertex);
    key.push_back(c.normal_only ? 'n' : 'u');
    key.push_back(static_cast<char>(c.level + 1));
    if (c.normal_only) key.append(reinterpret_cast<const char*>(c.normal.data()), 3 * sizeof(double));
  }
  return key;
}

void CapacitanceMatrix::store_in_cache() {
  if (constraints_.empty() || options_.cache_bytes <= 0) return;
  const std::int64_t bytes = (9 * s_ * s_ + 2 * m_ * m_) * 8 + s_ * 48;
  if (bytes > options_.cache_bytes) return;
  const std::string key = key_of(constraints_);
  if (auto it = cache_.find(key); it != cache_.end()) {
    lru_.splice(lru_.begin(), lru_, it->second);
    return;
  }
  auto state = std::make_shared<State>(
      State{constraints_, X_.topLeftCorner(3 * s_, 3 * s_), C_.topLeftCorner(m_, m_), inv_.topLeftCorner(m_, m_)});
  while (cached_bytes_ + bytes > options_.cache_bytes && !lru_.empty()) {
    cached_bytes_ -= lru_.back().second->bytes();
    cache_.erase(lru_.back().first);
    lru_.pop_back();
  }
  lru_.emplace_front(key, std::move(state));
  cache_[key] = lru_.begin();
  cached_bytes_ += bytes;
}

void CapacitanceMatrix::set(const std::vector<Constraint>& set) {
  // What differs from the current set.
  std::vector<char>& keep = keep_;
  keep.assign(constraints_.size(), 0);
  std::vector<Constraint>& additions = additions_;
  additions.clear();
  {
    std::vector<std::int32_t>& current = current_;  // by vertex, -1 between calls
    const std::int64_t n = op_.num_vertices();
    for (std::size_t i = 0; i < constraints_.size(); ++i)
      current[constraints_[i].vertex] = static_cast<std::int32_t>(i);
    for (const Constraint& c : set) {
      const std::int32_t at = c.vertex >= 0 && c.vertex < n ? current[static_cast<std::size_t>(c.vertex)] : -1;
      if (at >= 0 && constraints_[static_cast<std::size_t>(at)].same_as(c) && !keep[static_cast<std::size_t>(at)])
        keep[static_cast<std::size_t>(at)] = 1;
      else
        additions.push_back(c);
    }
    for (const Constraint& c : constraints_) current[c.vertex] = -1;
  }
  std::vector<std::int32_t>& removals = removals_;
  removals.clear();
  for (std::size_t i = 0; i < constraints_.size(); ++i)
    if (!keep[i]) removals.push_back(constraints_[i].vertex);
  if (additions.empty() && removals.empty() && set.size() == constraints_.size()) return;
  validate(set);
  if (capacity_scalars_ > 0) {
    std::int64_t m = 0;
    for (const Constraint& c : set) m += c.size();
    if (static_cast<std::int64_t>(set.size()) > capacity_nodes_ || m > capacity_scalars_)
      throw CapacityError(fmt::format("{} constrained vertices ({} scalar constraints), more than the {} reserved",
                                      set.size(), m, capacity_nodes_));
  }

  // Keep this set's node blocks for the constraints that stay or come back (with another normal:
  // the active set re-aims every contact normal each round), so that they read no GF entries.
  struct Forget {  // old_index_ is all -1 again however set() leaves
    CapacitanceMatrix& cm;
    ~Forget() {
      if (!cm.reuse_) return;
      for (const Constraint& c : cm.old_) cm.old_index_[static_cast<std::size_t>(c.vertex)] = -1;
      cm.reuse_ = false;
    }
  } forget{*this};
  if (s_ > 0 && !additions.empty()) {
    if (Xold_.rows() < 3 * s_) Xold_.resize(X_.rows(), X_.cols());  // reserved in real-time mode
    Xold_.topLeftCorner(3 * s_, 3 * s_) = X_.topLeftCorner(3 * s_, 3 * s_);
    old_ = constraints_;
    for (std::size_t i = 0; i < old_.size(); ++i)
      old_index_[static_cast<std::size_t>(old_[i].vertex)] = static_cast<std::int32_t>(i);
    reuse_ = true;
  }

  // A factorisation reached by refactoring is worth keeping for when this set comes back.
  if (updates_since_factor_ == 0) store_in_cache();
  if (!cache_.empty()) {
    if (auto it = cache_.find(key_of(set)); it != cache_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second);
      restore(*it->second->second);
      updates_since_factor_ = 0;
      ++counters_.cache_hits;
      return;
    }
  }

  double m_new = 0;
  for (const Constraint& c : set) m_new += c.size();
  const double m_max = std::max<double>(m_new, static_cast<double>(m_));
  double update_cost = 0;
  for (const Constraint& c : additions) update_cost += update_flops(m_max, c.size());
  update_cost += update_flops(m_max, 3) / 3.0 * static_cast<double>(removals.size());
  const bool too_many =
      updates_since_factor_ + static_cast<int>(additions.size() + removals.size()) > options_.refactor_after;
  if (too_many || update_cost >= factor_flops(m_new)) {
    refactor(set);
    return;
  }
  std::vector<Constraint>& previous = previous_;
  previous = constraints_;
  try {
    // All removals as one downdating and all additions as one bordering (a rank-k update each, in
    // blocks of at most kMaxBlock scalar constraints): the k changes of one frame share their passes
    // over C^-1 (their flops are not shared: from k of about 12 the update is compute-bound).
    struct Unmark {  // current_ is all -1 again however this leaves
      std::vector<std::int32_t>& by_vertex;
      const std::vector<std::int32_t>& vertices;
      ~Unmark() {
        for (std::int32_t v : vertices) by_vertex[static_cast<std::size_t>(v)] = -1;
      }
    } unmark{current_, removals};
    for (std::int32_t v : removals) current_[static_cast<std::size_t>(v)] = 1;
    std::size_t left = removals.size();
    while (left > 0) {
      positions_.clear();
      std::int64_t k = 0;
      for (std::size_t i = 0; i < constraints_.size(); ++i) {
        const Constraint& c = constraints_[i];
        if (current_[static_cast<std::size_t>(c.vertex)] != 1) continue;
        if (k + c.size() > kMaxBlock) break;
        positions_.push_back(i);
        k += c.size();
      }
      for (std::size_t i : positions_) current_[static_cast<std::size_t>(constraints_[i].vertex)] = -1;
      left -= positions_.size();
      downdate(positions_.data(), positions_.size());
    }
    for (std::size_t i = 0; i < additions.size();) {
      std::size_t count = 0;
      std::int64_t k = 0;
      while (i + count < additions.size() && k + additions[i + count].size() <= kMaxBlock)
        k += additions[i + count++].size();
      border(additions.data() + i, count);
      i += count;
    }
  } catch (...) {
    const std::vector<Constraint> back = previous;  // refactor may use previous_ itself
    refactor(back);
    throw;
  }
}

}  // namespace gf
