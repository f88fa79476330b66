// Elastic materials of the finite element backend (docs/algorithms.md §4, last paragraph: FEM allows
// inhomogeneous and anisotropic materials): isotropic (E, ν) or orthotropic along the model axes,
// per tetrahedron through a layout of spatial region rules.
//
// Voigt order of stresses and strains: xx, yy, zz, yz, zx, xy, with engineering shear strains
// (γ_yz = 2 ε_yz), so σ = D ε and the strain energy density is ½ εᵀ D ε. Moduli in any pressure
// unit, used consistently (the Green's function code divides them by a reference E).
#pragma once
#include <string>
#include <vector>

#include <Eigen/Core>

namespace gf {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

struct FemMaterial {
  bool orthotropic = false;
  double youngs = 1.0, poisson = 0.3;  // isotropic
  // Orthotropic (axes x, y, z): E_x, E_y, E_z; ν_xy, ν_xz, ν_yz (ν_ij: contraction along j under
  // stress along i, ν_ij / E_i = ν_ji / E_j); G_xy, G_xz, G_yz.
  double ex = 1, ey = 1, ez = 1, nu_xy = 0.3, nu_xz = 0.3, nu_yz = 0.3, g_xy = 1, g_xz = 1, g_yz = 1;

  Matrix6d elasticity() const;   // D
  std::string describe() const;  // "isotropic E=.. nu=.." or "orthotropic Ex=.. ..."
};

FemMaterial isotropic_material(double youngs, double poisson);
// Throws gf::UsageError naming `source` unless the moduli are finite and > 0 and D is positive
// definite (isotropic: -1 < ν < 1/2).
void validate_fem_material(const FemMaterial& m, const std::string& source);

// A region of the solid, tested at a tetrahedron's centroid:
//   all                       everywhere
//   x<0.1  y>=2  z<=-1 ...    half-space on one coordinate (<, <=, >, >=)
//   box:X0,Y0,Z0,X1,Y1,Z1     axis-aligned box, inclusive
//   sphere:CX,CY,CZ,R         ball, inclusive (e.g. a stiff core)
struct RegionPredicate {
  enum Kind { all, half_space, box, sphere } kind = all;
  int axis = 0;                         // half_space: 0, 1, 2 = x, y, z
  bool less = true, inclusive = false;  // half_space: <, <=, >, >=
  double v[6] = {0, 0, 0, 0, 0, 0};     // half_space: v[0]; box: min, max; sphere: centre, radius
  bool contains(const Eigen::Vector3d& x) const;
};
// Throws gf::UsageError naming `source` for bad syntax.
RegionPredicate parse_region(const std::string& text, const std::string& source);

struct MaterialRegion {
  std::string region;  // as written
  RegionPredicate predicate;
  FemMaterial material;
};

// A material rule "REGION=E,NU" or "REGION=ortho:EX,EY,EZ,NUXY,NUXZ,NUYZ,GXY,GXZ,GYZ", e.g.
// "sphere:0,0,0,0.5=100,0.3" (a core 100 times stiffer) or "z>0.2=10,0.45" (a layer). Throws
// gf::UsageError naming `source` for bad syntax or material values.
MaterialRegion parse_material_rule(const std::string& text, const std::string& source);
// Parses an orthotropic material "EX,EY,EZ,NUXY,NUXZ,NUYZ,GXY,GXZ,GYZ" (validated).
FemMaterial parse_orthotropic(const std::string& text, const std::string& source);

// The material of every tetrahedron: the base material, overridden by the regions in order (a
// later region wins where regions overlap).
struct MaterialLayout {
  FemMaterial base;
  std::vector<MaterialRegion> regions;

  // Material index of a point: 0 = base, k = regions[k - 1].
  int material_at(const Eigen::Vector3d& x) const;
  const FemMaterial& material(int index) const {
    return index == 0 ? base : regions[static_cast<std::size_t>(index - 1)].material;
  }
  int num_materials() const { return 1 + static_cast<int>(regions.size()); }
  bool homogeneous_isotropic() const { return regions.empty() && !base.orthotropic; }
};

}  // namespace gf
