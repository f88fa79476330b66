// Exact elastostatic fields and measures shared by the BEM tests (header-only, test code).
#pragma once
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "gf/bem/kelvin_kernels.h"
#include "gf/core/material.h"
#include "gf/core/tri_mesh.h"

namespace gf::test_bem {

// The Kelvin field of a point force f at `source` outside the body: u(y) = Uᵀ f = U f, and the
// traction on the plane with normal n at y, p(y) = Tᵀ f (T_ij: traction j due to force e_i).
// Normals: the exact sphere normal y / |y| (vertices lie on the unit sphere).
struct KelvinField {
  Eigen::VectorXd u, p;  // 3n each
};
inline KelvinField kelvin_field_on_sphere(const TriMesh& mesh, const Material& m, const Eigen::Vector3d& source,
                                          const Eigen::Vector3d& force) {
  const KelvinKernel k(m);
  const int n = mesh.num_vertices();
  KelvinField out{Eigen::VectorXd(3 * n), Eigen::VectorXd(3 * n)};
  for (int j = 0; j < n; ++j) {
    const Eigen::Vector3d y = mesh.V.row(j).transpose();
    out.u.segment<3>(3 * j) = k.displacement(source, y).transpose() * force;
    out.p.segment<3>(3 * j) = k.traction(source, y, y.normalized()).transpose() * force;
  }
  return out;
}

// The standard test load: a point force 0.6 R outside the unit sphere, at (1.6, 0, 0), in a
// direction mixing radial and tangential parts. The discretisation error depends on the direction
// (at 162 vertices the residual ||Hu - Gp|| / ||Gp|| is 1.8e-2 for a radial force, 3.1e-2 for a
// tangential one); this one reproduces the spec's prototype figures (docs/algorithms.md §4).
inline Eigen::Vector3d kelvin_source() { return Eigen::Vector3d(1.6, 0.0, 0.0); }
inline Eigen::Vector3d kelvin_force() { return Eigen::Vector3d(1.0, -0.5, 0.25); }

// Support "z < z0" (the clamped cap of docs/algorithms.md §4: z < -0.7).
inline std::vector<std::uint8_t> fix_below(const TriMesh& mesh, double z0) {
  std::vector<std::uint8_t> fixed(static_cast<std::size_t>(mesh.num_vertices()));
  for (int j = 0; j < mesh.num_vertices(); ++j) fixed[static_cast<std::size_t>(j)] = mesh.V(j, 2) < z0;
  return fixed;
}

// Boundary mass matrix M_ij = ∫ φ_i φ_j (area/6 on the diagonal, area/12 off it, per triangle)
// and lumped nodal areas a_i = Σ_j M_ij.
inline Eigen::MatrixXd mass_matrix(const TriMesh& mesh) {
  const int n = mesh.num_vertices();
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n, n);
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d p0 = mesh.V.row(mesh.F(f, 0)), p1 = mesh.V.row(mesh.F(f, 1)), p2 = mesh.V.row(mesh.F(f, 2));
    const double area = 0.5 * (p1 - p0).cross(p2 - p0).norm();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) M(mesh.F(f, a), mesh.F(f, b)) += area / (a == b ? 6.0 : 12.0);
  }
  return M;
}
// Area-weighted mean of the flat face normals at each vertex, not renormalised: σ n̄_j is the
// lumped nodal traction a field σ exerts on the polyhedron (∫ φ_j σ n dΓ ≈ a_j σ n̄_j), the same
// representation the body-force particular solution uses (greens_functions.h).
inline MatrixX3d mean_face_normals(const TriMesh& mesh) {
  MatrixX3d an = MatrixX3d::Zero(mesh.num_vertices(), 3);
  Eigen::VectorXd area = Eigen::VectorXd::Zero(mesh.num_vertices());
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::RowVector3d p0 = mesh.V.row(mesh.F(f, 0)), p1 = mesh.V.row(mesh.F(f, 1)),
                             p2 = mesh.V.row(mesh.F(f, 2));
    const Eigen::RowVector3d c = 0.5 * (p1 - p0).cross(p2 - p0);
    for (int k = 0; k < 3; ++k) {
      an.row(mesh.F(f, k)) += c;
      area[mesh.F(f, k)] += c.norm();
    }
  }
  return an.array().colwise() / area.array();
}

inline Eigen::VectorXd nodal_areas_of(const TriMesh& mesh) { return mass_matrix(mesh).rowwise().sum(); }

// Scalar indices 3 j + axis of the nodes with fixed[j] == want.
inline std::vector<Eigen::Index> dofs_where(const std::vector<std::uint8_t>& fixed, bool want) {
  std::vector<Eigen::Index> d;
  for (std::size_t j = 0; j < fixed.size(); ++j)
    if ((fixed[j] != 0) == want)
      for (int a = 0; a < 3; ++a) d.push_back(3 * static_cast<Eigen::Index>(j) + a);
  return d;
}

inline Eigen::VectorXd select(const Eigen::VectorXd& v, const std::vector<Eigen::Index>& dofs) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(dofs.size()));
  for (std::size_t k = 0; k < dofs.size(); ++k) out[static_cast<Eigen::Index>(k)] = v[dofs[k]];
  return out;
}

}  // namespace gf::test_bem
