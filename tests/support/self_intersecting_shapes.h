// Closed 2-manifold meshes for the self-intersection tests (tests/mesh/test_self_intersection.cpp,
// tests/tools/test_gf_subdivide.cpp): valid inputs whose surface crosses itself, at once or only
// after Loop subdivision.
#pragma once
#include <cmath>

#include "gf/core/tri_mesh.h"
#include "gf/mesh/shapes.h"

namespace gf::test {

// Two components: an L-shaped block (the profile (0,0) (2,0) (2,1) (1,1) (1,2) (0,2) in the x-z
// plane, extruded over y in [0, 2]: 12 vertices, 20 faces) and a sphere of radius 0.3 (an
// icosphere of 642 vertices) in its notch, centred at y = 1 on the bisector of the notch's concave
// edge (x = z = 1), `gap` from that edge. The sphere is (sqrt(2)/2 (0.3 + gap) - 0.3) from the
// notch's two faces: it crosses them for gap < 0.124. Loop subdivision rounds the concave edge
// outwards into the notch: at gap = 0.2 the input is clean and level 1 crosses the sphere (both
// CGAL and TetGen's `tetgen -d` find it).
inline TriMesh l_block_with_sphere(double gap) {
  const double profile[6][2] = {{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
  const TriMesh ball = make_icosphere(3, 0.3);
  TriMesh m;
  m.V.resize(12 + ball.V.rows(), 3);
  m.F.resize(20 + ball.F.rows(), 3);
  for (int s = 0; s < 2; ++s)
    for (int k = 0; k < 6; ++k) m.V.row(6 * s + k) << profile[k][0], 2.0 * s, profile[k][1];
  int f = 0;
  const int fan[4][3] = {{3, 4, 5}, {3, 5, 0}, {3, 0, 1}, {3, 1, 2}};  // the caps, from the concave vertex
  for (const auto& t : fan) {
    m.F.row(f++) << t[0], t[1], t[2];
    m.F.row(f++) << t[0] + 6, t[2] + 6, t[1] + 6;
  }
  for (int k = 0; k < 6; ++k) {  // the sides
    const int a = k, b = (k + 1) % 6;
    m.F.row(f++) << a, b + 6, b;
    m.F.row(f++) << a, a + 6, b + 6;
  }
  const double d = (0.3 + gap) / std::sqrt(2.0);
  const Eigen::RowVector3d centre(1 + d, 1, 1 + d);
  for (Eigen::Index i = 0; i < ball.V.rows(); ++i) m.V.row(12 + i) = ball.V.row(i) + centre;
  for (Eigen::Index i = 0; i < ball.F.rows(); ++i) m.F.row(f++) = ball.F.row(i).array() + 12;
  return m;
}

}  // namespace gf::test
