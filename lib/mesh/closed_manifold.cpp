#include "gf/mesh/closed_manifold.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/core/log.h"

namespace gf {
namespace {

struct HalfEdge {
  std::uint64_t key;  // undirected edge key min * n + max
  int face;
  int from, to;
};

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

// Vertex numbers in messages are 1-based like OBJ files; `index_base` says so in one place.
constexpr int index_base = 1;

// Topological checks on a triangle index list; returns per-face component ids.
// Throws gf::Error on open boundaries, non-manifold edges/vertices, inconsistent orientation.
std::vector<int> check_topology(const MatrixX3i& F, int n, const std::string& name, int* num_components,
                                int* num_edges) {
  const int m = static_cast<int>(F.rows());
  std::vector<HalfEdge> he;
  he.reserve(3 * static_cast<std::size_t>(m));
  for (int f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      he.push_back({static_cast<std::uint64_t>(std::min(a, b)) * static_cast<std::uint64_t>(n) +
                        static_cast<std::uint64_t>(std::max(a, b)),
                    f, a, b});
    }
  std::sort(he.begin(), he.end(),
            [](const HalfEdge& x, const HalfEdge& y) { return x.key != y.key ? x.key < y.key : x.face < y.face; });
  UnionFind uf(m);
  std::size_t boundary = 0, first_boundary = SIZE_MAX;
  int edges = 0;
  for (std::size_t i = 0; i < he.size();) {
    std::size_t j = i;
    while (j < he.size() && he[j].key == he[i].key) ++j;
    ++edges;
    const std::size_t count = j - i;
    if (count == 1) {
      if (boundary++ == 0) first_boundary = i;
    } else if (count > 2) {
      throw Error(fmt::format("{}: non-manifold edge ({}, {}) is shared by {} faces", name, he[i].from + index_base,
                              he[i].to + index_base, count));
    } else {
      if (he[i].from == he[i + 1].from)
        throw Error(fmt::format(
            "{}: inconsistent orientation: faces {} and {} traverse edge ({}, {}) in the same direction", name,
            he[i].face + index_base, he[i + 1].face + index_base, he[i].from + index_base, he[i].to + index_base));
      uf.unite(he[i].face, he[i + 1].face);
    }
    i = j;
  }
  if (boundary > 0)
    throw Error(
        fmt::format("{}: open boundary: {} edges belong to one face only, e.g. ({}, {}); "
                    "gf needs a closed surface (fill the holes first)",
                    name, boundary, he[first_boundary].from + index_base, he[first_boundary].to + index_base));

  // Vertex manifoldness: the faces around each vertex must form one fan. With every edge shared by
  // two faces in opposite directions, the map "outgoing half-edge v->a  =>  next outgoing v->c of
  // the face containing a->v" is a permutation of v's faces; it must be one cycle.
  std::vector<int> face_count(n, 0);
  for (int f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) ++face_count[F(f, k)];
  // For each directed half-edge a->b, the face containing it: lookup via sorted directed keys.
  std::vector<std::pair<std::uint64_t, int>> directed;
  directed.reserve(3 * static_cast<std::size_t>(m));
  for (int f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k)
      directed.push_back({static_cast<std::uint64_t>(F(f, k)) * static_cast<std::uint64_t>(n) +
                              static_cast<std::uint64_t>(F(f, (k + 1) % 3)),
                          f});
  std::sort(directed.begin(), directed.end());
  auto face_of = [&](int a, int b) {
    const std::uint64_t key =
        static_cast<std::uint64_t>(a) * static_cast<std::uint64_t>(n) + static_cast<std::uint64_t>(b);
    auto it = std::lower_bound(directed.begin(), directed.end(), std::make_pair(key, -1));
    return it->second;
  };
  std::vector<char> visited(n, 0);
  for (int f0 = 0; f0 < m; ++f0)
    for (int k0 = 0; k0 < 3; ++k0) {
      const int v = F(f0, k0);
      if (visited[v]) continue;
      visited[v] = 1;
      int f = f0, k = k0, steps = 0;
      do {
        // In face f, v is at k; the edge entering v is (F(f,k-1) -> v); the face across it has v -> F(f,k-1).
        const int prev = F(f, (k + 2) % 3);
        f = face_of(v, prev);
        k = F(f, 0) == v ? 0 : F(f, 1) == v ? 1 : 2;
        ++steps;
      } while (f != f0 && steps <= face_count[v]);
      if (steps != face_count[v])
        throw Error(fmt::format("{}: non-manifold vertex {}: its {} faces form more than one fan", name, v + index_base,
                                face_count[v]));
    }

  std::vector<int> comp(m);
  std::vector<int> label(m, -1);
  int c = 0;
  for (int f = 0; f < m; ++f) {
    const int r = uf.find(f);
    if (label[r] < 0) label[r] = c++;
    comp[f] = label[r];
  }
  *num_components = c;
  *num_edges = edges;
  return comp;
}

MeshTopology topology_of(const MatrixX3i& F, int n, const std::vector<int>& comp, int num_components, int edges) {
  MeshTopology t;
  t.components = num_components;
  t.euler_characteristic = n - edges + static_cast<int>(F.rows());
  std::vector<std::int64_t> cv(num_components, 0), cf(num_components, 0);
  std::vector<int> vcomp(n, -1);
  for (int f = 0; f < F.rows(); ++f) {
    ++cf[comp[f]];
    for (int k = 0; k < 3; ++k) vcomp[F(f, k)] = comp[f];
  }
  for (int v = 0; v < n; ++v) ++cv[vcomp[v]];
  // Closed surface: E = 3F/2, chi = V - F/2.
  for (int c = 0; c < num_components; ++c) {
    const std::int64_t chi = cv[c] - cf[c] / 2;
    t.genus.push_back(static_cast<int>((2 - chi) / 2));
  }
  return t;
}

}  // namespace

int MeshTopology::total_genus() const { return std::accumulate(genus.begin(), genus.end(), 0); }

double signed_volume(const TriMesh& mesh) {
  double vol = 0;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    vol += a.dot(b.cross(c));
  }
  return vol / 6.0;
}

