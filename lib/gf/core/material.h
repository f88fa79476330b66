// A homogeneous, isotropic, linear elastic material (docs/algorithms.md §4).
//
// youngs_modulus E: any unit of pressure (Pa, MPa, ...), used consistently with the tractions and
// body forces given to gf. poisson_ratio ν: dimensionless, -1 < ν < 1/2 (ν = 1/2 is the
// incompressible limit where the Kelvin solution's (1 - 2ν) terms vanish and collocation BEM
// becomes ill-posed for displacement unknowns).
#pragma once
#include <string>

namespace gf {

struct Material {
  double youngs_modulus = 1.0;  // E
  double poisson_ratio = 0.3;   // ν

  double shear_modulus() const { return youngs_modulus / (2.0 * (1.0 + poisson_ratio)); }  // μ
  double lame_lambda() const {                                                             // λ
    return youngs_modulus * poisson_ratio / ((1.0 + poisson_ratio) * (1.0 - 2.0 * poisson_ratio));
  }
};

// Throws gf::UsageError (the values come from flags or files the user wrote) naming `source`
// (e.g. "--youngs-modulus" or a file name) when E is not finite and > 0 or ν is not in (-1, 0.5).
void validate_material(const Material& m, const std::string& source = "material");

}  // namespace gf
