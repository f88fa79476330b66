// The tests' standard model, built one way everywhere: the icosahedron's Loop sphere at L levels
// (L = 2: 162 vertices, 3: 642, 4: 2562) standing on its lowest 20% (`lowest:0.2`).
//
//   sphere_mesh_file(L)          the gf-mesh file as the tools write it (gf-subdivide), in the
//                                test's scratch folder; for tests of the tools themselves.
//   sphere_greens_file(L)        its dense GFs by gf-precompute (E = 1, ν = 0.3).
//   sphere_model(L, material)    the same mesh and its BEM GFs built in process (no tools run),
//                                as the file structs the runtime loads.
//
// Each is built once per test process and argument set, then shared (the BEM dominates a test's
// time). Units: the mesh's lengths (the sphere's radius is about 0.7), the material's pressure unit.
#pragma once
#include <map>
#include <memory>
#include <string>
#include <tuple>

#include <gtest/gtest.h>

#include "formats/greens_file.h"
#include "formats/mesh_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/material.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "test_support.h"

namespace gf::test {

inline const std::string& sphere_mesh_file(int levels) {
  static std::map<int, std::string> cache;
  auto it = cache.find(levels);
  if (it != cache.end()) return it->second;
  const std::string obj = scratch("ico.obj"), out = scratch("ico" + std::to_string(levels) + ".mesh.h5");
  if (!file_exists(obj)) write_mesh(obj, make_icosahedron());
  const auto r =
      run(tool("gf-subdivide") + " " + obj + " -l " + std::to_string(levels) + " --fix lowest:0.2 -q -o " + out);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return cache.emplace(levels, out).first->second;
}

inline const std::string& sphere_greens_file(int levels) {
  static std::map<int, std::string> cache;
  auto it = cache.find(levels);
  if (it != cache.end()) return it->second;
  const std::string out = scratch("ico" + std::to_string(levels) + ".greens.h5");
  const auto r = run(tool("gf-precompute") + " " + sphere_mesh_file(levels) + " -q -o " + out);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return cache.emplace(levels, out).first->second;
}

struct SphereModel {
  formats::MeshFile mesh;
  std::shared_ptr<formats::GreensFile> greens;  // free columns, float64, body force included
  Material material;
};

inline const SphereModel& sphere_model(int levels, Material material = {1.0, 0.3}) {
  static std::map<std::tuple<int, double, double>, SphereModel> cache;
  const auto key = std::make_tuple(levels, material.youngs_modulus, material.poisson_ratio);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  SphereModel m;
  m.material = material;
  const TriMesh base = make_icosahedron();
  m.mesh.topology = check_closed_manifold(base, "ico");
  m.mesh.mesh = loop_subdivide(base, levels);
  m.mesh.support = select_support(m.mesh.mesh, {"lowest:0.2"}, "ico");
  GreensFunctions gfs = compute_greens_functions(m.mesh.mesh.finest_mesh(), m.mesh.support->fixed, material);
  m.greens =
      std::make_shared<formats::GreensFile>(formats::make_greens_file(m.mesh, std::move(gfs), "free", false, "{}"));
  return cache.emplace(key, std::move(m)).first->second;
}

}  // namespace gf::test