TriMesh make_closed_manifold(const PolygonSoup& soup, const std::string& name, MeshTopology* topology,
                             const ClosedManifoldOptions& options) {
  const std::size_t np = soup.points.size();
  if (np == 0) throw Error(fmt::format("{}: the mesh has no vertices", name));
  if (soup.polygons.empty()) throw Error(fmt::format("{}: the mesh has no faces", name));
  for (std::size_t i = 0; i < np; ++i)
    for (double x : soup.points[i])
      if (!std::isfinite(x))
        throw Error(fmt::format("{}: vertex {} has a non-finite coordinate ({})", name, i + index_base, x));

  // Faces: triangles only, no repeated index.
  const std::size_t m = soup.polygons.size();
  for (std::size_t f = 0; f < m; ++f) {
    const auto& p = soup.polygons[f];
    if (p.size() != 3)
      throw Error(
          fmt::format("{}: face {} has {} vertices; only triangles are accepted (triangulate the "
                      "mesh first, gf does not triangulate polygons)",
                      name, f + index_base, p.size()));
    for (std::size_t v : p)
      if (v >= np)
        throw Error(fmt::format("{}: face {} refers to missing vertex {}", name, f + index_base, v + index_base));
    if (p[0] == p[1] || p[1] == p[2] || p[0] == p[2])
      throw Error(fmt::format("{}: face {} is degenerate: it repeats a vertex ({} {} {})", name, f + index_base,
                              p[0] + index_base, p[1] + index_base, p[2] + index_base));
  }

  // Unused vertices: drop them, keep the order of the rest.
  std::vector<int> remap(np, -1);
  for (const auto& p : soup.polygons)
    for (std::size_t v : p) remap[v] = 0;
  int n = 0;
  for (std::size_t i = 0; i < np; ++i)
    if (remap[i] == 0) remap[i] = n++;
  if (static_cast<std::size_t>(n) != np)
    notice("{}: removed {} unused vertices ({} remain)", name, np - static_cast<std::size_t>(n), n);

  TriMesh mesh;
  mesh.V.resize(n, 3);
  for (std::size_t i = 0; i < np; ++i)
    if (remap[i] >= 0)
      for (int d = 0; d < 3; ++d) mesh.V(remap[i], d) = soup.points[i][d];
  mesh.F.resize(static_cast<Eigen::Index>(m), 3);
  for (std::size_t f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) mesh.F(static_cast<Eigen::Index>(f), k) = remap[soup.polygons[f][k]];

  // Zero-area faces, relative to the model's size.
  const double diag2 = (mesh.V.colwise().maxCoeff() - mesh.V.colwise().minCoeff()).squaredNorm();
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    if (0.5 * (b - a).cross(c - a).norm() <= options.zero_area_tolerance * diag2)
      throw Error(fmt::format("{}: face {} has zero area (degenerate triangle)", name, f + index_base));
  }

  // Duplicate faces (same vertex set, either orientation).
  {
    std::vector<std::pair<std::array<int, 3>, int>> keys(mesh.num_faces());
    for (int f = 0; f < mesh.num_faces(); ++f) {
      std::array<int, 3> k{mesh.F(f, 0), mesh.F(f, 1), mesh.F(f, 2)};
      std::sort(k.begin(), k.end());
      keys[f] = {k, f};
    }
    std::sort(keys.begin(), keys.end());
    for (std::size_t i = 1; i < keys.size(); ++i)
      if (keys[i].first == keys[i - 1].first)
        throw Error(fmt::format("{}: faces {} and {} are duplicates (both use vertices {} {} {})", name,
                                keys[i - 1].second + index_base, keys[i].second + index_base,
                                keys[i].first[0] + index_base, keys[i].first[1] + index_base,
                                keys[i].first[2] + index_base));
  }

  int num_components = 0, edges = 0;
  const std::vector<int> comp = check_topology(mesh.F, n, name, &num_components, &edges);

  // Orientation: each component's signed volume must be positive; flip inward ones.
  std::vector<double> vol(num_components, 0.0);
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)), b = mesh.V.row(mesh.F(f, 1)), c = mesh.V.row(mesh.F(f, 2));
    vol[comp[f]] += a.dot(b.cross(c)) / 6.0;
  }
  int flipped = 0;
  for (int c = 0; c < num_components; ++c) {
    if (vol[c] < 0) ++flipped;
    if (vol[c] == 0) throw Error(fmt::format("{}: component {} encloses no volume", name, c + 1));
  }
  if (flipped > 0) {
    for (int f = 0; f < mesh.num_faces(); ++f)
      if (vol[comp[f]] < 0) std::swap(mesh.F(f, 1), mesh.F(f, 2));
    notice("{}: the surface was wound inward (negative enclosed volume); turned outward{}", name,
           num_components > 1 ? fmt::format(" ({} of {} components)", flipped, num_components) : "");
  }
  if (topology) *topology = topology_of(mesh.F, n, comp, num_components, edges);
  return mesh;
}

MeshTopology check_closed_manifold(const TriMesh& mesh, const std::string& name) {
  int num_components = 0, edges = 0;
  const std::vector<int> comp = check_topology(mesh.F, mesh.num_vertices(), name, &num_components, &edges);
  return topology_of(mesh.F, mesh.num_vertices(), comp, num_components, edges);
}

}  // namespace gf
