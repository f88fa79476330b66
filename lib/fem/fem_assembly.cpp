#include "gf/fem/fem_assembly.h"

#include <algorithm>
#include <cstdint>

#include <fmt/core.h>
#include <Eigen/LU>

#include "gf/core/error.h"

namespace gf {

namespace {

using Vec3 = Eigen::Vector3d;

// Gradients of the barycentric coordinates λ_0..λ_3 (rows) and the volume of a tetrahedron.
void barycentric_gradients(const TetMesh& m, int e, Eigen::Matrix<double, 4, 3>& grad, double& volume) {
  const Vec3 x0 = m.nodes.row(m.tets(e, 0)).transpose();
  Eigen::Matrix3d J;
  for (int k = 0; k < 3; ++k) J.col(k) = m.nodes.row(m.tets(e, k + 1)).transpose() - x0;
  volume = J.determinant() / 6.0;
  if (!(volume > 0)) throw Error(fmt::format("tetrahedron {} has volume {} (not positive)", e, volume));
  const Eigen::Matrix3d Jinv = J.inverse();  // row k: gradient of λ_{k+1}
  grad.bottomRows<3>() = Jinv;
  grad.row(0) = -Jinv.colwise().sum();
}

// Adds w Bᵀ D B for shape-function gradients g (rows, one per node) to Ke.
void add_btdb(const Eigen::MatrixXd& g, const Matrix6d& D, double w, Eigen::MatrixXd& Ke) {
  const int k = static_cast<int>(g.rows());
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(6, 3 * k);
  for (int a = 0; a < k; ++a) {
    const double gx = g(a, 0), gy = g(a, 1), gz = g(a, 2);
    B(0, 3 * a) = gx;
    B(1, 3 * a + 1) = gy;
    B(2, 3 * a + 2) = gz;
    B(3, 3 * a + 1) = gz, B(3, 3 * a + 2) = gy;  // γ_yz
    B(4, 3 * a) = gz, B(4, 3 * a + 2) = gx;      // γ_zx
    B(5, 3 * a) = gy, B(5, 3 * a + 1) = gx;      // γ_xy
  }
  Ke.noalias() += w * B.transpose() * (D * B);
}

constexpr int tet_edge[6][2] = {{0, 1}, {1, 2}, {2, 0}, {0, 3}, {1, 3}, {2, 3}};

}  // namespace

std::vector<int> element_materials(const TetMesh& mesh, const MaterialLayout& layout) {
  std::vector<int> mat(static_cast<std::size_t>(mesh.num_tets()), 0);
  if (layout.regions.empty()) return mat;
  for (int e = 0; e < mesh.num_tets(); ++e) {
    Vec3 c = Vec3::Zero();
    for (int k = 0; k < 4; ++k) c += mesh.nodes.row(mesh.tets(e, k)).transpose();
    mat[static_cast<std::size_t>(e)] = layout.material_at(c / 4.0);
  }
  return mat;
}

Eigen::MatrixXd element_stiffness(const TetMesh& m, int e, const Matrix6d& D) {
  Eigen::Matrix<double, 4, 3> gl;
  double volume;
  barycentric_gradients(m, e, gl, volume);
  const int k = m.nodes_per_tet();
  Eigen::MatrixXd Ke = Eigen::MatrixXd::Zero(3 * k, 3 * k);
  if (k == 4) {
    add_btdb(gl, D, volume, Ke);
    return Ke;
  }
  // 4-point rule of degree 2 (Keast): barycentric (α, β, β, β) and permutations, weight V/4.
  const double alpha = 0.5854101966249685, beta = 0.1381966011250105;
  Eigen::MatrixXd g(10, 3);
  for (int q = 0; q < 4; ++q) {
    double lam[4] = {beta, beta, beta, beta};
    lam[q] = alpha;
    for (int a = 0; a < 4; ++a) g.row(a) = (4 * lam[a] - 1) * gl.row(a);
    for (int s = 0; s < 6; ++s) {
      const int i = tet_edge[s][0], j = tet_edge[s][1];
      g.row(4 + s) = 4 * (lam[i] * gl.row(j) + lam[j] * gl.row(i));
    }
    add_btdb(g, D, volume / 4, Ke);
  }
  return Ke;
}

Eigen::SparseMatrix<double> assemble_stiffness(const TetMesh& m, const std::vector<Matrix6d>& D,
                                               const std::vector<int>& material, double scale) {
  const std::int64_t N = m.num_nodes();
  const int k = m.nodes_per_tet();
  if (material.size() != static_cast<std::size_t>(m.num_tets()))
    throw Error(fmt::format("stiffness: {} material indices for {} tetrahedra", material.size(), m.num_tets()));
  // Node-pair pattern (column node b, row node a), sorted: 3x3 blocks of the CSC matrix.
  std::vector<std::int64_t> pairs;
  pairs.reserve(static_cast<std::size_t>(m.num_tets()) * k * k);
  for (int e = 0; e < m.num_tets(); ++e)
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k; ++j) pairs.push_back(static_cast<std::int64_t>(m.tets(e, j)) * N + m.tets(e, i));
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  std::vector<std::int64_t> node_start(static_cast<std::size_t>(N + 1), 0);  // first pair of column node b
  for (std::int64_t p : pairs) ++node_start[static_cast<std::size_t>(p / N + 1)];
  for (std::int64_t b = 0; b < N; ++b)
    node_start[static_cast<std::size_t>(b + 1)] += node_start[static_cast<std::size_t>(b)];
  const std::int64_t nnz = 9 * static_cast<std::int64_t>(pairs.size());
  if (nnz > std::int64_t{2147483647}) throw Error("stiffness: more than 2^31 nonzeros");
  std::vector<int> outer(static_cast<std::size_t>(3 * N + 1)), inner(static_cast<std::size_t>(nnz));
  std::vector<double> values(static_cast<std::size_t>(nnz), 0.0);
  for (std::int64_t b = 0; b < N; ++b) {
    const std::int64_t p0 = node_start[static_cast<std::size_t>(b)],
                       deg = node_start[static_cast<std::size_t>(b + 1)] - p0;
    for (int c = 0; c < 3; ++c) {
      const std::int64_t col_start = 9 * p0 + 3 * deg * c;
      outer[static_cast<std::size_t>(3 * b + c)] = static_cast<int>(col_start);
      for (std::int64_t q = 0; q < deg; ++q) {
        const std::int64_t a = pairs[static_cast<std::size_t>(p0 + q)] % N;
        for (int r = 0; r < 3; ++r)
          inner[static_cast<std::size_t>(col_start + 3 * q + r)] = static_cast<int>(3 * a + r);
      }
    }
  }
  outer[static_cast<std::size_t>(3 * N)] = static_cast<int>(nnz);
  std::vector<Matrix6d> Ds(D.size());
  for (std::size_t i = 0; i < D.size(); ++i) Ds[i] = scale * D[i];
  std::vector<std::int64_t> slot(static_cast<std::size_t>(k * k));
  for (int e = 0; e < m.num_tets(); ++e) {
    const int mi = material[static_cast<std::size_t>(e)];
    if (mi < 0 || mi >= static_cast<int>(Ds.size()))
      throw Error(fmt::format("stiffness: tetrahedron {} has material {} of {}", e, mi, Ds.size()));
    const Eigen::MatrixXd Ke = element_stiffness(m, e, Ds[static_cast<std::size_t>(mi)]);
    for (int j = 0; j < k; ++j) {
      const std::int64_t b = m.tets(e, j), p0 = node_start[static_cast<std::size_t>(b)],
                         deg = node_start[static_cast<std::size_t>(b + 1)] - p0;
      for (int i = 0; i < k; ++i) {
        const std::int64_t key = b * N + m.tets(e, i);
        const auto it = std::lower_bound(pairs.begin() + p0, pairs.begin() + p0 + deg, key);
        const std::int64_t q = it - (pairs.begin() + p0);
        for (int c = 0; c < 3; ++c) {
          const std::int64_t base = 9 * p0 + 3 * deg * c + 3 * q;
          for (int r = 0; r < 3; ++r) values[static_cast<std::size_t>(base + r)] += Ke(3 * i + r, 3 * j + c);
        }
      }
    }
  }
  const Eigen::Map<const Eigen::SparseMatrix<double>> map(3 * N, 3 * N, nnz, outer.data(), inner.data(), values.data());
  return Eigen::SparseMatrix<double>(map);
}

