// A triangle mesh: vertex positions (n x 3, file length units) and faces (m x 3 vertex indices,
// counter-clockwise seen from outside, so face normals point out of the solid).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace gf {

using MatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using MatrixX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct TriMesh {
  MatrixX3d V;
  MatrixX3i F;
  int num_vertices() const { return static_cast<int>(V.rows()); }
  int num_faces() const { return static_cast<int>(F.rows()); }
};

}  // namespace gf
