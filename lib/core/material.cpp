#include "gf/core/material.h"

#include <cmath>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

void validate_material(const Material& m, const std::string& source) {
  if (!std::isfinite(m.youngs_modulus) || m.youngs_modulus <= 0.0)
    throw UsageError(fmt::format("{}: Young's modulus must be a finite number > 0, got {}", source, m.youngs_modulus));
  if (!std::isfinite(m.poisson_ratio) || m.poisson_ratio <= -1.0 || m.poisson_ratio >= 0.5)
    throw UsageError(
        fmt::format("{}: Poisson's ratio must lie strictly between -1 and 0.5, got {}", source, m.poisson_ratio));
}

}  // namespace gf
