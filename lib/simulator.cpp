#include "gf/simulator.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cmath>
#include <set>
#include <utility>

#include <fmt/core.h>

#include "gf/bem_reference_solver.h"
#include "gf/closed_manifold.h"
#include "gf/dense_lu.h"
#include "gf/fem_materials.h"
#include "gf/loop_subdivide.h"
#include "gf/fem_reference_solver.h"
#include "gf/tet_mesh.h"
#include "gf/error.h"

namespace gf {

namespace {
// Specified values and probe positions are finite and at most 1e100 in magnitude: no sum of GF
// terms can then overflow, and an answer is never "inf" or "nan" (garbage, not a solution).
constexpr double kMaxMagnitude = 1e100;
void require_finite(const Eigen::Vector3d& x, const char* what) {
  if (!x.allFinite()) throw Error(fmt::format("the {} is not finite", what));
  if (x.cwiseAbs().maxCoeff() > kMaxMagnitude)
    throw Error(fmt::format("the {} is out of range (a magnitude above {:g})", what, kMaxMagnitude));
}
}  // namespace

Simulator::Simulator(std::shared_ptr<const GreensOperator> model, SimulatorOptions options)
    : Simulator(std::move(model), nullptr, options) {}

Simulator::Simulator(std::shared_ptr<const GreensOperator> model, std::shared_ptr<const ReferenceSolver> reference,
                     SimulatorOptions options)
    : model_(std::move(model)), reference_(std::move(reference)), options_(options), capacitance_(*model_, options.capacitance) {
  if (!(options_.density >= 0) || !std::isfinite(options_.density)) throw UsageError("the density must be a finite number >= 0");
  if (!(options_.budget_us >= 0) || !std::isfinite(options_.budget_us)) throw UsageError("the budget must be a finite number >= 0");
  if (!(options_.flops_per_us >= 0) || !std::isfinite(options_.flops_per_us)) throw UsageError("the flop rate must be a finite number >= 0");
  if (!(options_.degrade_max_condition >= 1)) throw UsageError("the degradation's condition limit must be >= 1");
  const std::int64_t n = model_->num_vertices();
  if (reference_ && reference_->num_nodes() != n)
    throw Error(fmt::format("the reference solver has {} nodes, the model {} vertices", reference_->num_nodes(), n));
  load_sum_ = model_->accumulator();
  field_sum_ = model_->accumulator();
  applied_traction_ = Eigen::MatrixXd::Zero(n, 3);
  is_loaded_.assign(static_cast<std::size_t>(n), 0);
  user_index_.assign(static_cast<std::size_t>(n), -1);
  traction_field_ = Eigen::MatrixXd::Zero(n, 3);
  pbar_ = Eigen::MatrixXd::Zero(n, 3);
  mark_.assign(static_cast<std::size_t>(n), 0);
  slot_.assign(static_cast<std::size_t>(n), -1);
  field_ = Eigen::MatrixXd::Zero(n, 3);
  displacement_ = Eigen::MatrixXd::Zero(n, 3);

  // Undeformed vertex normals (area-weighted face normals, outward) and the 1-rings.
  const MatrixX3d& V = model_->mesh().V;
  const MatrixX3i& F = model_->mesh().faces.back();
  normals_ = Eigen::MatrixXd::Zero(n, 3);
  neighbours_.assign(static_cast<std::size_t>(n), {});
  double volume6 = 0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    const Eigen::Vector3d area2 = (b - a).cross(c - a);
    volume6 += a.dot(b.cross(c));
    for (int k = 0; k < 3; ++k) {
      normals_.row(F(f, k)) += area2.transpose();
      neighbours_[F(f, k)].push_back(F(f, (k + 1) % 3));
      neighbours_[F(f, k)].push_back(F(f, (k + 2) % 3));
    }
  }
  const double orientation = volume6 < 0 ? -1.0 : 1.0;  // normals point out of the body
  for (std::int64_t v = 0; v < n; ++v) {
    const double len = normals_.row(v).norm();
    if (len > 0) normals_.row(v) *= orientation / len;
    auto& nb = neighbours_[v];
    std::sort(nb.begin(), nb.end());
    nb.erase(std::unique(nb.begin(), nb.end()), nb.end());
  }
  const Eigen::Vector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  model_size_ = (hi - lo).norm();
  centroid_ = 0.5 * (lo + hi);
  bounding_radius_ = 0;
  for (std::int64_t v = 0; v < n; ++v) bounding_radius_ = std::max(bounding_radius_, (V.row(v).transpose() - centroid_).norm());
  if (options_.budget_us > 0) calibrate();
  // Warm up LAPACK / OpenBLAS (its first call starts threads, milliseconds) here rather than in
  // the first frame of a haptic loop.
  DenseLU warm(Eigen::MatrixXd::Identity(4, 4));
  (void)warm;
}

Simulator::~Simulator() = default;

void Simulator::check_free(std::int32_t vertex, const char* what, int level) const {
  const std::int64_t n = num_vertices();
  if (vertex < 0 || vertex >= n) throw Error(fmt::format("{}: vertex {} is not in the mesh (0..{})", what, vertex, n - 1));
  if (model_->is_fixed(vertex)) throw Error(fmt::format("{}: vertex {} is fixed by the support", what, vertex));
  level = model_->resolve_level(level);
  if (!model_->has_column(vertex, level)) {
    const int L = model_->mesh().levels;
    if (level < L && model_->mesh().level_of(vertex) > level)
      throw Error(fmt::format("{}: vertex {} is not a level-{} vertex (it appears at level {})", what, vertex, level, model_->mesh().level_of(vertex)));
    throw Error(fmt::format("{}: vertex {} has no GF column of level {} in this model", what, vertex, level));
  }
}

void Simulator::set_constraint_level(int level) {
  if (level < -1 || !model_->has_level(level))
    throw Error(fmt::format("level {} is not stored in this model (levels: {})", level, model_->levels_text()));
  constraint_level_ = level;
}

void Simulator::set_traction(std::int32_t vertex, const Eigen::Vector3d& traction) {
  if (model_->top_level() < model_->mesh().levels)
    throw Error(fmt::format("traction: the model stores only level-{} hierarchical GFs; nodal tractions need its finest (level {}) columns",
                            model_->top_level(), model_->mesh().levels));
  check_free(vertex, "traction", -1);
  require_finite(traction, "traction");
  applied_traction_.row(vertex) = traction.transpose();
  if (!is_loaded_[vertex]) {
    is_loaded_[vertex] = 1;
    loaded_.push_back(vertex);
  }
}

void Simulator::set_force(std::int32_t vertex, const Eigen::Vector3d& force) {
  check_free(vertex, "force", -1);
  require_finite(force, "force");
  set_traction(vertex, force / model_->nodal_area()[vertex]);
}

