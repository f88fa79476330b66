#include "gf/capacitance_matrix.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <Eigen/LU>
#include <fmt/core.h>

#include "gf/dense_lu.h"
#include "gf/error.h"

namespace gf {

namespace {
std::vector<int> range_except(std::int64_t m, std::int64_t begin, std::int64_t end) {
  std::vector<int> idx;
  idx.reserve(static_cast<std::size_t>(m - (end - begin)));
  for (std::int64_t i = 0; i < m; ++i)
    if (i < begin || i >= end) idx.push_back(static_cast<int>(i));
  return idx;
}
}  // namespace

CapacitanceMatrix::CapacitanceMatrix(const GreensOperator& op, CapacitanceOptions options) : op_(op), options_(options) {
  refactor({});
}

void CapacitanceMatrix::validate(const std::vector<Constraint>& set) const {
  const std::int64_t n = op_.num_vertices();
  std::vector<char> seen(static_cast<std::size_t>(n), 0);
  for (const Constraint& c : set) {
    if (c.vertex < 0 || c.vertex >= n) throw Error(fmt::format("vertex {} is not in the mesh ({} vertices)", c.vertex, n));
    if (op_.is_fixed(c.vertex)) throw Error(fmt::format("vertex {} is fixed by the support; only free vertices can be constrained", c.vertex));
    if (!op_.has_column(c.vertex)) throw Error(fmt::format("vertex {} has no GF column in this model", c.vertex));
    if (seen[c.vertex]++) throw Error(fmt::format("vertex {} is constrained twice", c.vertex));
    if (c.normal_only && !(c.normal.allFinite() && std::abs(c.normal.norm() - 1.0) < 1e-9))
      throw Error(fmt::format("the constraint normal at vertex {} is not a unit vector", c.vertex));
  }
}

Eigen::MatrixXd CapacitanceMatrix::directions(std::size_t i) const {
  const Constraint& c = constraints_[i];
  if (c.normal_only) return c.normal;
  return Eigen::Matrix3d::Identity();
}

void CapacitanceMatrix::recompute_offsets() {
  offset_.resize(constraints_.size() + 1);
  offset_[0] = 0;
  for (std::size_t i = 0; i < constraints_.size(); ++i) offset_[i + 1] = offset_[i] + constraints_[i].size();
}

Eigen::MatrixXd CapacitanceMatrix::matrix() const {
  // C = -D^T X D (eq. 19 with normal selectors, algorithms.md §5).
  const std::int64_t m = offset_.back();
  Eigen::MatrixXd C(m, m);
  for (std::size_t b = 0; b < constraints_.size(); ++b) {
    const Eigen::MatrixXd Db = directions(b);
    for (std::size_t a = 0; a < constraints_.size(); ++a)
      C.block(offset_[a], offset_[b], constraints_[a].size(), constraints_[b].size()) =
          -directions(a).transpose() * blocks_.block<3, 3>(3 * a, 3 * b) * Db;
  }
  return C;
}

double CapacitanceMatrix::condition_1() const {
  if (inverse_.size() == 0) return 1.0;
  const Eigen::MatrixXd C = matrix();
  return C.cwiseAbs().colwise().sum().maxCoeff() * inverse_.cwiseAbs().colwise().sum().maxCoeff();
}

void CapacitanceMatrix::check_condition(const char* what) {
  const double cond = condition_1();
  if (!(cond <= options_.max_condition))
    throw Error(fmt::format("the capacitance matrix of {} constrained vertices is singular or ill-conditioned after {} (cond_1 = {:.3g}, "
                            "limit {:.3g}): the constraints are (nearly) dependent, or more than the model can hold",
                            constraints_.size(), what, cond, options_.max_condition));
}

void CapacitanceMatrix::refactor(const std::vector<Constraint>& set) {
  validate(set);
  const std::int64_t s = static_cast<std::int64_t>(set.size());
  std::vector<std::int32_t> vertices(set.size());
  for (std::size_t i = 0; i < set.size(); ++i) vertices[i] = set[i].vertex;
  Eigen::MatrixXd X(3 * s, 3 * s);
  for (std::int64_t b = 0; b < s; ++b) op_.column_blocks(vertices[b], vertices, X.middleCols(3 * b, 3));

  std::vector<Constraint> old_constraints = std::move(constraints_);
  Eigen::MatrixXd old_blocks = std::move(blocks_), old_inverse = std::move(inverse_);
  constraints_ = set;
  blocks_ = std::move(X);
  recompute_offsets();
  const std::int64_t m = offset_.back();
  try {
    if (m > 0) {
      Eigen::MatrixXd C = matrix();
      if (!C.allFinite()) throw Error("the capacitance matrix has non-finite entries (a corrupt model?)");
      DenseLU lu;
      try {
        lu.factor(C);
      } catch (const Error&) {
        throw Error(fmt::format("the capacitance matrix of {} constrained vertices is singular: the constraints are dependent, "
                                "or more than the model can hold", s));
      }
      inverse_ = lu.solve(Eigen::MatrixXd::Identity(m, m));
      check_condition("factoring");
    } else {
      inverse_.resize(0, 0);
    }
  } catch (...) {
    constraints_ = std::move(old_constraints);
    blocks_ = std::move(old_blocks);
    inverse_ = std::move(old_inverse);
    recompute_offsets();
    throw;
  }
  ++counters_.factorisations;
  updates_since_factor_ = 0;
}

void CapacitanceMatrix::add(const Constraint& c) {
  std::vector<Constraint> next = constraints_;
  next.push_back(c);
  validate(next);
  const std::int64_t s = static_cast<std::int64_t>(constraints_.size());
  const std::int64_t m = offset_.back(), k = c.size();
  // The new node's block column (all rows of S ∪ {c}) and block row.
  std::vector<std::int32_t> vertices(next.size());
  for (std::size_t i = 0; i < next.size(); ++i) vertices[i] = next[i].vertex;
  Eigen::MatrixXd X(3 * (s + 1), 3 * (s + 1));
  X.topLeftCorner(3 * s, 3 * s) = blocks_;
  op_.column_blocks(c.vertex, vertices, X.rightCols(3));
  Eigen::MatrixXd row_block(3, 3);
  for (std::int64_t b = 0; b < s; ++b) {
    op_.column_blocks(vertices[b], {c.vertex}, row_block);
    X.block<3, 3>(3 * s, 3 * b) = row_block;
  }
  const Eigen::MatrixXd Dc = c.normal_only ? Eigen::MatrixXd(c.normal) : Eigen::MatrixXd(Eigen::Matrix3d::Identity());
  Eigen::MatrixXd bcol(m, k), crow(k, m);
  for (std::int64_t a = 0; a < s; ++a) {
    const Eigen::MatrixXd Da = directions(static_cast<std::size_t>(a));
    bcol.middleRows(offset_[a], Da.cols()) = -Da.transpose() * X.block<3, 3>(3 * a, 3 * s) * Dc;
    crow.middleCols(offset_[a], Da.cols()) = -Dc.transpose() * X.block<3, 3>(3 * s, 3 * a) * Da;
  }
  const Eigen::MatrixXd d = -Dc.transpose() * X.block<3, 3>(3 * s, 3 * s) * Dc;
  // Bordering: with u = C^-1 b, w = c C^-1 and the Schur complement S = d - c u,
  //   [C b; c d]^-1 = [C^-1 + u S^-1 w, -u S^-1; -S^-1 w, S^-1].
  const Eigen::MatrixXd u = inverse_ * bcol, w = crow * inverse_;
  const Eigen::MatrixXd schur = d - crow * u;
  Eigen::FullPivLU<Eigen::MatrixXd> slu(schur);
  const double scale = std::max(d.cwiseAbs().maxCoeff(), 1e-300);
  if (!slu.isInvertible() || slu.maxPivot() <= 0 || std::abs(slu.determinant()) <= std::pow(1e-13 * scale, static_cast<double>(k)))
    throw Error(fmt::format("adding vertex {} makes the capacitance matrix singular: its constraint depends on the others", c.vertex));
  const Eigen::MatrixXd sinv = slu.inverse();
  Eigen::MatrixXd inv(m + k, m + k);
  const Eigen::MatrixXd us = u * sinv;
  inv.topLeftCorner(m, m) = inverse_;
  inv.topLeftCorner(m, m).noalias() += us * w;
  inv.topRightCorner(m, k) = -us;
  inv.bottomLeftCorner(k, m) = -sinv * w;
  inv.bottomRightCorner(k, k) = sinv;

  std::vector<Constraint> old_constraints = constraints_;
  Eigen::MatrixXd old_blocks = std::move(blocks_), old_inverse = std::move(inverse_);
  constraints_ = std::move(next);
  blocks_ = std::move(X);
  inverse_ = std::move(inv);
  recompute_offsets();
  try {
    check_condition(fmt::format("adding vertex {}", c.vertex).c_str());
  } catch (...) {
    constraints_ = std::move(old_constraints);
    blocks_ = std::move(old_blocks);
    inverse_ = std::move(old_inverse);
    recompute_offsets();
    throw;
  }
  ++counters_.additions;
  ++updates_since_factor_;
}

void CapacitanceMatrix::remove(std::int32_t vertex) {
  std::size_t i = 0;
  while (i < constraints_.size() && constraints_[i].vertex != vertex) ++i;
  if (i == constraints_.size()) throw Error(fmt::format("vertex {} is not constrained", vertex));
  const std::int64_t m = offset_.back(), b0 = offset_[i], b1 = offset_[i + 1];
  // Downdating: with P = C^-1 split into kept (J) and removed (I) rows, the inverse of C_JJ is
  // P_JJ - P_JI P_II^-1 P_IJ.
  const std::vector<int> J = range_except(m, b0, b1);
  std::vector<int> I;
  for (std::int64_t r = b0; r < b1; ++r) I.push_back(static_cast<int>(r));
  const Eigen::MatrixXd pii = inverse_(I, I);
  const Eigen::MatrixXd pji = inverse_(J, I), pij = inverse_(I, J);
  Eigen::MatrixXd inv = inverse_(J, J);
  inv.noalias() -= pji * Eigen::FullPivLU<Eigen::MatrixXd>(pii).solve(pij);
  const std::int64_t s = static_cast<std::int64_t>(constraints_.size());
  const std::vector<int> JB = range_except(3 * s, 3 * static_cast<std::int64_t>(i), 3 * static_cast<std::int64_t>(i) + 3);
  blocks_ = Eigen::MatrixXd(blocks_(JB, JB));
  inverse_ = std::move(inv);
  constraints_.erase(constraints_.begin() + static_cast<std::ptrdiff_t>(i));
  recompute_offsets();
  ++counters_.removals;
  ++updates_since_factor_;
}

std::string CapacitanceMatrix::key_of(std::vector<Constraint> set) {
  std::sort(set.begin(), set.end(), [](const Constraint& a, const Constraint& b) { return a.vertex < b.vertex; });
  std::string key;
  key.reserve(set.size() * 29);
  for (const Constraint& c : set) {
    key.append(reinterpret_cast<const char*>(&c.vertex), sizeof c.vertex);
    key.push_back(c.normal_only ? 'n' : 'u');
    if (c.normal_only) key.append(reinterpret_cast<const char*>(c.normal.data()), 3 * sizeof(double));
  }
  return key;
}

void CapacitanceMatrix::store_in_cache() {
  if (constraints_.empty() || options_.cache_bytes <= 0) return;
  auto state = std::make_shared<State>(State{constraints_, blocks_, inverse_});
  const std::int64_t bytes = state->bytes();
  if (bytes > options_.cache_bytes) return;
  const std::string key = key_of(constraints_);
  if (auto it = cache_.find(key); it != cache_.end()) {
    lru_.splice(lru_.begin(), lru_, it->second);
    return;
  }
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
  std::vector<char> keep(constraints_.size(), 0);
  std::vector<Constraint> additions;
  {
    std::unordered_map<std::int32_t, std::size_t> current;
    for (std::size_t i = 0; i < constraints_.size(); ++i) current[constraints_[i].vertex] = i;
    for (const Constraint& c : set) {
      auto it = current.find(c.vertex);
      if (it != current.end() && constraints_[it->second].same_as(c) && !keep[it->second]) keep[it->second] = 1;
      else additions.push_back(c);
    }
  }
  std::vector<std::int32_t> removals;
  for (std::size_t i = 0; i < constraints_.size(); ++i)
    if (!keep[i]) removals.push_back(constraints_[i].vertex);
  if (additions.empty() && removals.empty() && set.size() == constraints_.size()) return;
  validate(set);

  // A factorisation reached by refactoring is worth keeping for when this set comes back.
  if (updates_since_factor_ == 0) store_in_cache();
  if (!cache_.empty()) {
    if (auto it = cache_.find(key_of(set)); it != cache_.end()) {
      const State& st = *it->second->second;
      lru_.splice(lru_.begin(), lru_, it->second);
      constraints_ = st.constraints;
      blocks_ = st.blocks;
      inverse_ = st.inverse;
      recompute_offsets();
      updates_since_factor_ = 0;
      ++counters_.cache_hits;
      return;
    }
  }

  double m_new = 0;
  for (const Constraint& c : set) m_new += c.size();
  const double m_max = std::max<double>(m_new, static_cast<double>(offset_.back()));
  double update_cost = 0;
  for (const Constraint& c : additions) update_cost += update_flops(m_max, c.size());
  update_cost += update_flops(m_max, 3) / 3.0 * static_cast<double>(removals.size());
  const bool too_many = updates_since_factor_ + static_cast<int>(additions.size() + removals.size()) > options_.refactor_after;
  if (too_many || update_cost >= factor_flops(m_new)) {
    refactor(set);
    return;
  }
  const std::vector<Constraint> previous = constraints_;
  try {
    for (std::int32_t v : removals) remove(v);
    for (const Constraint& c : additions) add(c);
  } catch (...) {
    refactor(previous);
    throw;
  }
}

}  // namespace gf
