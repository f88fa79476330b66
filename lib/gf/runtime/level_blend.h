// Blending over a constraint-level switch ("geomorphing"; beyond the paper, whose §8 leaves smooth
// level changes as future work). When graceful degradation moves a contact to another level, the
// solved field and force jump by the difference of the two levels' solutions: a visible pop and a
// felt kick. LevelBlend hides the jump over a few frames: at a switch it measures what the new
// level changes on the same data, the offset between the last output and the new level's
// reproduction of it (Simulator::reproduce: the new constraint set holding the last output at its
// vertices; one more C^-1 product), so the motion of this frame is not held back; it adds the
// offset to the new solutions, fading linearly to zero over `frames` frames. Without a
// reproduction it falls back to the last output plus its last change as the reference. Between
// switches the output is the solution itself; a switch during a fade starts a new fade from the
// current output. Shown fields are then not exact solutions for those frames: the price of the
// smoothness, measured by gf/studies/degradation_study.h.
//
// Inputs: per frame the solved displacements (n x 3, length units) and constraint force (force
// units), and whether the constraint level changed since the previous frame.
#pragma once
#include <functional>

#include <Eigen/Core>

#include "gf/runtime/simulator.h"

namespace gf {

// Whether the constraint levels solved changed between two frames: the coarsest level, whether
// the set was degraded, or how many constraints were solved coarser than asked.
inline bool level_switched(const SolveReport& previous, const SolveReport& current) {
  return previous.level != current.level || previous.degraded != current.degraded ||
         previous.coarsened != current.coarsened;
}

class LevelBlend {
 public:
  explicit LevelBlend(int frames);  // frames >= 0; 0 passes every frame through
  // The new level's solution for a given field at its constrained vertices (Simulator::reproduce).
  using Reproducer = std::function<Simulator::Reproduction(const Eigen::MatrixXd& field)>;
  // Replaces `u` and `force` by what to show for this frame; `reproduce` is called at a switch.
  void apply(bool level_switched, Eigen::MatrixXd& u, Eigen::Vector3d& force, const Reproducer& reproduce = {});
  void reset();
  int frames() const { return frames_; }
  bool blending() const { return remaining_ > 0; }

 private:
  int frames_;
  int frames_seen_ = 0;
  int remaining_ = 0;                               // frames left in the current fade
  Eigen::MatrixXd last_u_, previous_u_, offset_u_;  // outputs t-1 and t-2; the fade's offset
  Eigen::Vector3d last_f_ = Eigen::Vector3d::Zero(), previous_f_ = Eigen::Vector3d::Zero(),
                  offset_f_ = Eigen::Vector3d::Zero();
};

}  // namespace gf
