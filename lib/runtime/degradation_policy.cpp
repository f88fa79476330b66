#include "gf/runtime/degradation_policy.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <unordered_map>
#include <utility>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

DegradationPolicy::DegradationPolicy(std::shared_ptr<const GreensOperator> model, const DegradationOptions& options)
    : model_(std::move(model)), options_(options) {
  if (!(options_.budget_us >= 0) || !std::isfinite(options_.budget_us))
    throw UsageError("the budget must be a finite number >= 0");
  if (!(options_.flops_per_us >= 0) || !std::isfinite(options_.flops_per_us))
    throw UsageError("the flop rate must be a finite number >= 0");
  if (!(options_.max_condition >= 1)) throw UsageError("the degradation's condition limit must be >= 1");
  if (options_.budget_us > 0) calibrate();
}

void DegradationPolicy::set_budget(double us) {
  if (!(us >= 0) || !std::isfinite(us))
    throw Error(fmt::format("the budget must be a finite number >= 0 of microseconds, not {}", us));
  options_.budget_us = us;
  if (us > 0 && flop_rate_ == 0) calibrate();
}

void DegradationPolicy::calibrate() {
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
  const std::int64_t n = model_->num_vertices();
  std::vector<std::int32_t> free;
  for (std::int64_t v = 0; v < n && free.size() < 64; v += std::max<std::int64_t>(1, n / 64))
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

void DegradationPolicy::learn(double microseconds) {
  // The cost model learns from what solves really take.
  if (options_.budget_us > 0 && options_.flops_per_us == 0 && last_predicted_flops_ > 1e5 && microseconds > 0)
    flop_rate_ = 0.7 * flop_rate_ + 0.3 * (last_predicted_flops_ / microseconds);
}

double DegradationPolicy::predict_flops(const std::vector<UserConstraint>& users, const DegradationInputs& in) const {
  // The capacitance change (update or refactorisation, as CapacitanceMatrix::set chooses), the
  // blocks it reads, and the solve g_S = C^-1 (D^T v0).
  const auto& current = in.capacitance.constraints();
  std::unordered_map<std::int32_t, const Constraint*> by_vertex;
  for (const Constraint& c : current) by_vertex[c.vertex] = &c;
  double m = 0, changed = 0, s = 0;
  for (const UserConstraint& uc : users) {
    m += uc.c.size();
    ++s;
    auto it = by_vertex.find(uc.c.vertex);
    if (it == by_vertex.end() || !it->second->same_as(uc.c)) ++changed;
  }
  for (const Constraint& c : in.contact) {
    m += c.size();
    ++s;
  }
  const double m_old = static_cast<double>(in.capacitance.scalar_size());
  changed += std::max(0.0, static_cast<double>(current.size()) - (s - changed));  // removals
  const double block_read = block_read_flops_;                                    // per 3x3 block of Ξ_SS (calibrated)
  const double update = changed * (CapacitanceMatrix::update_flops(std::max(m, m_old), 3) + 2 * s * block_read);
  const double factor = CapacitanceMatrix::factor_flops(m) + s * s * block_read;
  return (changed > 0 ? std::min(update, factor) : 0.0) + 2.0 * m * m + 18.0 * s;
}

std::vector<UserConstraint> DegradationPolicy::coarsened(const std::vector<UserConstraint>& users,
                                                         const DegradationInputs& in,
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
        if (c.c.normal_only) c.c.normal = in.normals.row(v).transpose();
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
    const std::int32_t own = in.user_index[static_cast<std::size_t>(c.c.vertex)];
    if (own >= 0 && in.user[static_cast<std::size_t>(own)].c.normal_only == c.c.normal_only) {
      const UserConstraint& u = in.user[static_cast<std::size_t>(own)];
      c.displacement = u.displacement;
      c.normal_displacement = u.normal_displacement;
      if (u.c.normal_only) c.c.normal = u.c.normal;
      c.sources.assign(1, c.c.vertex);
      continue;
    }
    c.displacement.setZero();
    c.normal_displacement = 0;
    for (std::int32_t v : c.sources) {
      const UserConstraint& u = in.user[static_cast<std::size_t>(in.user_index[static_cast<std::size_t>(v)])];
      c.displacement += u.displacement;
      c.normal_displacement += u.normal_displacement;
    }
    c.displacement /= static_cast<double>(c.sources.size());
    c.normal_displacement /= static_cast<double>(c.sources.size());
  }
  return out;
}