void Simulator::set_body_force(const Eigen::Vector3d& b) {
  require_finite(b, "body force");
  if (b.squaredNorm() > 0 && !model_->has_body_force())
    throw Error("the model has no body-force columns (precomputed with --no-body-force)");
  body_force_ = b;
}

void Simulator::displace(std::int32_t vertex, const Eigen::Vector3d& u) {
  check_free(vertex, "displace", constraint_level_);
  require_finite(u, "displacement");
  UserConstraint uc;
  uc.c.vertex = vertex;
  uc.c.level = model_->resolve_level(constraint_level_);
  uc.displacement = u;
  if (user_index_[vertex] >= 0) user_[user_index_[vertex]] = uc;
  else {
    user_index_[vertex] = static_cast<std::int32_t>(user_.size());
    user_.push_back(uc);
  }
}

void Simulator::constrain_normal(std::int32_t vertex, double normal_displacement, std::optional<Eigen::Vector3d> normal) {
  check_free(vertex, "normal", constraint_level_);
  if (!std::isfinite(normal_displacement)) throw Error("the normal displacement is not finite");
  if (std::abs(normal_displacement) > kMaxMagnitude)
    throw Error(fmt::format("the normal displacement is out of range (a magnitude above {:g})", kMaxMagnitude));
  Eigen::Vector3d n = normal ? *normal : Eigen::Vector3d(normals_.row(vertex).transpose());
  if (!n.allFinite() || n.norm() < 1e-12) throw Error(fmt::format("normal: vertex {} has no usable normal", vertex));
  n.normalize();
  UserConstraint uc;
  uc.c.vertex = vertex;
  uc.c.normal_only = true;
  uc.c.normal = n;
  uc.c.level = model_->resolve_level(constraint_level_);
  uc.normal_displacement = normal_displacement;
  if (user_index_[vertex] >= 0) user_[user_index_[vertex]] = uc;
  else {
    user_index_[vertex] = static_cast<std::int32_t>(user_.size());
    user_.push_back(uc);
  }
}

void Simulator::release(std::int32_t vertex) {
  if (vertex < 0 || vertex >= num_vertices()) throw Error(fmt::format("release: vertex {} is not in the mesh (0..{})", vertex, num_vertices() - 1));
  const std::int32_t i = user_index_[vertex];
  if (i < 0) throw Error(fmt::format("release: vertex {} is not constrained", vertex));
  user_.erase(user_.begin() + i);
  user_index_[vertex] = -1;
  for (std::size_t k = static_cast<std::size_t>(i); k < user_.size(); ++k) user_index_[user_[k].c.vertex] = static_cast<std::int32_t>(k);
}

void Simulator::clear() {
  for (std::int32_t v : loaded_) {
    applied_traction_.row(v).setZero();
    is_loaded_[v] = 0;
  }
  loaded_.clear();
  for (const UserConstraint& uc : user_) user_index_[uc.c.vertex] = -1;
  user_.clear();
  body_force_.setZero();
  obstacle_ = Obstacle{};
  contact_.clear();
  contact_value_.clear();
  proxy_vertex_ = -1;
  constraint_level_ = -1;
}

void Simulator::set_obstacle(const Obstacle& obstacle) {
  Obstacle o = obstacle;
  require_finite(o.center, "probe position");
  if (o.kind == Obstacle::Kind::sphere && !(o.radius > 0 && o.radius <= kMaxMagnitude))
    throw Error(fmt::format("the probe sphere's radius must be a number in (0, {:g}], not {}", kMaxMagnitude, o.radius));
  if (o.kind == Obstacle::Kind::plane) {
    require_finite(o.normal, "probe plane normal");
    if (o.normal.norm() < 1e-12) throw Error("the probe plane's normal is zero");
    o.normal.normalize();
  }
  if (o.kind != obstacle_.kind) {
    contact_.clear();
    contact_value_.clear();
    proxy_vertex_ = -1;
  }
  obstacle_ = o;
}

// ---------------------------------------------------------------------------------------------

void Simulator::sync(GreensAccumulator& acc, Applied& applied, const std::vector<Term>& terms, const Eigen::Vector3d& body_physical) {
  const double inv_E = 1.0 / model_->youngs_modulus();
  const std::int64_t n = num_vertices();
  // Too many incremental terms since the last clean sum: start again (bounds round-off and, for
  // dense storage, the pending list).
  if (applied.adds > 4 * static_cast<std::int64_t>(terms.size()) + 64) {
    acc.clear();
    applied.w.clear();
    applied.body.setZero();
    applied.adds = 0;
  }
  // Target weights by key; then every key in either set gets its difference added.
  target_.clear();
  for (const Term& t : terms) {
    const std::int64_t key = static_cast<std::int64_t>(t.level) * n + t.vertex;
    auto [it, fresh] = target_.try_emplace(key, t.w * inv_E);
    if (!fresh) it->second += t.w * inv_E;
  }
  for (auto it = applied.w.begin(); it != applied.w.end();) {
    auto t = target_.find(it->first);
    const Eigen::Vector3d goal = t == target_.end() ? Eigen::Vector3d::Zero() : t->second;
    const Eigen::Vector3d delta = goal - it->second;
    if (delta.squaredNorm() > 0) {
      acc.add(static_cast<std::int32_t>(it->first % n), delta, static_cast<int>(it->first / n));
      ++applied.adds;
    }
    if (t == target_.end()) {
      it = applied.w.erase(it);
    } else {
      it->second = goal;
      target_.erase(t);
      ++it;
    }
  }
  for (const auto& [key, goal] : target_) {  // new keys
    if (goal.squaredNorm() > 0) {
      acc.add(static_cast<std::int32_t>(key % n), goal, static_cast<int>(key / n));
      ++applied.adds;
    }
    applied.w.emplace(key, goal);
  }
  const Eigen::Vector3d body = body_physical * inv_E;
  if ((body - applied.body).squaredNorm() > 0) {
    acc.add_body_force(body - applied.body);
    ++applied.adds;
    applied.body = body;
  }
}

