// What the C API's tests share: RAII holders of the handles and a probe that moves in and out of
// the model's top along the outward normal there (so that the contact set grows, shrinks and
// empties).
#pragma once
#include <cmath>
#include <cstddef>
#include <vector>

#include "gf/gf.h"

namespace gf::test {

struct ModelHandle {
  gf_model* p = nullptr;
  ~ModelHandle() { gf_model_release(p); }
};
struct SimulatorHandle {
  gf_simulator* p = nullptr;
  ~SimulatorHandle() { gf_simulator_destroy(p); }
};

// The top vertex (largest z) of the model: its rest position and outward normal.
struct ProbePath {
  double top[3] = {0, 0, 0}, normal[3] = {0, 0, 1};
  double radius = 0.25;
  // Tip at tick t: the sphere's surface goes from `out` above the top to `in` below it and back,
  // every `period` ticks.
  double out = 0.02, in = 0.06;
  int period = 400;
  void tip(long t, double* x) const {
    const double phase = 2 * M_PI * static_cast<double>(t % period) / period;
    const double depth = -out + (in + out) * 0.5 * (1 - std::cos(phase));  // -out .. in
    for (int a = 0; a < 3; ++a) x[a] = top[a] + normal[a] * (radius - depth);
  }
};

inline ProbePath probe_path(const gf_model* model) {
  const std::size_t n = gf_model_num_vertices(model);
  std::vector<double> V(3 * n), N(3 * n);
  gf_model_rest_positions(model, V.data(), n);
  gf_model_vertex_normals(model, N.data(), n);
  std::size_t best = 0;
  for (std::size_t v = 1; v < n; ++v)
    if (V[3 * v + 2] > V[3 * best + 2]) best = v;
  ProbePath p;
  for (int a = 0; a < 3; ++a) {
    p.top[a] = V[3 * best + a];
    p.normal[a] = N[3 * best + a];
  }
  return p;
}

}  // namespace gf::test
