#include "gf/runtime/field_accumulator.h"

#include <utility>

namespace gf {

FieldAccumulator::FieldAccumulator(std::shared_ptr<const GreensOperator> model, std::shared_ptr<Scratch> scratch)
    : model_(std::move(model)),
      sum_(model_->accumulator()),
      target_(scratch ? std::move(scratch) : std::make_shared<Scratch>()) {}

void FieldAccumulator::sync(const std::vector<FieldTerm>& terms, const Eigen::Vector3d& body_force) {
  const double inv_E = 1.0 / model_->youngs_modulus();
  const std::int64_t n = model_->num_vertices();
  Scratch& target = *target_;
  // Too many incremental terms since the last clean sum: start again (bounds round-off and, for
  // dense storage, the pending list).
  if (adds_ > 4 * static_cast<std::int64_t>(terms.size()) + 64) {
    sum_->clear();
    applied_.clear();
    applied_body_.setZero();
    adds_ = 0;
    ++rebuilds_;
  }
  // Target weights by key; then every key in either set gets its difference added.
  target.clear();
  for (const FieldTerm& t : terms) {
    const std::int64_t key = static_cast<std::int64_t>(t.level) * n + t.vertex;
    auto [it, fresh] = target.try_emplace(key, t.w * inv_E);
    if (!fresh) it->second += t.w * inv_E;
  }
  for (auto it = applied_.begin(); it != applied_.end();) {
    auto t = target.find(it->first);
    const Eigen::Vector3d goal = t == target.end() ? Eigen::Vector3d::Zero() : t->second;
    const Eigen::Vector3d delta = goal - it->second;
    if (delta.squaredNorm() > 0) {
      sum_->add(static_cast<std::int32_t>(it->first % n), delta, static_cast<int>(it->first / n));
      ++adds_;
    }
    if (t == target.end()) {
      it = applied_.erase(it);
    } else {
      it->second = goal;
      target.erase(t);
      ++it;
    }
  }
  for (const auto& [key, goal] : target) {  // new keys
    if (goal.squaredNorm() > 0) {
      sum_->add(static_cast<std::int32_t>(key % n), goal, static_cast<int>(key / n));
      ++adds_;
    }
    applied_.emplace(key, goal);
  }
  const Eigen::Vector3d body = body_force * inv_E;
  if ((body - applied_body_).squaredNorm() > 0) {
    sum_->add_body_force(body - applied_body_);
    ++adds_;
    applied_body_ = body;
  }
}

}  // namespace gf
