#include "gf/mesh/shapes.h"

#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <tuple>
#include <vector>

#include "gf/mesh/loop_subdivide.h"

namespace gf {

TriMesh make_icosahedron(double radius) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  TriMesh m;
  m.V.resize(12, 3);
  m.V << -1, t, 0, 1, t, 0, -1, -t, 0, 1, -t, 0, 0, -1, t, 0, 1, t, 0, -1, -t, 0, 1, -t, t, 0, -1, t, 0, 1, -t, 0, -1,
      -t, 0, 1;
  m.V *= radius / std::sqrt(1 + t * t);
  m.F.resize(20, 3);
  m.F << 0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11, 1, 5, 9, 5, 11, 4, 11, 10, 2, 10, 7, 6, 7, 1, 8, 3, 9, 4, 3,
      4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9, 4, 9, 5, 2, 4, 11, 6, 2, 10, 8, 6, 7, 9, 8, 1;
  return m;
}

TriMesh refine_flat(const TriMesh& mesh) {
  const SubdivisionStep step = subdivide_connectivity(mesh.F, mesh.num_vertices());
  TriMesh out;
  out.V.resize(mesh.V.rows() + static_cast<Eigen::Index>(step.odd.size()), 3);
  out.V.topRows(mesh.V.rows()) = mesh.V;
  for (std::size_t i = 0; i < step.odd.size(); ++i)
    out.V.row(mesh.V.rows() + static_cast<Eigen::Index>(i)) =
        0.5 * (mesh.V.row(step.odd[i].a) + mesh.V.row(step.odd[i].b));
  out.F = step.faces;
  return out;
}

TriMesh make_icosphere(int levels, double radius) {
  TriMesh m = make_icosahedron(radius);
  for (int l = 0; l < levels; ++l) {
    m = refine_flat(m);
    for (Eigen::Index i = 0; i < m.V.rows(); ++i) m.V.row(i) *= radius / m.V.row(i).norm();
  }
  return m;
}

TriMesh make_torus(double R, double r, int nu, int nv) {
  TriMesh m;
  m.V.resize(nu * nv, 3);
  m.F.resize(2 * nu * nv, 3);
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * std::numbers::pi * i / nu, v = 2 * std::numbers::pi * j / nv;
      m.V.row(i * nv + j) << (R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u), r * std::sin(v);
    }
  int f = 0;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const int a = i * nv + j, b = ((i + 1) % nu) * nv + j, c = ((i + 1) % nu) * nv + (j + 1) % nv,
                d = i * nv + (j + 1) % nv;
      m.F.row(f++) << a, b, c;
      m.F.row(f++) << a, c, d;
    }
  return m;
}

TriMesh make_box(double sx, double sy, double sz) {
  TriMesh m;
  m.V.resize(8, 3);
  for (int i = 0; i < 8; ++i)
    m.V.row(i) << ((i & 1) ? 0.5 : -0.5) * sx, ((i & 2) ? 0.5 : -0.5) * sy, ((i & 4) ? 0.5 : -0.5) * sz;
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  return m;
}

TriMesh make_double_torus() {
  // Voxels of a 3 x 5 x 1 slab, minus (1,1) and (1,3): two holes, genus 2. No two voxels touch
  // along an edge only, so the boundary is a 2-manifold.
  const int nx = 3, ny = 5;
  auto solid = [&](int x, int y, int z) {
    if (x < 0 || y < 0 || z != 0 || x >= nx || y >= ny) return false;
    return !(x == 1 && (y == 1 || y == 3));
  };
  std::map<std::array<int, 3>, int> index;
  std::vector<std::array<int, 3>> points;
  auto vid = [&](int x, int y, int z) {
    const std::array<int, 3> k{x, y, z};
    auto it = index.find(k);
    if (it != index.end()) return it->second;
    const int id = static_cast<int>(points.size());
    index.emplace(k, id);
    points.push_back(k);
    return id;
  };
  std::vector<std::array<int, 3>> faces;
  // For each voxel face adjacent to empty space: a quad with outward normal, split in two.
  for (int x = 0; x < nx; ++x)
    for (int y = 0; y < ny; ++y) {
      if (!solid(x, y, 0)) continue;
      for (int axis = 0; axis < 3; ++axis)
        for (int side = 0; side < 2; ++side) {
          int d[3] = {0, 0, 0};
          d[axis] = side ? 1 : -1;
          if (solid(x + d[0], y + d[1], d[2])) continue;
          // Quad corners on the face, counter-clockwise seen from outside.
          const int u = (axis + 1) % 3, w = (axis + 2) % 3;
          std::array<std::array<int, 3>, 4> c{};
          const int base[3] = {x, y, 0};
          for (int k = 0; k < 4; ++k) {
            int p[3] = {base[0], base[1], base[2]};
            p[axis] += side;
            const int du = (k == 1 || k == 2) ? 1 : 0, dw = (k >= 2) ? 1 : 0;
            p[u] += du;
            p[w] += dw;
            c[k] = {p[0], p[1], p[2]};
          }
          std::array<int, 4> q{};
          for (int k = 0; k < 4; ++k) q[k] = vid(c[k][0], c[k][1], c[k][2]);
          // (u, w, axis) is right-handed; corners 0,1,2,3 run counter-clockwise about +axis.
          if (side) {
            faces.push_back({q[0], q[1], q[2]});
            faces.push_back({q[0], q[2], q[3]});
          } else {
            faces.push_back({q[0], q[2], q[1]});
            faces.push_back({q[0], q[3], q[2]});
          }
        }
    }
  TriMesh m;
  m.V.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i)
    m.V.row(static_cast<Eigen::Index>(i)) << points[i][0] - nx / 2.0, points[i][1] - ny / 2.0, points[i][2] - 0.5;
  m.F.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f)
    m.F.row(static_cast<Eigen::Index>(f)) << faces[f][0], faces[f][1], faces[f][2];
  return m;
}

}  // namespace gf