void Simulator::build_constraints(const std::vector<UserConstraint>& users) {
  constraints_.clear();
  prescribed_.clear();
  for (const UserConstraint& uc : users) {
    constraints_.push_back(uc.c);
    if (uc.c.normal_only) prescribed_.push_back(uc.normal_displacement);
    else prescribed_.insert(prescribed_.end(), uc.displacement.data(), uc.displacement.data() + 3);
  }
  for (std::size_t i = 0; i < contact_.size(); ++i) {
    constraints_.push_back(contact_[i]);
    constraints_.back().level = model_->resolve_level(contact_[i].level);
    if (contact_[i].normal_only) prescribed_.push_back(contact_value_[i]);
    else prescribed_.insert(prescribed_.end(), probe_displacement_.data(), probe_displacement_.data() + 3);
  }
  // p̄: applied tractions on vertices that stay traction-specified; the tangential part on
  // normal-only constrained vertices; nothing on fully constrained ones.
  for (std::int32_t v : pbar_vertices_) pbar_.row(v).setZero();
  pbar_vertices_.clear();
  for (const Constraint& c : constraints_) slot_[c.vertex] = c.normal_only ? 1 : 0;
  for (std::int32_t v : loaded_) {
    Eigen::Vector3d p = applied_traction_.row(v).transpose();
    if (slot_[v] == 0) continue;
    if (slot_[v] == 1) {
      const Constraint& c = constraints_[constraint_index_of(v)];
      p -= c.normal * c.normal.dot(p);
    }
    if (p.squaredNorm() == 0) continue;
    pbar_.row(v) = p.transpose();
    pbar_vertices_.push_back(v);
  }
  for (const Constraint& c : constraints_) slot_[c.vertex] = -1;
  load_terms_.clear();
  const int top = model_->top_level();
  for (std::int32_t v : pbar_vertices_) load_terms_.push_back(Term{v, top, pbar_.row(v).transpose()});
}

std::size_t Simulator::constraint_index_of(std::int32_t v) const {
  for (std::size_t i = 0; i < constraints_.size(); ++i)
    if (constraints_[i].vertex == v) return i;
  return constraints_.size();
}

void Simulator::set_traction_field(const std::vector<Eigen::Vector3d>& constraint_traction) {
  for (std::int32_t v : traction_vertices_) traction_field_.row(v).setZero();
  traction_vertices_.clear();
  field_terms_ = load_terms_;
  auto touch = [&](std::int32_t v) {
    if (!mark_[v]) {
      mark_[v] = 1;
      traction_vertices_.push_back(v);
    }
  };
  for (std::int32_t v : pbar_vertices_) {
    traction_field_.row(v) = pbar_.row(v);
    touch(v);
  }
  last_.force.setZero();
  for (std::size_t i = 0; i < constraints_.size(); ++i) {
    const Constraint& c = constraints_[i];
    const std::int32_t v = c.vertex;
    // The solved traction field: g_i φ[l_i, k_i] (the nodal hat at the finest level), and its
    // force g_i ∫φ[l_i, k_i] (algorithms.md §10).
    const Eigen::Vector3d g = constraint_traction[i];
    field_terms_.push_back(Term{v, c.level, g});
    last_.force += model_->phi_integral(v, c.level) * g;
    model_->basis_function(v, c.level, basis_scratch_);
    for (const auto& [u, weight] : basis_scratch_) {
      traction_field_.row(u) += weight * g.transpose();
      touch(u);
    }
    if (c.normal_only) {  // the specified tangential traction stays (it is part of p̄)
      const Eigen::Vector3d applied = applied_traction_.row(v).transpose();
      if (applied.squaredNorm() > 0) last_.force += model_->nodal_area()[v] * (applied - c.normal * c.normal.dot(applied));
    }
  }
  for (std::int32_t v : traction_vertices_) mark_[v] = 0;
}

void Simulator::set_budget(double us) {
  if (!(us >= 0) || !std::isfinite(us)) throw Error(fmt::format("the budget must be a finite number >= 0 of microseconds, not {}", us));
  options_.budget_us = us;
  if (us > 0 && flop_rate_ == 0) calibrate();
}

