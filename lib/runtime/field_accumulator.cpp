#include "gf/runtime/field_accumulator.h"

#include <utility>

namespace gf {

FieldAccumulator::FieldAccumulator(std::shared_ptr<const GreensOperator> model, std::shared_ptr<Scratch> scratch)
    : model_(std::move(model)),
      sum_(model_->accumulator()),
      target_(scratch ? std::move(scratch) : std::make_shared<Scratch>()) {}

void FieldAccumulator::size_scratch() {
  const std::size_t keys =
      static_cast<std::size_t>(model_->top_level() + 1) * static_cast<std::size_t>(model_->num_vertices());
  Scratch& t = *target_;
  if (t.goal.size() < keys) {
    t.goal.assign(keys, Eigen::Vector3d::Zero());
    t.state.assign(keys, 0);
  }
}

void FieldAccumulator::reserve(std::size_t terms) {
  size_scratch();
  target_->keys.reserve(terms);
  applied_.reserve(terms);
}

void FieldAccumulator::sync(const std::vector<FieldTerm>& terms, const Eigen::Vector3d& body_force) {
  const double inv_E = 1.0 / model_->youngs_modulus();
  const std::int64_t n = model_->num_vertices();
  size_scratch();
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
  target.keys.clear();
  for (const FieldTerm& t : terms) {
    const std::int64_t key = static_cast<std::int64_t>(t.level) * n + t.vertex;
    const std::size_t k = static_cast<std::size_t>(key);
    if (!target.state[k]) {
      target.state[k] = 1;
      target.goal[k] = t.w * inv_E;
      target.keys.push_back(key);
    } else {
      target.goal[k] += t.w * inv_E;
    }
  }
  struct Reset {  // the scratch is all 0 again however sync leaves (add throws for a missing column)
    Scratch& t;
    ~Reset() {
      for (std::int64_t key : t.keys) t.state[static_cast<std::size_t>(key)] = 0;
      t.keys.clear();
    }
  } reset{target};
  for (std::size_t i = 0; i < applied_.size();) {
    const std::int64_t key = applied_[i].first;
    const std::size_t k = static_cast<std::size_t>(key);
    const bool asked = target.state[k] != 0;
    const Eigen::Vector3d goal = asked ? target.goal[k] : Eigen::Vector3d::Zero();
    const Eigen::Vector3d delta = goal - applied_[i].second;
    if (delta.squaredNorm() > 0) {
      sum_->add(static_cast<std::int32_t>(key % n), delta, static_cast<int>(key / n));
      ++adds_;
    }
    if (!asked) {  // dropped: the last entry takes its place
      if (i + 1 != applied_.size()) applied_[i] = applied_.back();
      applied_.pop_back();
    } else {
      applied_[i].second = goal;
      target.state[k] = 2;
      ++i;
    }
  }
  for (std::int64_t key : target.keys) {  // new keys, in the order asked
    const std::size_t k = static_cast<std::size_t>(key);
    if (target.state[k] == 1) {
      const Eigen::Vector3d& goal = target.goal[k];
      if (goal.squaredNorm() > 0) {
        sum_->add(static_cast<std::int32_t>(key % n), goal, static_cast<int>(key / n));
        ++adds_;
      }
      applied_.emplace_back(key, goal);
    }
  }
  const Eigen::Vector3d body = body_force * inv_E;
  if ((body - applied_body_).squaredNorm() > 0) {
    sum_->add_body_force(body - applied_body_);
    ++adds_;
    applied_body_ = body;
  }
}

}  // namespace gf