bool DegradationPolicy::same_levels(const std::vector<UserConstraint>& a, const std::vector<UserConstraint>& b) {
  return a.size() == b.size() &&
         std::equal(a.begin(), a.end(), b.begin(),
                    [](const UserConstraint& x, const UserConstraint& y) { return x.c.level == y.c.level; });
}

DegradationPolicy::Plan DegradationPolicy::plan(const std::vector<UserConstraint>& users, const DegradationInputs& in) {
  Plan out;
  double flops = predict_flops(users, in);
  out.users = options_.mode == Degradation::uniform ? degrade_uniform(users, in, flops, out)
                                                    : degrade_graded(users, in, flops, out);
  out.predicted_us = flops / flop_rate_;
  last_predicted_flops_ = flops;
  return out;
}

std::optional<std::vector<UserConstraint>> DegradationPolicy::coarser_after_refusal(
    const std::vector<UserConstraint>& solved, const DegradationInputs& in) {
  std::vector<UserConstraint> coarser = coarsened(solved, in);
  if (same_levels(coarser, solved)) return std::nullopt;
  last_predicted_flops_ = predict_flops(coarser, in);
  return coarser;
}

std::vector<UserConstraint> DegradationPolicy::degrade_uniform(std::vector<UserConstraint> users,
                                                               const DegradationInputs& in, double& flops,
                                                               Plan& plan) const {
  while (flops / flop_rate_ > options_.budget_us) {
    std::vector<UserConstraint> coarser = coarsened(users, in);
    if (same_levels(coarser, users)) {
      plan.over_budget = true;  // nothing coarser to go to: solve here and say so
      break;
    }
    users = std::move(coarser);
    plan.degraded = true;
    flops = predict_flops(users, in);
  }
  return users;
}

std::vector<UserConstraint> DegradationPolicy::degrade_graded(std::vector<UserConstraint> users,
                                                              const DegradationInputs& in, double& flops,
                                                              Plan& plan) const {
  const MatrixX3d& V = model_->mesh().V;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const UserConstraint& uc : users) centre += V.row(uc.c.vertex).transpose();
  if (!users.empty()) centre /= static_cast<double>(users.size());
  while (flops / flop_rate_ > options_.budget_us) {
    int finest = -1;
    for (const UserConstraint& uc : users) finest = std::max(finest, uc.c.level);
    if (finest <= 0 || !model_->has_level(finest - 1)) {
      plan.over_budget = true;  // nothing coarser to go to: solve here and say so
      break;
    }
    // The constraints at the finest level present, in the order they coarsen: the middle first
    // (graded) or the outskirts first (ties by vertex, so the choice is deterministic).
    std::vector<std::size_t> ring;
    for (std::size_t i = 0; i < users.size(); ++i)
      if (users[i].c.level == finest) ring.push_back(i);
    std::vector<double> r2(users.size(), 0);
    for (std::size_t i : ring) r2[i] = (V.row(users[i].c.vertex).transpose() - centre).squaredNorm();
    const bool outskirts_first = options_.mode == Degradation::graded_outskirts;
    std::sort(ring.begin(), ring.end(), [&](std::size_t a, std::size_t b) {
      if (r2[a] != r2[b]) return outskirts_first ? r2[a] > r2[b] : r2[a] < r2[b];
      return users[a].c.vertex < users[b].c.vertex;
    });
    std::vector<char> mask(users.size(), 0);
    auto coarsen_first = [&](std::size_t k) {
      std::fill(mask.begin(), mask.end(), 0);
      for (std::size_t j = 0; j < k; ++j) mask[ring[j]] = 1;
      return coarsened(users, in, &mask);
    };
    std::vector<UserConstraint> all = coarsen_first(ring.size());
    const double all_flops = predict_flops(all, in);
    if (all_flops / flop_rate_ > options_.budget_us) {  // the whole ring and more: go on a level down
      users = std::move(all);
      flops = all_flops;
      plan.degraded = true;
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
      const double f = predict_flops(trial, in);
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
    plan.degraded = true;
    break;
  }
  return users;
}

}  // namespace gf
