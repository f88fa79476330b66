#include "gf/fem/fem_materials.h"

#include <cmath>
#include <cstdlib>

#include <fmt/core.h>
#include <Eigen/Eigenvalues>

#include "gf/core/error.h"
#include "gf/core/material.h"

namespace gf {

namespace {

std::vector<double> parse_numbers(const std::string& text, const std::string& what, const std::string& source) {
  std::vector<double> v;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(x))
      throw UsageError(fmt::format("{}: '{}' in {} '{}' is not a finite number", source, item, what, text));
    v.push_back(x);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return v;
}

}  // namespace

FemMaterial isotropic_material(double youngs, double poisson) {
  FemMaterial m;
  m.youngs = youngs;
  m.poisson = poisson;
  return m;
}

Matrix6d FemMaterial::elasticity() const {
  Matrix6d D = Matrix6d::Zero();
  if (!orthotropic) {
    const Material iso{youngs, poisson};
    const double lambda = iso.lame_lambda(), mu = iso.shear_modulus();
    D.topLeftCorner<3, 3>().setConstant(lambda);
    for (int i = 0; i < 3; ++i) D(i, i) = lambda + 2 * mu;
    for (int i = 3; i < 6; ++i) D(i, i) = mu;
    return D;
  }
  Matrix6d S = Matrix6d::Zero();  // compliance, ε = S σ
  S(0, 0) = 1 / ex;
  S(1, 1) = 1 / ey;
  S(2, 2) = 1 / ez;
  S(0, 1) = S(1, 0) = -nu_xy / ex;
  S(0, 2) = S(2, 0) = -nu_xz / ex;
  S(1, 2) = S(2, 1) = -nu_yz / ey;
  S(3, 3) = 1 / g_yz;
  S(4, 4) = 1 / g_xz;
  S(5, 5) = 1 / g_xy;
  D = S.inverse();
  return 0.5 * (D + D.transpose());
}

std::string FemMaterial::describe() const {
  if (!orthotropic) return fmt::format("isotropic E={:.9g} nu={:.9g}", youngs, poisson);
  return fmt::format(
      "orthotropic Ex={:.9g} Ey={:.9g} Ez={:.9g} nu_xy={:.9g} nu_xz={:.9g} nu_yz={:.9g} G_xy={:.9g} "
      "G_xz={:.9g} G_yz={:.9g}",
      ex, ey, ez, nu_xy, nu_xz, nu_yz, g_xy, g_xz, g_yz);
}

void validate_fem_material(const FemMaterial& m, const std::string& source) {
  if (!m.orthotropic) {
    validate_material(Material{m.youngs, m.poisson}, source);
    return;
  }
  for (double x : {m.ex, m.ey, m.ez, m.g_xy, m.g_xz, m.g_yz})
    if (!std::isfinite(x) || x <= 0)
      throw UsageError(fmt::format("{}: orthotropic moduli must be finite and > 0 ({})", source, m.describe()));
  for (double x : {m.nu_xy, m.nu_xz, m.nu_yz})
    if (!std::isfinite(x))
      throw UsageError(fmt::format("{}: a Poisson's ratio is not finite ({})", source, m.describe()));
  Matrix6d S = Matrix6d::Zero();
  S(0, 0) = 1 / m.ex;
  S(1, 1) = 1 / m.ey;
  S(2, 2) = 1 / m.ez;
  S(0, 1) = S(1, 0) = -m.nu_xy / m.ex;
  S(0, 2) = S(2, 0) = -m.nu_xz / m.ex;
  S(1, 2) = S(2, 1) = -m.nu_yz / m.ey;
  const Eigen::Vector3d lam = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(S.topLeftCorner<3, 3>()).eigenvalues();
  if (lam.minCoeff() <= 1e-12 * lam.cwiseAbs().maxCoeff())
    throw UsageError(
        fmt::format("{}: the orthotropic Poisson's ratios make the material unstable (the compliance "
                    "matrix is not positive definite: need 1 - nu_xy nu_yx - nu_yz nu_zy - nu_xz nu_zx "
                    "- 2 nu_yx nu_zy nu_xz > 0 and each nu_ij² < E_i / E_j) ({})",
                    source, m.describe()));
}

FemMaterial parse_orthotropic(const std::string& text, const std::string& source) {
  const std::vector<double> v = parse_numbers(text, "orthotropic material", source);
  if (v.size() != 9)
    throw UsageError(
        fmt::format("{}: an orthotropic material is EX,EY,EZ,NUXY,NUXZ,NUYZ,GXY,GXZ,GYZ (9 numbers), "
                    "not '{}'",
                    source, text));
  FemMaterial m;
  m.orthotropic = true;
  m.ex = v[0], m.ey = v[1], m.ez = v[2], m.nu_xy = v[3], m.nu_xz = v[4], m.nu_yz = v[5];
  m.g_xy = v[6], m.g_xz = v[7], m.g_yz = v[8];
  validate_fem_material(m, source);
  return m;
}