void Simulator::calibrate() {
  if (options_.flops_per_us > 0) {  // given: deterministic (block reads at their flop count)
    flop_rate_ = options_.flops_per_us;
    return;
  }
  // The capacitance work is dense matrix products: time one of a typical size.
  const Eigen::Index m = 256;
  Eigen::MatrixXd A = Eigen::MatrixXd::Random(m, m), B = Eigen::MatrixXd::Random(m, 3), C(m, 3);
  double best = INFINITY;
  for (int rep = 0; rep < 20; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    C.noalias() = A * B;
    A.col(rep % m) += 1e-9 * C.col(0);  // keep the product alive
    best = std::min(best, std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  flop_rate_ = 2.0 * static_cast<double>(m * m * 3) / std::max(best, 1e-3);
  // Reading capacitance entries: dense storage is a copy, wavelet storage a selective
  // reconstruction per block after scattering the column: time a few, in flop equivalents.
  std::vector<std::int32_t> free;
  for (std::int64_t v = 0; v < num_vertices() && free.size() < 64; v += std::max<std::int64_t>(1, num_vertices() / 64))
    if (model_->has_column(static_cast<std::int32_t>(v))) free.push_back(static_cast<std::int32_t>(v));
  if (free.size() >= 8) {
    const std::vector<std::int32_t> rows(free.begin(), free.begin() + 8);
    Eigen::MatrixXd out(3 * rows.size(), 3);
    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t c = 8; c < std::min<std::size_t>(free.size(), 24); ++c) model_->column_blocks(free[c], rows, out);
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    const double blocks = 8.0 * static_cast<double>(std::min<std::size_t>(free.size(), 24) - 8);
    block_read_flops_ = std::max(18.0, us / std::max(blocks, 1.0) * flop_rate_);
  }
}

double Simulator::predict_flops(const std::vector<UserConstraint>& users) const {
  // The capacitance change (update or refactorisation, as CapacitanceMatrix::set chooses), the
  // blocks it reads, and the solve g_S = C^-1 (D^T v0).
  const auto& current = capacitance_.constraints();
  std::unordered_map<std::int32_t, const Constraint*> by_vertex;
  for (const Constraint& c : current) by_vertex[c.vertex] = &c;
  double m = 0, changed = 0, s = 0;
  for (const UserConstraint& uc : users) {
    m += uc.c.size();
    ++s;
    auto it = by_vertex.find(uc.c.vertex);
    if (it == by_vertex.end() || !it->second->same_as(uc.c)) ++changed;
  }
  for (const Constraint& c : contact_) {
    m += c.size();
    ++s;
  }
  const double m_old = static_cast<double>(capacitance_.scalar_size());
  changed += std::max(0.0, static_cast<double>(current.size()) - (s - changed));  // removals
  const double block_read = block_read_flops_;  // per 3x3 block of Ξ_SS (calibrated)
  const double update = changed * (CapacitanceMatrix::update_flops(std::max(m, m_old), 3) + 2 * s * block_read);
  const double factor = CapacitanceMatrix::factor_flops(m) + s * s * block_read;
  return (changed > 0 ? std::min(update, factor) : 0.0) + 2.0 * m * m + 18.0 * s;
}

std::vector<Simulator::UserConstraint> Simulator::coarsened(const std::vector<UserConstraint>& users,
                                                           const std::vector<char>* coarsen) const {
  const MultiresMesh& mesh = model_->mesh();
  std::vector<UserConstraint> out;
  std::unordered_map<std::int32_t, std::size_t> at;  // vertex -> index in out
  for (std::size_t i = 0; i < users.size(); ++i) {
    const UserConstraint& uc = users[i];
    UserConstraint c = uc;
    if (c.sources.empty()) c.sources.push_back(uc.c.vertex);
    const int target = uc.c.level - 1;
    if ((!coarsen || (*coarsen)[i]) && target >= 0 && model_->has_level(target)) {
      // An ancestor of that level: the first parent that is free and has a column there.
      std::int32_t v = uc.c.vertex;
      while (v >= 0 && mesh.level_of(v) > target) {
        const OddStencil& st = mesh.stencil(v);
        v = (!model_->is_fixed(st.a) || model_->is_fixed(st.b)) ? st.a : st.b;
      }
      if (v >= 0 && model_->has_column(v, target)) {
        c.c.vertex = v;
        c.c.level = target;
        if (c.c.normal_only) c.c.normal = normals_.row(v).transpose();
      }
    }
    auto it = at.find(c.c.vertex);
    if (it == at.end()) {
      at[c.c.vertex] = out.size();
      out.push_back(std::move(c));
      continue;
    }
    UserConstraint& m = out[it->second];
    if (m.c.level == c.c.level) {
      if (m.c.normal_only == c.c.normal_only) m.sources.insert(m.sources.end(), c.sources.begin(), c.sources.end());
    } else if (c.c.level > m.c.level) {  // the finer constraint holds the vertex
      m = std::move(c);
    }
  }
  // The values: a coarse vertex the user prescribed itself keeps the user's value there (the mean
  // of its merged descendants would pull it toward the patch's rim); otherwise the mean of the
  // values of the user constraints merged into it.
  for (UserConstraint& c : out) {
    const std::int32_t own = user_index_[c.c.vertex];
    if (own >= 0 && user_[static_cast<std::size_t>(own)].c.normal_only == c.c.normal_only) {
      const UserConstraint& u = user_[static_cast<std::size_t>(own)];
      c.displacement = u.displacement;
      c.normal_displacement = u.normal_displacement;
      if (u.c.normal_only) c.c.normal = u.c.normal;
      c.sources.assign(1, c.c.vertex);
      continue;
    }
    c.displacement.setZero();
    c.normal_displacement = 0;
    for (std::int32_t v : c.sources) {
      const UserConstraint& u = user_[static_cast<std::size_t>(user_index_[v])];
      c.displacement += u.displacement;
      c.normal_displacement += u.normal_displacement;
    }
    c.displacement /= static_cast<double>(c.sources.size());
    c.normal_displacement /= static_cast<double>(c.sources.size());
  }
  return out;
}

// Whether coarsening changed nothing: the same constraints at the same levels.
bool Simulator::same_levels(const std::vector<UserConstraint>& a, const std::vector<UserConstraint>& b) {
  return a.size() == b.size() &&
         std::equal(a.begin(), a.end(), b.begin(), [](const UserConstraint& x, const UserConstraint& y) { return x.c.level == y.c.level; });
}

std::vector<Simulator::UserConstraint> Simulator::degrade_uniform(std::vector<UserConstraint> users, double& flops) {
  while (flops / flop_rate_ > options_.budget_us) {
    std::vector<UserConstraint> coarser = coarsened(users);
    if (same_levels(coarser, users)) {
      last_.over_budget = true;  // nothing coarser to go to: solve here and say so
      break;
    }
    users = std::move(coarser);
    last_.degraded = true;
    flops = predict_flops(users);
  }
  return users;
}

std::vector<Simulator::UserConstraint> Simulator::degrade_graded(std::vector<UserConstraint> users, double& flops) {
  const MatrixX3d& V = model_->mesh().V;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const UserConstraint& uc : users) centre += V.row(uc.c.vertex).transpose();
  if (!users.empty()) centre /= static_cast<double>(users.size());
  while (flops / flop_rate_ > options_.budget_us) {
    int finest = -1;
    for (const UserConstraint& uc : users) finest = std::max(finest, uc.c.level);
    if (finest <= 0 || !model_->has_level(finest - 1)) {
      last_.over_budget = true;  // nothing coarser to go to: solve here and say so
      break;
    }
    // The constraints at the finest level present, in the order they coarsen: the middle first
    // (graded) or the outskirts first (ties by vertex, so the choice is deterministic).
    std::vector<std::size_t> ring;
    for (std::size_t i = 0; i < users.size(); ++i)
      if (users[i].c.level == finest) ring.push_back(i);
    std::vector<double> r2(users.size(), 0);
    for (std::size_t i : ring) r2[i] = (V.row(users[i].c.vertex).transpose() - centre).squaredNorm();
    const bool outskirts_first = options_.degradation == Degradation::graded_outskirts;
    std::sort(ring.begin(), ring.end(), [&](std::size_t a, std::size_t b) {
      if (r2[a] != r2[b]) return outskirts_first ? r2[a] > r2[b] : r2[a] < r2[b];
      return users[a].c.vertex < users[b].c.vertex;
    });
    std::vector<char> mask(users.size(), 0);
    auto coarsen_first = [&](std::size_t k) {
      std::fill(mask.begin(), mask.end(), 0);
      for (std::size_t j = 0; j < k; ++j) mask[ring[j]] = 1;
      return coarsened(users, &mask);
    };
    std::vector<UserConstraint> all = coarsen_first(ring.size());
    const double all_flops = predict_flops(all);
    if (all_flops / flop_rate_ > options_.budget_us) {  // the whole ring and more: go on a level down
      users = std::move(all);
      flops = all_flops;
      last_.degraded = true;
      continue;
    }
    // The fewest constraints, in that order, whose coarsening meets the budget (the cost falls
    // with the count, so bisect).
    std::size_t lo = 0, hi = ring.size();  // lo: over the budget; hi: within it
    std::vector<UserConstraint> best = std::move(all);
    double best_flops = all_flops;
    while (hi - lo > 1) {
      const std::size_t mid = lo + (hi - lo) / 2;
      std::vector<UserConstraint> trial = coarsen_first(mid);
      const double f = predict_flops(trial);
      if (f / flop_rate_ <= options_.budget_us) {
        hi = mid;
        best = std::move(trial);
        best_flops = f;
      } else {
        lo = mid;
      }
    }
    users = std::move(best);
    flops = best_flops;
    last_.degraded = true;
    break;
  }
  return users;
}

