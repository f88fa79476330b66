#include "gf/runtime/level_blend.h"

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

LevelBlend::LevelBlend(int frames) : frames_(frames) {
  if (frames < 0) throw UsageError(fmt::format("the blend length must be >= 0 frames, not {}", frames));
}

void LevelBlend::reset() {
  frames_seen_ = 0;
  remaining_ = 0;
}

void LevelBlend::apply(bool level_switched, Eigen::MatrixXd& u, Eigen::Vector3d& force, const Reproducer& reproduce) {
  if (frames_seen_ > 0 && last_u_.rows() != u.rows()) reset();
  if (frames_ > 0 && level_switched && frames_seen_ > 0) {
    if (reproduce) {  // what the switch changes on the last frame's shape
      const Simulator::Reproduction r = reproduce(last_u_);
      offset_u_ = last_u_ - r.displacement;
      offset_f_ = last_f_ - r.force;
    } else {  // where the output was heading: the last frame plus its last change
      Eigen::MatrixXd predicted = last_u_;
      Eigen::Vector3d predicted_f = last_f_;
      if (frames_seen_ > 1) {
        predicted += last_u_ - previous_u_;
        predicted_f += last_f_ - previous_f_;
      }
      offset_u_ = predicted - u;
      offset_f_ = predicted_f - force;
    }
    remaining_ = frames_;
  }
  if (remaining_ > 0) {
    const double w = static_cast<double>(remaining_) / static_cast<double>(frames_ + 1);
    u += w * offset_u_;
    force += w * offset_f_;
    --remaining_;
  }
  if (frames_seen_ > 0) {
    previous_u_.swap(last_u_);
    previous_f_ = last_f_;
  }
  last_u_ = u;
  last_f_ = force;
  ++frames_seen_;
}

}  // namespace gf
