// Checks of the values a caller hands the simulator and the contact solver (internal to libgf).
#pragma once
#include <fmt/core.h>
#include <Eigen/Core>

#include "gf/core/error.h"

namespace gf::detail {

// Specified values and probe positions are finite and at most 1e100 in magnitude: no sum of GF
// terms can then overflow, and an answer is never "inf" or "nan" (garbage, not a solution).
constexpr double kMaxMagnitude = 1e100;

// Throws gf::Error naming `what` for a non-finite vector or one out of that range.
inline void require_finite(const Eigen::Vector3d& x, const char* what) {
  if (!x.allFinite()) throw Error(fmt::format("the {} is not finite", what));
  if (x.cwiseAbs().maxCoeff() > kMaxMagnitude)
    throw Error(fmt::format("the {} is out of range (a magnitude above {:g})", what, kMaxMagnitude));
}

}  // namespace gf::detail