void Simulator::solve_fixed_set() {
  last_.degraded = false;
  last_.over_budget = false;
  last_.ill_conditioned = false;
  last_.predicted_us = 0;
  last_.coarsened = 0;
  const std::vector<UserConstraint>* solved = &user_;
  std::vector<UserConstraint> users;
  const bool degrading = options_.budget_us > 0 && !reference_;
  if (degrading) {
    double flops = predict_flops(user_);
    users = options_.degradation == Degradation::uniform ? degrade_uniform(user_, flops) : degrade_graded(user_, flops);
    last_.predicted_us = flops / flop_rate_;
    last_predicted_flops_ = flops;
    solved = &users;
  }
  int asked = -1;
  for (const UserConstraint& uc : user_) asked = std::max(asked, uc.c.level);
  for (;;) {
    last_.level = -1;
    last_.coarsened = 0;
    for (const UserConstraint& uc : *solved) {
      last_.level = last_.level < 0 ? uc.c.level : std::min(last_.level, uc.c.level);
      if (uc.c.level < asked) ++last_.coarsened;
    }
    build_constraints(*solved);
    solved_sources_.clear();
    if (solved != &user_)  // degraded: where each constraint's value came from (reproduce)
      for (const UserConstraint& uc : *solved)
        solved_sources_.push_back(uc.sources.empty() ? std::vector<std::int32_t>{uc.c.vertex} : uc.sources);
    field_valid_ = false;
    if (reference_) {
      solve_reference();
      return;
    }
    try {
      const CapacitanceCounters before = capacitance_.counters();
      capacitance_.set(constraints_);
      const CapacitanceCounters& after = capacitance_.counters();
      const bool changed = after.factorisations != before.factorisations || after.additions != before.additions ||
                           after.removals != before.removals || after.cache_hits != before.cache_hits;
      // Degrading, the set must also be well enough conditioned for the GFs' own error: on
      // thresholded GFs, cond_1 amplifies their relative error ε into the solution's.
      if (degrading && changed && !(capacitance_.condition_1() <= options_.degrade_max_condition))
        throw Error(fmt::format("cond_1 = {:.3g} is above the degradation limit {:.3g}", capacitance_.condition_1(), options_.degrade_max_condition));
      break;
    } catch (const Error&) {
      // Degrading, a set the capacitance matrix refuses (thresholded GFs cannot tell adjacent
      // fine vertices apart) moves one level coarser as a whole, until it solves or nothing is
      // coarser; without a budget the refusal stands.
      if (!degrading) throw;
      std::vector<UserConstraint> coarser = coarsened(*solved);
      if (same_levels(coarser, *solved)) throw;
      users = std::move(coarser);
      solved = &users;
      last_.degraded = true;
      last_.ill_conditioned = true;
      last_predicted_flops_ = predict_flops(users);
      last_.predicted_us = last_predicted_flops_ / flop_rate_;
    }
  }
  solve_current_set();
}

void Simulator::solve_current_set() {
  // The capacitance matrix keeps its own order of the constraints: map to ours.
  const auto& order = capacitance_.constraints();
  for (std::size_t i = 0; i < constraints_.size(); ++i) slot_[constraints_[i].vertex] = static_cast<std::int32_t>(i);
  std::vector<std::int64_t> prescribed_offset(constraints_.size() + 1, 0);
  for (std::size_t i = 0; i < constraints_.size(); ++i) prescribed_offset[i + 1] = prescribed_offset[i] + constraints_[i].size();

  // v0 at S: D^T (Ξ p̄ + B β) - ū (eq. 20; algorithms.md §8 steps 3-4).
  sync(*load_sum_, load_applied_, load_terms_, body_force_);
  const std::int64_t m = capacitance_.scalar_size();
  rhs_.resize(m);
  for (std::size_t k = 0; k < order.size(); ++k) {
    const std::int32_t v = order[k].vertex;
    const std::size_t i = static_cast<std::size_t>(slot_[v]);
    const Eigen::Vector3d x = (load_terms_.empty() && body_force_.squaredNorm() == 0) ? Eigen::Vector3d::Zero() : load_sum_->row(v);
    const std::int64_t o = capacitance_.offset(k);
    if (order[k].normal_only) rhs_[o] = order[k].normal.dot(x) - prescribed_[prescribed_offset[i]];
    else
      for (int a = 0; a < 3; ++a) rhs_[o + a] = x[a] - prescribed_[prescribed_offset[i] + a];
  }
  // g_S = C^-1 (D^T v0) (eq. 18, §8 step 5): the unknown tractions at S, E-scaled.
  solved_gs_.noalias() = capacitance_.inverse() * rhs_;
  const double E = model_->youngs_modulus();
  std::vector<Eigen::Vector3d> p(constraints_.size());
  for (std::size_t k = 0; k < order.size(); ++k) {
    const std::size_t i = static_cast<std::size_t>(slot_[order[k].vertex]);
    const std::int64_t o = capacitance_.offset(k);
    p[i] = order[k].normal_only ? Eigen::Vector3d(E * solved_gs_[o] * order[k].normal) : Eigen::Vector3d(E * solved_gs_.segment<3>(o));
  }
  for (const Constraint& c : constraints_) slot_[c.vertex] = -1;
  set_traction_field(p);
}

Simulator::Reproduction Simulator::reproduce(const Eigen::MatrixXd& field) {
  if (reference_) throw Error("reproduce: not available with direct (reference) solves");
  if (field.rows() != num_vertices() || field.cols() != 3)
    throw Error(fmt::format("reproduce: the field is {} x {}, not {} x 3", field.rows(), field.cols(), num_vertices()));
  if (solved_constraints_.empty() || capacitance_.constraints().size() != constraints_.size()) {
    Reproduction r;
    r.displacement = displacements();
    r.force = last_.force;
    return r;
  }
  const std::vector<double> saved = prescribed_;
  const SolveReport saved_report = last_;
  std::size_t o = 0;
  for (std::size_t i = 0; i < constraints_.size(); ++i) {
    const Constraint& c = constraints_[i];
    // A user constraint takes the field where its values came from (its own vertex, or the mean
    // over the vertices merged into it); a contact constraint the field at its vertex.
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    if (i < solved_sources_.size()) {  // empty when not degraded
      for (std::int32_t v : solved_sources_[i]) x += field.row(v).transpose();
      x /= static_cast<double>(solved_sources_[i].size());
    } else {
      x = field.row(c.vertex).transpose();
    }
    if (c.normal_only) prescribed_[o] = c.normal.dot(x);
    else
      for (int a = 0; a < 3; ++a) prescribed_[o + a] = x[a];
    o += c.size();
  }
  Reproduction r;
  solve_current_set();
  field_valid_ = false;
  r.displacement = displacements();
  r.force = last_.force;
  prescribed_ = saved;
  solve_current_set();
  field_valid_ = false;
  last_ = saved_report;
  return r;
}

