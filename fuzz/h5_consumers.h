// What the tools do with each HDF5 file kind right after reading it, for the fuzz targets: the
// reader alone is not enough, since a reader that lets an inconsistent field through makes the
// consumer crash (a wavelet transform built on a broken mesh, a simulator on a broken model).
#pragma once
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "formats/frames_file.h"
#include "formats/mesh_file.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"
#include "gf/wavelets/wavelet_greens.h"

namespace gf::fuzz {

enum class H5Kind { mesh = 0, greens = 1, wavelet = 2, sparse = 3, frames = 4, hier = 5 };

// gf-subdivide's output as gf-precompute and gf-wavelet see it.
inline void consume_mesh(const std::string& path) {
  const formats::MeshFile m = formats::read_mesh_file(path);
  const TriMesh finest = m.mesh.finest_mesh();
  (void)check_closed_manifold(finest, path);
  (void)m.mesh.nodal_areas(m.mesh.levels);
  if (m.support) {
    (void)m.support->level_counts(m.mesh, false);
    (void)m.support->level_counts(m.mesh, true);
    if (m.support->num_free() > 0 && m.support->num_fixed() > 0)
      (void)DomainWavelets(m.mesh, *m.support, WaveletScheme::lifted_butterfly);
  }
}

// A runtime model as gf-simulate uses it: load, one displacement constraint, a solve, the field.
inline void consume_model(const std::string& path) {
  const std::shared_ptr<const GreensOperator> model = load_greens_operator(path);
  SimulatorOptions options;
  options.max_contact_iterations = 4;
  Simulator sim(model, options);
  std::int32_t v = -1;
  for (std::int32_t i = static_cast<std::int32_t>(model->num_vertices()) - 1; i >= 0 && v < 0; --i)
    if (!model->is_fixed(i) && model->has_column(i)) v = i;
  if (v < 0) return;
  sim.displace(v, Eigen::Vector3d(0, 0, -0.01));
  sim.solve();
  (void)sim.displacements();
  (void)sim.tractions();
  sim.release(v);
  Obstacle probe;
  probe.kind = Obstacle::Kind::sphere;
  probe.center = model->mesh().V.row(v).transpose() + Eigen::Vector3d(0, 0, 0.9 * sim.model_size() * 0.05);
  probe.radius = sim.model_size() * 0.05;
  sim.set_obstacle(probe);
  sim.solve();
  (void)sim.displacement(v);
}

// A hierarchy (gf-hier) as gf-simulate uses it: the finest level as above, then a constraint at
// every coarser level in turn.
inline void consume_hierarchy(const std::string& path) {
  consume_model(path);
  const std::shared_ptr<const GreensOperator> model = load_greens_operator(path);
  Simulator sim(model, SimulatorOptions{});
  for (int level = 0; level < model->top_level(); ++level) {
    sim.set_constraint_level(level);
    for (std::int32_t i = static_cast<std::int32_t>(model->num_vertices()) - 1; i >= 0; --i)
      if (!model->is_fixed(i) && model->has_column(i, level)) {
        sim.displace(i, Eigen::Vector3d(0.01, 0, -0.01));
        sim.solve();
        (void)sim.displacements();
        sim.release(i);
        break;
      }
  }
}

inline void consume_frames(const std::string& path) {
  const formats::FramesFile f = formats::read_frames_file(path);
  (void)formats::format_xdmf(f, "x.h5");
}

inline const char* const kKindNames[] = {"mesh", "greens", "wavelet", "sparse", "frames", "hier"};

inline H5Kind kind_from_name(const std::string& name) {
  for (int k = 0; k < 6; ++k)
    if (name == kKindNames[k]) return static_cast<H5Kind>(k);
  std::fprintf(stderr, "gf-fuzz: unknown file kind '%s' (mesh, greens, wavelet, sparse, frames, hier)\n", name.c_str());
  std::abort();
}

inline void consume(H5Kind kind, const std::string& path) {
  switch (kind) {
    case H5Kind::mesh:
      consume_mesh(path);
      break;
    case H5Kind::greens:
    case H5Kind::wavelet:
    case H5Kind::sparse:
      consume_model(path);
      break;
    case H5Kind::frames:
      consume_frames(path);
      break;
    case H5Kind::hier:
      consume_hierarchy(path);
      break;
  }
}

}  // namespace gf::fuzz
