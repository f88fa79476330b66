// Model files for the C API's tests (tests/capi), built in process from the runtime and the BEM only
// (no CGAL, no tools): the icosahedron's Loop sphere at L levels standing on its lowest 20%, as
// sphere_models.h builds it, written as a dense gf-greens file and as a wavelet-compressed
// gf-sparse-greens file (lifted linear, ε = 0.05) in the test's scratch folder. The icosahedron is
// spelled out here (gf::make_icosahedron lives in gf::mesh, which links CGAL) so that the
// ThreadSanitizer build compiles the runtime, the BEM and the C API only.
// Each file is built once per test process and level. Units: the mesh's lengths (the sphere's
// radius is about 0.7), E = 1, ν = 0.3.
#pragma once
#include <cmath>
#include <map>
#include <string>
#include <utility>

#include "formats/greens_file.h"
#include "formats/mesh_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/material.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/support.h"
#include "gf/models/compressed_models.h"
#include "test_support.h"

namespace gf::test {

// The regular icosahedron on the unit sphere, faces oriented outward.
inline TriMesh capi_icosahedron() {
  const double p = (1 + std::sqrt(5.0)) / 2;
  TriMesh m;
  m.V.resize(12, 3);
  m.V << -1, p, 0, 1, p, 0, -1, -p, 0, 1, -p, 0, 0, -1, p, 0, 1, p, 0, -1, -p, 0, 1, -p, p, 0, -1, p, 0, 1, -p, 0, -1,
      -p, 0, 1;
  m.V /= std::sqrt(1 + p * p);
  m.F.resize(20, 3);
  m.F << 0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11, 1, 5, 9, 5, 11, 4, 11, 10, 2, 10, 7, 6, 7, 1, 8, 3, 9, 4, 3,
      4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9, 4, 9, 5, 2, 4, 11, 6, 2, 10, 8, 6, 7, 9, 8, 1;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    if ((b - a).cross(c - a).dot(a + b + c) < 0) std::swap(m.F(f, 1), m.F(f, 2));
  }
  return m;
}

struct CapiModelFiles {
  std::string dense, sparse;
};

inline const CapiModelFiles& capi_sphere_files(int levels) {
  static std::map<int, CapiModelFiles> cache;
  auto it = cache.find(levels);
  if (it != cache.end()) return it->second;
  const TriMesh base = capi_icosahedron();
  formats::MeshFile mesh;
  mesh.topology = check_closed_manifold(base, "ico");
  mesh.mesh = loop_subdivide(base, levels);
  mesh.support = select_support(mesh.mesh, {"lowest:0.2"}, "ico");
  GreensFunctions gfs = compute_greens_functions(mesh.mesh.finest_mesh(), mesh.support->fixed, Material{1.0, 0.3});
  formats::GreensFile greens = formats::make_greens_file(mesh, std::move(gfs), "free", false, "{}");
  CapiModelFiles files;
  files.dense = scratch("capi_ico" + std::to_string(levels) + ".greens.h5");
  files.sparse = scratch("capi_ico" + std::to_string(levels) + ".sparse.h5");
  h5::Provenance dense_provenance;
  dense_provenance.writer = "capi_models.h";
  formats::write_greens_file(files.dense, greens, dense_provenance);
  const formats::WaveletGreensFile wavelet = wavelet_transform_model(greens, {.scheme = WaveletScheme::lifted_linear});
  const formats::SparseGreensFile sparse = threshold_wavelet_model(wavelet, {.epsilon = 0.05});
  h5::Provenance sparse_provenance;
  sparse_provenance.writer = "capi_models.h";
  formats::write_sparse_greens_file(files.sparse, sparse, sparse_provenance);
  return cache.emplace(levels, files).first->second;
}

}  // namespace gf::test