void Simulator::solve_reference() {
  const std::int64_t n = num_vertices();
  for (const Constraint& c : constraints_)
    if (c.level < model_->mesh().levels)
      throw Error(fmt::format("the direct solver takes finest-level constraints only (vertex {} is constrained at level {})", c.vertex, c.level));
  BoundaryConditions bc = BoundaryConditions::traction_free(n);
  for (std::int64_t v = 0; v < n; ++v)
    if (model_->is_fixed(static_cast<std::int32_t>(v))) bc.type[v] = NodeCondition::displacement;  // u = 0
  for (std::int32_t v : loaded_) bc.value.row(v) = applied_traction_.row(v);
  std::size_t o = 0;
  for (const Constraint& c : constraints_) {
    if (c.normal_only) {
      bc.type[c.vertex] = NodeCondition::normal_displacement;
      bc.normal.row(c.vertex) = c.normal.transpose();
      bc.normal_value[c.vertex] = prescribed_[o++];
    } else {
      bc.type[c.vertex] = NodeCondition::displacement;
      bc.value.row(c.vertex) = Eigen::RowVector3d(prescribed_[o], prescribed_[o + 1], prescribed_[o + 2]);
      o += 3;
    }
  }
  bc.body_force = body_force_;
  reference_solution_ = reference_->solve(bc);
  std::vector<Eigen::Vector3d> p(constraints_.size());
  for (std::size_t i = 0; i < constraints_.size(); ++i) {
    const Constraint& c = constraints_[i];
    Eigen::Vector3d t = reference_solution_->traction.row(c.vertex).transpose();
    // The specified tangential part is added back by set_traction_field.
    p[i] = c.normal_only ? Eigen::Vector3d(c.normal * c.normal.dot(t)) : t;
  }
  set_traction_field(p);
  displacement_ = reference_solution_->displacement;
  field_valid_ = true;
}

void Simulator::evaluate_field() {
  if (field_valid_) return;
  sync(*field_sum_, field_applied_, field_terms_, body_force_);
  field_sum_->all(field_);
  const std::int64_t n = num_vertices();
  for (std::int64_t v = 0; v < n; ++v) {
    if (model_->is_fixed(static_cast<std::int32_t>(v))) displacement_.row(v).setZero();
    else displacement_.row(v) = field_.row(v);
  }
  // Fully constrained vertices take their prescribed displacement exactly (the CMA reproduces it
  // to round-off; the exactness tests compare the field itself).
  std::size_t o = 0;
  for (const Constraint& c : constraints_) {
    if (!c.normal_only) displacement_.row(c.vertex) = Eigen::RowVector3d(prescribed_[o], prescribed_[o + 1], prescribed_[o + 2]);
    o += c.size();
  }
  field_valid_ = true;
}

// ---------------------------------------------------------------------------------------------
// Contact

double Simulator::gap(std::int32_t v, const Eigen::Vector3d& x, Eigen::Vector3d* normal, double* value) const {
  const Eigen::Vector3d X = model_->mesh().V.row(v).transpose();
  if (obstacle_.kind == Obstacle::Kind::sphere) {
    Eigen::Vector3d d = x - obstacle_.center;
    const double len = d.norm();
    Eigen::Vector3d n = len > 1e-300 ? Eigen::Vector3d(d / len) : Eigen::Vector3d(normals_.row(v).transpose());
    if (normal) *normal = n;
    // Onto the sphere along n: n·(c + R n - X) (the node lands on the tangent plane).
    if (value) *value = n.dot(obstacle_.center - X) + obstacle_.radius;
    return len - obstacle_.radius;
  }
  // Plane
  if (normal) *normal = obstacle_.normal;
  if (value) *value = obstacle_.normal.dot(obstacle_.center - X);
  return obstacle_.normal.dot(x - obstacle_.center);
}

void Simulator::run_active_set() {
  const std::int64_t n = num_vertices();
  const double tol = options_.contact_tolerance * model_size_;
  const MatrixX3d& V = model_->mesh().V;
  // Warm start: last frame's contact set, minus vertices the user now constrains.
  {
    std::vector<Constraint> kept;
    std::vector<double> kept_value;
    for (std::size_t i = 0; i < contact_.size(); ++i)
      if (user_index_[contact_[i].vertex] < 0) {
        kept.push_back(contact_[i]);
        kept_value.push_back(contact_value_[i]);
      }
    contact_ = std::move(kept);
    contact_value_ = std::move(kept_value);
  }
  // Re-aim the warm-start constraints at the moved obstacle from the last positions.
  for (std::size_t i = 0; i < contact_.size(); ++i) {
    const std::int32_t v = contact_[i].vertex;
    const Eigen::Vector3d x = V.row(v).transpose() + displacement_.row(v).transpose();
    gap(v, x, &contact_[i].normal, &contact_value_[i]);
  }
  std::vector<char> in_contact(static_cast<std::size_t>(n), 0);
  last_.contact_converged = false;
  int iteration = 0;
  const int max_iterations = std::max(1, options_.max_contact_iterations);
  for (iteration = 1; iteration <= max_iterations; ++iteration) {
    solve_fixed_set();
    evaluate_field();
    for (const Constraint& c : contact_) in_contact[c.vertex] = 1;
    // Tensile contact tractions (n·p < 0: the obstacle would pull) are released.
    double max_pressure = 0;
    for (const Constraint& c : contact_) max_pressure = std::max(max_pressure, std::abs(c.normal.dot(traction_field_.row(c.vertex).transpose())));
    std::vector<std::pair<double, std::size_t>> tensile;
    for (std::size_t i = 0; i < contact_.size(); ++i) {
      const double lambda = contact_[i].normal.dot(traction_field_.row(contact_[i].vertex).transpose());
      if (lambda < -1e-9 * max_pressure) tensile.push_back({lambda, i});
    }
    // Penetrating free vertices are constrained onto the obstacle.
    std::vector<std::pair<double, std::int32_t>> penetrating;
    for (std::int64_t v = 0; v < n; ++v) {
      const std::int32_t vi = static_cast<std::int32_t>(v);
      if (in_contact[v] || model_->is_fixed(vi) || user_index_[v] >= 0 || !model_->has_column(vi)) continue;
      const Eigen::Vector3d x = V.row(v).transpose() + displacement_.row(v).transpose();
      const double g = gap(vi, x, nullptr, nullptr);
      if (g < -tol) penetrating.push_back({g, vi});
    }
    // Sphere: the contact normals follow the nodes (frictionless contact pushes along the radius).
    bool normals_moved = false;
    std::vector<std::pair<Eigen::Vector3d, double>> renormal(contact_.size());
    if (obstacle_.kind == Obstacle::Kind::sphere) {
      for (std::size_t i = 0; i < contact_.size(); ++i) {
        const std::int32_t v = contact_[i].vertex;
        const Eigen::Vector3d x = V.row(v).transpose() + displacement_.row(v).transpose();
        gap(v, x, &renormal[i].first, &renormal[i].second);
        if ((renormal[i].first - contact_[i].normal).norm() > 1e-9) normals_moved = true;
      }
    }
    for (const Constraint& c : contact_) in_contact[c.vertex] = 0;
    if (tensile.empty() && penetrating.empty() && !normals_moved) {
      last_.contact_converged = true;
      break;
    }
    if (iteration == max_iterations) break;  // the last solve stands; reported as not converged
    // Past half the budget, change one vertex per round (the worst), which cannot cycle as easily.
    const bool one_at_a_time = iteration > max_iterations / 2;
    if (one_at_a_time) {
      if (!penetrating.empty()) {
        std::sort(penetrating.begin(), penetrating.end());
        penetrating.resize(1);
        tensile.clear();
      } else if (!tensile.empty()) {
        std::sort(tensile.begin(), tensile.end());
        tensile.resize(1);
      }
    }
    if (obstacle_.kind == Obstacle::Kind::sphere)
      for (std::size_t i = 0; i < contact_.size(); ++i) {
        contact_[i].normal = renormal[i].first;
        contact_value_[i] = renormal[i].second;
      }
    std::vector<char> drop(contact_.size(), 0);
    for (const auto& t : tensile) drop[t.second] = 1;
    std::vector<Constraint> next;
    std::vector<double> next_value;
    for (std::size_t i = 0; i < contact_.size(); ++i)
      if (!drop[i]) {
        next.push_back(contact_[i]);
        next_value.push_back(contact_value_[i]);
      }
    for (const auto& [g, v] : penetrating) {
      Constraint c;
      c.vertex = v;
      c.normal_only = true;
      double value = 0;
      const Eigen::Vector3d x = V.row(v).transpose() + displacement_.row(v).transpose();
      gap(v, x, &c.normal, &value);
      next.push_back(c);
      next_value.push_back(value);
    }
    contact_ = std::move(next);
    contact_value_ = std::move(next_value);
  }
  last_.contact_iterations = std::min(iteration, max_iterations);
}