Eigen::SparseMatrix<double> boundary_mass_matrix(const TriMesh& s) {
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<std::size_t>(s.num_faces()) * 9);
  for (int f = 0; f < s.num_faces(); ++f) {
    const Vec3 p0 = s.V.row(s.F(f, 0)), p1 = s.V.row(s.F(f, 1)), p2 = s.V.row(s.F(f, 2));
    const double area = 0.5 * (p1 - p0).cross(p2 - p0).norm();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) t.emplace_back(s.F(f, i), s.F(f, j), area / (i == j ? 6.0 : 12.0));
  }
  Eigen::SparseMatrix<double> M(s.num_vertices(), s.num_vertices());
  M.setFromTriplets(t.begin(), t.end());
  return M;
}

Eigen::SparseMatrix<double> surface_load_matrix(const TetMesh& m) {
  const int n = m.num_surface_vertices;
  TriMesh s;
  s.V = m.nodes.topRows(n);
  s.F = m.surface_faces;
  if (m.order == 1) {
    Eigen::SparseMatrix<double> M = boundary_mass_matrix(s);
    Eigen::SparseMatrix<double> S(m.num_nodes(), n);
    std::vector<Eigen::Triplet<double>> t;
    for (int j = 0; j < M.outerSize(); ++j)
      for (Eigen::SparseMatrix<double>::InnerIterator it(M, j); it; ++it)
        t.emplace_back(it.row(), it.col(), it.value());
    S.setFromTriplets(t.begin(), t.end());
    return S;
  }
  std::vector<Eigen::Triplet<double>> t;
  for (int f = 0; f < s.num_faces(); ++f) {
    const int v[3] = {s.F(f, 0), s.F(f, 1), s.F(f, 2)};
    const Vec3 p0 = s.V.row(v[0]), p1 = s.V.row(v[1]), p2 = s.V.row(v[2]);
    const double A = 0.5 * (p1 - p0).cross(p2 - p0).norm();
    const auto& mid = m.surface_face_mid[static_cast<std::size_t>(f)];  // edges (0,1), (1,2), (2,0)
    for (int a = 0; a < 3; ++a)
      for (int j = 0; j < 3; ++j) t.emplace_back(v[a], v[j], a == j ? A / 30 : -A / 60);
    for (int e = 0; e < 3; ++e)
      for (int j = 0; j < 3; ++j) {
        const bool on_edge = j == e || j == (e + 1) % 3;
        t.emplace_back(mid[static_cast<std::size_t>(e)], v[j], on_edge ? 2 * A / 15 : A / 15);
      }
  }
  Eigen::SparseMatrix<double> S(m.num_nodes(), n);
  S.setFromTriplets(t.begin(), t.end());
  return S;
}

