// Small meshes and helpers shared by the finite element tests (tests/fem/).
#pragma once
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "gf/core/tri_mesh.h"
#include "gf/fem/fem_assembly.h"
#include "gf/fem/tet_mesh.h"
#include "gf/mesh/shapes.h"

namespace gf::test_fem {

// The unit icosphere at `level` (42, 162, 642 vertices) with the vertices below z = -0.6 fixed.
struct Sphere {
  TriMesh surface;
  std::vector<std::uint8_t> fixed;
};
inline Sphere sphere(int level, double fix_below = -0.6) {
  Sphere s;
  s.surface = make_icosphere(level);
  s.fixed.resize(static_cast<std::size_t>(s.surface.num_vertices()));
  for (int i = 0; i < s.surface.num_vertices(); ++i)
    s.fixed[static_cast<std::size_t>(i)] = s.surface.V(i, 2) < fix_below;
  return s;
}

// Enclosed volume of a closed outward polyhedron (divergence theorem).
inline double enclosed_volume(const TriMesh& m) {
  double v = 0;
  for (int f = 0; f < m.num_faces(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

inline TriMesh surface_of(const TetMesh& m) {
  return TriMesh{m.nodes.topRows(m.num_surface_vertices), m.surface_faces};
}

// Relative asymmetry ||A - Aᵀ||_max / ||A||_max.
inline double asymmetry(const Eigen::MatrixXd& a) {
  return (a - a.transpose()).cwiseAbs().maxCoeff() / a.cwiseAbs().maxCoeff();
}

// Rows of the free vertices' dofs (3 i + axis, i free ascending) of a vertex-order 3n-row matrix.
inline std::vector<Eigen::Index> free_dofs(const std::vector<std::uint8_t>& fixed) {
  std::vector<Eigen::Index> d;
  for (std::size_t i = 0; i < fixed.size(); ++i)
    if (!fixed[i])
      for (int c = 0; c < 3; ++c) d.push_back(static_cast<Eigen::Index>(3 * i + c));
  return d;
}

}  // namespace gf::test_fem
