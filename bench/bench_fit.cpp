// Fitting the shared scans onto subdivision connectivity (gf-subdivide --fit): the paper's Dragon 3
// (155 base vertices, L = 3, 9920 vertices) and Rabbit 4 (12 base vertices, L = 4, 2562 vertices).
// Each benchmark prints the FitReport of its fit once. Scans that are absent are skipped.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <string>

#include <fmt/core.h>

#include "gf/core/log.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/fit_subdivision.h"
#include "gf/mesh/mesh_io.h"

namespace {

struct Case {
  const char* file;
  std::int64_t base_vertices;
  int levels;
};

const gf::TriMesh& scan(const std::string& path) {
  static std::map<std::string, gf::TriMesh> loaded;  // read once: reading is not what is measured
  auto it = loaded.find(path);
  if (it == loaded.end()) it = loaded.emplace(path, gf::make_closed_manifold(gf::read_polygon_soup(path), path)).first;
  return it->second;
}

void print_report(const gf::FitReport& r, const gf::FitResult& fit) {
  fmt::print(stderr,
             "{}: scan {} vertices, base {} vertices, L {} -> {} vertices, {} faces, genus {}\n"
             "  fitted vertex -> scan: max {:.3e}, mean {:.3e}; scan vertex -> fit: max {:.3e}, mean {:.3e} "
             "(of the bbox diagonal {:.4g})\n"
             "  min angle {:.2f} deg, worst radius ratio {:.3f}, flipped {}, held back {}\n",
             r.scan_name, r.scan_vertices, r.base_vertices, fit.mesh.levels, fit.mesh.num_vertices(),
             fit.mesh.faces.back().rows(), fit.topology.total_genus(), r.max_vertex_distance, r.mean_vertex_distance,
             r.max_scan_distance, r.mean_scan_distance, r.bbox_diagonal, r.min_angle_degrees, r.worst_radius_ratio,
             r.flipped_triangles, r.vertices_held_back);
}

void fit(benchmark::State& state, const std::string& path, Case c) {
  const gf::TriMesh& mesh = scan(path);
  gf::FitOptions options;
  options.base_vertices = c.base_vertices;
  options.levels = c.levels;
  gf::FitResult result;
  for (auto _ : state) {
    result = gf::fit_subdivision_mesh(mesh, c.file, options);
    benchmark::DoNotOptimize(result.mesh.V.data());
  }
  const gf::FitReport& r = result.report;
  state.counters["vertices"] = static_cast<double>(result.mesh.num_vertices());
  state.counters["scan_max"] = r.max_scan_distance;
  state.counters["scan_mean"] = r.mean_scan_distance;
  state.counters["held_back"] = static_cast<double>(r.vertices_held_back);
  static std::map<std::string, bool> printed;
  const std::string key = fmt::format("{}/{}/{}", c.file, c.base_vertices, c.levels);
  if (!printed[key]) {
    printed[key] = true;
    print_report(r, result);
  }
}

}  // namespace

int main(int argc, char** argv) {
  gf::set_verbosity(gf::Verbosity::quiet);
  benchmark::Initialize(&argc, argv);
  const Case cases[] = {{"dragon_100k.obj", 155, 3}, {"bunny_closed.obj", 12, 4}, {"bunny_closed.obj", 200, 3}};
  for (const Case& c : cases) {
    const std::string path = std::string(GF_SHARED_MODELS) + "/" + c.file;
    if (!std::filesystem::exists(path)) {
      fmt::print(stderr, "bench_fit: {} is absent: skipped\n", path);
      continue;
    }
    benchmark::RegisterBenchmark(fmt::format("fit/{}/base:{}/L:{}", c.file, c.base_vertices, c.levels).c_str(),
                                 [path, c](benchmark::State& state) { fit(state, path, c); })
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
}