Eigen::SparseMatrix<double> surface_vertex_transfer(const TetMesh& m) {
  const int n = m.num_surface_vertices;
  std::vector<Eigen::Triplet<double>> t;
  for (int j = 0; j < n; ++j) t.emplace_back(j, j, 1.0);
  if (m.order == 2)
    for (int f = 0; f < m.surface_faces.rows(); ++f)
      for (int e = 0; e < 3; ++e) {
        const int mid = m.surface_face_mid[static_cast<std::size_t>(f)][static_cast<std::size_t>(e)];
        t.emplace_back(mid, m.surface_faces(f, e), 0.5);
        t.emplace_back(mid, m.surface_faces(f, (e + 1) % 3), 0.5);
      }
  Eigen::SparseMatrix<double> T(m.num_nodes(), n);
  // Each surface edge belongs to two triangles: keep one of its two equal entries.
  T.setFromTriplets(t.begin(), t.end(), [](double a, double) { return a; });
  return T;
}

Eigen::VectorXd body_load_vector(const TetMesh& m) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(m.num_nodes());
  Eigen::Matrix<double, 4, 3> g;
  double volume;
  for (int e = 0; e < m.num_tets(); ++e) {
    barycentric_gradients(m, e, g, volume);
    if (m.order == 1) {
      for (int k = 0; k < 4; ++k) f[m.tets(e, k)] += volume / 4;
    } else {
      for (int k = 0; k < 4; ++k) f[m.tets(e, k)] -= volume / 20;
      for (int k = 4; k < 10; ++k) f[m.tets(e, k)] += volume / 5;
    }
  }
  return f;
}

}  // namespace gf