void Simulator::update_point_probe() {
  const Eigen::Vector3d y = obstacle_.center;
  const MatrixX3d& V = model_->mesh().V;
  auto usable = [&](std::int32_t v) { return !model_->is_fixed(v) && model_->has_column(v) && user_index_[v] < 0; };
  if (proxy_vertex_ >= 0 && !usable(proxy_vertex_)) proxy_vertex_ = -1;
  if (proxy_vertex_ < 0) {
    // Entering: the nearest usable vertex, if the probe is under the surface there. Far from the
    // model (outside its bounding sphere) nothing is searched.
    if ((y - centroid_).norm() <= bounding_radius_) {
      std::int32_t best = -1;
      double best_d = INFINITY;
      for (std::int64_t v = 0; v < num_vertices(); ++v) {
        const std::int32_t vi = static_cast<std::int32_t>(v);
        if (!usable(vi)) continue;
        const double d = (V.row(v).transpose() - y).squaredNorm();
        if (d < best_d) {
          best_d = d;
          best = vi;
        }
      }
      if (best >= 0 && (y - V.row(best).transpose()).dot(normals_.row(best).transpose()) < 0) proxy_vertex_ = best;
    }
  } else {
    const Eigen::Vector3d n0 = normals_.row(proxy_vertex_).transpose();
    if ((y - V.row(proxy_vertex_).transpose()).dot(n0) >= 0) {
      proxy_vertex_ = -1;  // the probe has left the surface
    } else {
      // Slide over the surface (frictionless): to the neighbour closest to the probe in the
      // tangent plane, while that gets closer.
      auto tangential = [&](std::int32_t v) {
        const Eigen::Vector3d d = y - V.row(v).transpose();
        return (d - n0 * n0.dot(d)).squaredNorm();
      };
      double here = tangential(proxy_vertex_);
      for (std::int64_t step = 0; step < num_vertices(); ++step) {
        std::int32_t best = -1;
        for (std::int32_t w : neighbours_[proxy_vertex_])
          if (usable(w) && tangential(w) < here) {
            here = tangential(w);
            best = w;
          }
        if (best < 0) break;
        proxy_vertex_ = best;
      }
    }
  }
  contact_.clear();
  contact_value_.clear();
  if (proxy_vertex_ >= 0) {
    Constraint c;
    c.vertex = proxy_vertex_;
    contact_.push_back(c);
    contact_value_.push_back(0);
    probe_displacement_ = y - V.row(proxy_vertex_).transpose();
  }
}

SolveReport Simulator::solve() {
  const auto t0 = std::chrono::steady_clock::now();
  const SolveReport previous = last_;
  try {
    last_.contact_iterations = 0;
    last_.contact_converged = true;
    last_.max_penetration = 0;
    switch (obstacle_.kind) {
      case Obstacle::Kind::none:
        contact_.clear();
        contact_value_.clear();
        solve_fixed_set();
        break;
      case Obstacle::Kind::point:
        update_point_probe();
        solve_fixed_set();
        break;
      case Obstacle::Kind::sphere:
      case Obstacle::Kind::plane: {
        run_active_set();
        double worst = 0;
        const MatrixX3d& V = model_->mesh().V;
        for (std::int64_t v = 0; v < num_vertices(); ++v) {
          if (model_->is_fixed(static_cast<std::int32_t>(v))) continue;
          const Eigen::Vector3d x = V.row(v).transpose() + displacement_.row(v).transpose();
          worst = std::max(worst, -gap(static_cast<std::int32_t>(v), x, nullptr, nullptr));
        }
        last_.max_penetration = worst;
        break;
      }
    }
  } catch (...) {
    last_ = previous;
    constraints_ = solved_constraints_;
    prescribed_ = solved_prescribed_;
    throw;
  }
  solved_constraints_ = constraints_;
  solved_prescribed_ = prescribed_;
  last_.constraints = static_cast<std::int64_t>(constraints_.size());
  last_.contact_vertices = static_cast<std::int64_t>(contact_.size());
  last_.capacitance = capacitance_.counters();
  last_.microseconds = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  // The cost model learns from what solves really take (a plain solve, no contact rounds).
  if (options_.budget_us > 0 && options_.flops_per_us == 0 && obstacle_.kind == Obstacle::Kind::none && last_predicted_flops_ > 1e5 &&
      last_.microseconds > 0)
    flop_rate_ = 0.7 * flop_rate_ + 0.3 * (last_predicted_flops_ / last_.microseconds);
  return last_;
}

// ---------------------------------------------------------------------------------------------
// Results

