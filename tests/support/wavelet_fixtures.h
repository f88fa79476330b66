// Meshes and domains shared by the wavelet tests (each test program compiles on its own, so these
// are inline): the three procedural meshes, and domains that exercise every case of §6 —
// everything, a half-space and its complement, holes, a single base vertex, domains missing whole
// levels, a random subset.
#pragma once
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/wavelets/surface_wavelets.h"

namespace gf::test {
inline const WaveletScheme all_schemes[] = {WaveletScheme::linear, WaveletScheme::lifted_linear,
                                            WaveletScheme::butterfly, WaveletScheme::lifted_butterfly};

struct NamedMesh {
  std::string name;
  MultiresMesh mm;
};

// A rows x cols matrix of standard normal numbers, the same for the same seed.
inline Eigen::MatrixXd random_matrix(Eigen::Index rows, Eigen::Index cols, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  Eigen::MatrixXd X(rows, cols);
  for (Eigen::Index c = 0; c < cols; ++c)
    for (Eigen::Index r = 0; r < rows; ++r) X(r, c) = g(rng);
  return X;
}

inline const std::vector<NamedMesh>& meshes() {
  static const std::vector<NamedMesh> m = [] {
    std::vector<NamedMesh> v;
    v.push_back({"icosahedron L3", loop_subdivide(make_icosahedron(), 3)});
    v.push_back({"torus L2", loop_subdivide(make_torus(2.0, 0.7, 12, 8), 2)});
    v.push_back({"double torus L2", loop_subdivide(make_double_torus(), 2)});
    return v;
  }();
  return m;
}

struct Domain {
  std::string name;
  std::vector<std::int32_t> v;
};

inline std::vector<std::int32_t> ball_complement(const MultiresMesh& mm, const std::vector<Eigen::Vector3d>& centres,
                                                 double r, bool inside) {
  std::vector<std::int32_t> d;
  for (std::int32_t i = 0; i < mm.num_vertices(); ++i) {
    bool in = false;
    for (const Eigen::Vector3d& c : centres) in = in || (mm.V.row(i).transpose() - c).norm() < r;
    if (in == inside) d.push_back(i);
  }
  return d;
}

// The domains of the brief: everything, a half-space free domain and its fixed complement, one with
// holes, one with a single base vertex, fixed domains missing whole levels, a random subset.
inline std::vector<Domain> domains(const MultiresMesh& mm) {
  std::vector<Domain> out;
  const std::int32_t n = static_cast<std::int32_t>(mm.num_vertices());
  std::vector<std::int32_t> all(static_cast<std::size_t>(n));
  for (std::int32_t i = 0; i < n; ++i) all[i] = i;
  out.push_back({"all", all});
  set_verbosity(Verbosity::quiet);
  const Support sup = select_support(mm, {"lowest:0.25"}, "test");
  out.push_back({"free (above the lowest quarter)", sup.free_domain()});
  out.push_back({"fixed (lowest quarter)", sup.fixed_domain()});
  const Eigen::Vector3d lo = mm.V.colwise().minCoeff(), hi = mm.V.colwise().maxCoeff();
  const double diag = (hi - lo).norm();
  out.push_back({"holes", ball_complement(mm, {mm.V.row(0), mm.V.row(n / 2), mm.V.row(n - 1)}, 0.12 * diag, false)});
  // A patch around base vertex 0 that reaches no other base vertex.
  double nearest = 1e300;
  for (std::int32_t i = 1; i < mm.num_base_vertices(); ++i)
    nearest = std::min(nearest, (mm.V.row(i) - mm.V.row(0)).norm());
  out.push_back({"single base vertex", ball_complement(mm, {mm.V.row(0)}, 0.7 * nearest, true)});
  // A patch around a finest vertex that holds no base vertex: level 0 (and maybe more) is empty.
  const Eigen::Vector3d c = mm.V.row(n - 1);
  double to_base = 1e300, to_coarser = 1e300;
  for (std::int32_t i = 0; i < mm.level_count[mm.levels - 1]; ++i) {
    const double d = (mm.V.row(i).transpose() - c).norm();
    to_coarser = std::min(to_coarser, d);
    if (i < mm.num_base_vertices()) to_base = std::min(to_base, d);
  }
  out.push_back({"no base vertex", ball_complement(mm, {c}, 0.95 * to_base, true)});
  out.push_back({"finest level only", ball_complement(mm, {c}, 0.9 * to_coarser + 1e-9, true)});
  std::mt19937 rng(7);
  std::vector<std::int32_t> random;
  for (std::int32_t i = 0; i < n; ++i)
    if (std::uniform_real_distribution<double>(0, 1)(rng) < 0.6) random.push_back(i);
  out.push_back({"random 60%", random});
  return out;
}

}  // namespace gf::test