bool RegionPredicate::contains(const Eigen::Vector3d& x) const {
  switch (kind) {
    case all:
      return true;
    case half_space: {
      const double c = x[axis];
      return less ? (inclusive ? c <= v[0] : c < v[0]) : (inclusive ? c >= v[0] : c > v[0]);
    }
    case box:
      for (int k = 0; k < 3; ++k)
        if (x[k] < v[k] || x[k] > v[3 + k]) return false;
      return true;
    case sphere:
      return (x - Eigen::Vector3d(v[0], v[1], v[2])).norm() <= v[3];
  }
  return false;
}

RegionPredicate parse_region(const std::string& text, const std::string& source) {
  RegionPredicate p;
  if (text == "all") return p;
  auto numbers_after = [&](const std::string& prefix, std::size_t count) {
    const std::vector<double> v = parse_numbers(text.substr(prefix.size()), "region", source);
    if (v.size() != count)
      throw UsageError(fmt::format("{}: region '{}' needs {} numbers after '{}'", source, text, count, prefix));
    return v;
  };
  if (text.rfind("box:", 0) == 0) {
    const auto v = numbers_after("box:", 6);
    p.kind = RegionPredicate::box;
    for (int k = 0; k < 6; ++k) p.v[k] = v[static_cast<std::size_t>(k)];
    for (int k = 0; k < 3; ++k)
      if (p.v[k] > p.v[3 + k])
        throw UsageError(fmt::format("{}: region '{}': box minimum above maximum", source, text));
    return p;
  }
  if (text.rfind("sphere:", 0) == 0) {
    const auto v = numbers_after("sphere:", 4);
    p.kind = RegionPredicate::sphere;
    for (int k = 0; k < 4; ++k) p.v[k] = v[static_cast<std::size_t>(k)];
    if (p.v[3] <= 0) throw UsageError(fmt::format("{}: region '{}': the radius must be > 0", source, text));
    return p;
  }
  if (text.size() >= 3 && (text[0] == 'x' || text[0] == 'y' || text[0] == 'z') && (text[1] == '<' || text[1] == '>')) {
    p.kind = RegionPredicate::half_space;
    p.axis = text[0] - 'x';
    p.less = text[1] == '<';
    p.inclusive = text[2] == '=';
    const std::string rest = text.substr(p.inclusive ? 3 : 2);
    const auto v = parse_numbers(rest, "region", source);
    if (v.size() != 1) throw UsageError(fmt::format("{}: region '{}' needs one number", source, text));
    p.v[0] = v[0];
    return p;
  }
  throw UsageError(
      fmt::format("{}: unknown region '{}' (all, x<V, y>=V, ..., box:X0,Y0,Z0,X1,Y1,Z1, "
                  "sphere:CX,CY,CZ,R)",
                  source, text));
}

MaterialRegion parse_material_rule(const std::string& text, const std::string& source) {
  const std::size_t eq = text.rfind('=');
  // "z<=0.5=10,0.3": the material follows the last '='; "<=" / ">=" belong to the region.
  if (eq == std::string::npos || eq == 0 || eq + 1 >= text.size() || text[eq - 1] == '<' || text[eq - 1] == '>')
    throw UsageError(
        fmt::format("{}: a material rule is REGION=E,NU or REGION=ortho:EX,EY,EZ,NUXY,NUXZ,NUYZ,GXY,GXZ,"
                    "GYZ (e.g. 'sphere:0,0,0,0.5=100,0.3', 'z>0.2=10,0.45'), not '{}'",
                    source, text));
  MaterialRegion r;
  r.region = text.substr(0, eq);
  r.predicate = parse_region(r.region, source);
  const std::string mat = text.substr(eq + 1);
  if (mat.rfind("ortho:", 0) == 0) {
    r.material = parse_orthotropic(mat.substr(6), source);
  } else {
    const std::vector<double> v = parse_numbers(mat, "material", source);
    if (v.size() != 2)
      throw UsageError(fmt::format("{}: the material of rule '{}' is E,NU (two numbers) or ortho:...", source, text));
    r.material = isotropic_material(v[0], v[1]);
    validate_fem_material(r.material, source + " '" + text + "'");
  }
  return r;
}

int MaterialLayout::material_at(const Eigen::Vector3d& x) const {
  for (std::size_t k = regions.size(); k-- > 0;)
    if (regions[k].predicate.contains(x)) return static_cast<int>(k) + 1;
  return 0;
}

}  // namespace gf