Eigen::Vector3d Simulator::displacement(std::int32_t vertex) {
  if (vertex < 0 || vertex >= num_vertices()) throw Error(fmt::format("vertex {} is not in the mesh (0..{})", vertex, num_vertices() - 1));
  if (field_valid_) return displacement_.row(vertex).transpose();
  if (model_->is_fixed(vertex)) return Eigen::Vector3d::Zero();
  // Selective evaluation (§3.2.4): this row only.
  sync(*field_sum_, field_applied_, field_terms_, body_force_);
  Eigen::Vector3d u = field_sum_->row(vertex);
  std::size_t o = 0;
  for (const Constraint& c : constraints_) {
    if (!c.normal_only && c.vertex == vertex) return Eigen::Vector3d(prescribed_[o], prescribed_[o + 1], prescribed_[o + 2]);
    o += c.size();
  }
  return u;
}

Eigen::MatrixXd Simulator::displacements(const std::vector<std::int32_t>& vertices) {
  Eigen::MatrixXd out(static_cast<Eigen::Index>(vertices.size()), 3);
  for (std::size_t a = 0; a < vertices.size(); ++a) out.row(static_cast<Eigen::Index>(a)) = displacement(vertices[a]).transpose();
  return out;
}

const Eigen::MatrixXd& Simulator::displacements() {
  evaluate_field();
  return displacement_;
}

Eigen::MatrixXd Simulator::displacements_at_level(int level) {
  const MultiresMesh& mesh = model_->mesh();
  if (level < 0 || level > mesh.levels) throw Error(fmt::format("level {} is outside 0..{}", level, mesh.levels));
  const std::int64_t nl = mesh.level_count[static_cast<std::size_t>(level)];
  Eigen::MatrixXd u(nl, 3);
  if (reference_) {
    u = displacements().topRows(nl);
    return u;
  }
  sync(*field_sum_, field_applied_, field_terms_, body_force_);
  field_sum_->up_to_level(level, u);
  for (std::int64_t v = 0; v < nl; ++v)
    if (model_->is_fixed(static_cast<std::int32_t>(v))) u.row(v).setZero();
  std::size_t o = 0;
  for (const Constraint& c : constraints_) {
    if (!c.normal_only && c.vertex < nl) u.row(c.vertex) = Eigen::RowVector3d(prescribed_[o], prescribed_[o + 1], prescribed_[o + 2]);
    o += c.size();
  }
  return u;
}

MatrixX3d Simulator::detail_positions(int level) {
  const MultiresMesh& mesh = model_->mesh();
  MatrixX3d u = displacements_at_level(level);
  for (int l = level; l < mesh.levels; ++l) {
    const SubdivisionStep step = subdivide_connectivity(mesh.faces[static_cast<std::size_t>(l)], u.rows());
    u = loop_positions(u, mesh.faces[static_cast<std::size_t>(l)], step, mesh.weights);
  }
  return mesh.V + u;
}

Eigen::Vector3d Simulator::traction(std::int32_t vertex) {
  if (vertex < 0 || vertex >= num_vertices()) throw Error(fmt::format("vertex {} is not in the mesh (0..{})", vertex, num_vertices() - 1));
  if (!model_->is_fixed(vertex)) return traction_field_.row(vertex).transpose();
  if (reference_solution_ && reference_) return reference_solution_->traction.row(vertex).transpose();
  // Support traction: the fixed row of the field, E-scaled.
  if (field_valid_) return model_->youngs_modulus() * field_.row(vertex).transpose();
  sync(*field_sum_, field_applied_, field_terms_, body_force_);
  return model_->youngs_modulus() * field_sum_->row(vertex);
}

Eigen::MatrixXd Simulator::tractions() {
  if (reference_ && reference_solution_) return reference_solution_->traction;
  evaluate_field();
  Eigen::MatrixXd out = traction_field_;
  for (std::int64_t v = 0; v < num_vertices(); ++v)
    if (model_->is_fixed(static_cast<std::int32_t>(v))) out.row(v) = model_->youngs_modulus() * field_.row(v);
  return out;
}

std::vector<Constraint> Simulator::constrained() const { return solved_constraints_; }

std::vector<std::int32_t> Simulator::contact_vertices() const {
  std::vector<std::int32_t> out;
  for (std::size_t i = user_.size(); i < solved_constraints_.size(); ++i) out.push_back(solved_constraints_[i].vertex);
  return out;
}

Eigen::Vector3d Simulator::proxy_position() {
  if (proxy_vertex_ < 0) return obstacle_.center;
  return model_->mesh().V.row(proxy_vertex_).transpose() + displacement(proxy_vertex_);
}

namespace {
// A number after "key": in the GF file's discretisation JSON (written by gf-precompute).
std::optional<double> json_number(const std::string& json, const std::string& key) {
  const std::string k = "\"" + key + "\": ";
  const std::size_t at = json.find(k);
  if (at == std::string::npos) return std::nullopt;
  const char* p = json.c_str() + at + k.size();
  char* end = nullptr;
  const double v = std::strtod(p, &end);
  if (end == p) return std::nullopt;
  return v;
}
}  // namespace

std::shared_ptr<const ReferenceSolver> make_reference_solver(const GreensOperator& model) {
  if (model.method().rfind("bem", 0) == 0)
    return std::make_shared<BemReferenceSolver>(model.mesh().finest_mesh(), Material{model.youngs_modulus(), model.poisson_ratio()});
  if (model.method().rfind("fem", 0) == 0) {
    // The same tetrahedral mesh again (TetGen is deterministic for the same surface and switches),
    // homogeneous isotropic material only: the regions are recorded as text, not re-read.
    const std::string& d = model.discretisation();
    const auto q = json_number(d, "radius_edge_ratio_bound"), a = json_number(d, "max_volume_bound");
    if (!q || !a) throw Error("the FEM model does not record its tetrahedral mesh options (radius_edge_ratio_bound, max_volume_bound)");
    const std::size_t list = d.find("\"materials\": [\"base: isotropic");
    const std::size_t close = list == std::string::npos ? list : d.find(']', list);
    if (list == std::string::npos || d.find("\", \"", list) < close)
      throw Error("--reference on FEM models supports a homogeneous isotropic material only (this model records another)");
    TetMeshOptions tets;
    tets.radius_edge_ratio = *q;
    tets.max_volume = *a;
    tets.order = model.method() == "fem-quadratic-tet" ? 2 : 1;
    MaterialLayout layout;
    layout.base = isotropic_material(model.youngs_modulus(), model.poisson_ratio());
    return std::make_shared<FemReferenceSolver>(model.mesh().finest_mesh(), tets, layout, "model");
  }
  throw Error(fmt::format("no direct solver for models computed by '{}'", model.method()));
}

}  // namespace gf
