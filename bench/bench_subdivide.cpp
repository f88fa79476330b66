// Loop subdivision throughput: the icosahedron to 81920 and 327680 faces, the torus and, when
// ../shared/models is present, the bunny scan (69630 faces) one level up (278520 faces).
// The baseline in the same run is CGAL's Loop_subdivision on the same input (a ratio, not a time).
#include <benchmark/benchmark.h>

#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/subdivision_method_3.h>

#include <filesystem>

#include "gf/core/log.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/shapes.h"

namespace {
using K = CGAL::Simple_cartesian<double>;
using SM = CGAL::Surface_mesh<K::Point_3>;

SM to_surface_mesh(const gf::TriMesh& m) {
  SM sm;
  std::vector<SM::Vertex_index> vi;
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    vi.push_back(sm.add_vertex(K::Point_3(m.V(i, 0), m.V(i, 1), m.V(i, 2))));
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) sm.add_face(vi[m.F(f, 0)], vi[m.F(f, 1)], vi[m.F(f, 2)]);
  return sm;
}

const gf::TriMesh& bunny() {
  static gf::TriMesh m = [] {
    const std::string p = std::string(GF_SHARED_MODELS) + "/bunny_closed.obj";
    if (!std::filesystem::exists(p)) return gf::TriMesh{};
    gf::set_verbosity(gf::Verbosity::quiet);
    return gf::make_closed_manifold(gf::read_polygon_soup(p), p);
  }();
  return m;
}

void gf_loop(benchmark::State& state, const gf::TriMesh& base, int levels) {
  if (base.num_faces() == 0) {
    state.SkipWithError("scan not present (../shared/models)");
    return;
  }
  std::int64_t faces = 0;
  for (auto _ : state) {
    gf::MultiresMesh mm = gf::loop_subdivide(base, levels);
    faces = mm.faces.back().rows();
    benchmark::DoNotOptimize(mm.V.data());
  }
  state.counters["faces"] = static_cast<double>(faces);
  state.counters["faces/s"] =
      benchmark::Counter(static_cast<double>(faces), benchmark::Counter::kIsIterationInvariantRate);
}

void cgal_loop(benchmark::State& state, const gf::TriMesh& base, int levels) {
  if (base.num_faces() == 0) {
    state.SkipWithError("scan not present (../shared/models)");
    return;
  }
  const SM sm0 = to_surface_mesh(base);
  std::size_t faces = 0;
  for (auto _ : state) {
    state.PauseTiming();
    SM sm = sm0;
    state.ResumeTiming();
    CGAL::Subdivision_method_3::Loop_subdivision(sm, CGAL::parameters::number_of_iterations(levels));
    faces = sm.number_of_faces();
    benchmark::DoNotOptimize(sm);
  }
  state.counters["faces"] = static_cast<double>(faces);
  state.counters["faces/s"] =
      benchmark::Counter(static_cast<double>(faces), benchmark::Counter::kIsIterationInvariantRate);
}

const gf::TriMesh ico = gf::make_icosahedron();
const gf::TriMesh torus = gf::make_torus(2, 0.7, 64, 32);
}  // namespace

BENCHMARK_CAPTURE(gf_loop, icosahedron_L7_327680_faces, ico, 7)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(cgal_loop, icosahedron_L7_327680_faces, ico, 7)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(gf_loop, icosahedron_L6_81920_faces, ico, 6)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(cgal_loop, icosahedron_L6_81920_faces, ico, 6)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(gf_loop, torus_L3_262144_faces, torus, 3)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(cgal_loop, torus_L3_262144_faces, torus, 3)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(gf_loop, bunny_scan_L1_278520_faces, bunny(), 1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(cgal_loop, bunny_scan_L1_278520_faces, bunny(), 1)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
