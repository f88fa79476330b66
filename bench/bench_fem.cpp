// FEM Green's function timings beside the BEM: the icosphere (cap z < -0.7 fixed,
// E = 1, ν = 0.3), all free columns and B, linear and quadratic tetrahedra (TetGen -q1.5, no
// volume bound, or the surface-matched bound of tests/support/calculix_support.h), against the BEM on the
// same surface; and one FEM direct-solve frame (FemReferenceSolver: factor + solve per call, the
// `gf-simulate --reference` baseline). Prints tets, nnz(L), times and the peak resident memory.
//
//   build/bin/bench_fem --benchmark_filter='Fem/4'      (2562 vertices)
//   GF_FEM_BENCH_BEM=1 build/bin/bench_fem              (also the BEM, 23 s at 2562 vertices)
//   GF_FEM_BLOCK_COLUMNS=K                              (right-hand sides per CHOLMOD solve; default 32)
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "gf/bem/bem_greens_functions.h"
#include "gf/fem/fem_greens_functions.h"
#include "gf/fem/fem_reference_solver.h"
#include "gf/mesh/shapes.h"

using namespace gf;

namespace {

std::vector<std::uint8_t> clamped_cap(const TriMesh& mesh) {
  std::vector<std::uint8_t> fixed(static_cast<std::size_t>(mesh.num_vertices()));
  for (int j = 0; j < mesh.num_vertices(); ++j) fixed[static_cast<std::size_t>(j)] = mesh.V(j, 2) < -0.7;
  return fixed;
}

double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double peak_rss_gb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) * 1024 / 1e9;
}

// Mean surface edge length h; the regular tetrahedron of edge h (the bound that refines the
// interior together with the surface).
double matched_volume(const TriMesh& m) {
  double sum = 0;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) sum += (m.V.row(m.F(f, k)) - m.V.row(m.F(f, (k + 1) % 3))).norm();
  const double h = sum / (3.0 * m.num_faces());
  return h * h * h / (6.0 * std::sqrt(2.0));
}

// Args: icosphere level, tetrahedron order, volume bound (0: none, 1: surface-matched).
void BM_FemGreensFunctions(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0));
  const TriMesh mesh = make_icosphere(level);
  const std::vector<std::uint8_t> fixed = clamped_cap(mesh);
  FemGreensOptions opt;
  opt.tets.order = static_cast<int>(state.range(1));
  opt.tets.max_volume = state.range(2) ? matched_volume(mesh) : 0.0;
  if (const char* b = std::getenv("GF_FEM_BLOCK_COLUMNS"); b && *b) opt.block_columns = std::atoi(b);
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const FemGreensFunctions g = compute_fem_greens_functions(mesh, fixed, Material{1.0, 0.3}, {}, opt);
    const double total = seconds(t0);
    benchmark::DoNotOptimize(g.gfs.xi.data());
    const FemStatistics& s = g.stats;
    state.counters["vertices"] = mesh.num_vertices();
    state.counters["tets"] = s.tets;
    state.counters["nnz_L"] = static_cast<double>(s.factor_nonzeros);
    state.counters["total_s"] = total;
    std::printf(
        "FEM order %d, %d vertices (%zu columns), volume bound %.3g: %d tets, %d nodes, %lld dofs; "
        "TetGen %.2f s, assembly %.2f s, CHOLMOD factor %.2f s (nnz(L) %.3g, %.3g GFlop, %s, peak %.2f GB), "
        "solve %.2f s; total %.2f s; peak RSS %.2f GB\n",
        s.order, mesh.num_vertices(), g.gfs.xi.cols() + 3, opt.tets.max_volume.value_or(0), s.tets, s.nodes,
        static_cast<long long>(s.dofs), s.mesh_seconds, g.gfs.timings.assembly_seconds - s.mesh_seconds,
        g.gfs.timings.factor_seconds, static_cast<double>(s.factor_nonzeros), s.factor_flops * 1e-9, s.ordering.c_str(),
        static_cast<double>(s.factor_peak_bytes) / 1e9, g.gfs.timings.solve_seconds, total, peak_rss_gb());
  }
}

void BM_BemGreensFunctions(benchmark::State& state) {
  const char* on = std::getenv("GF_FEM_BENCH_BEM");
  if (!on || !*on || std::string(on) == "0") {
    state.SkipWithError("set GF_FEM_BENCH_BEM=1 to run the BEM beside the FEM");
    return;
  }
  const TriMesh mesh = make_icosphere(static_cast<int>(state.range(0)));
  const std::vector<std::uint8_t> fixed = clamped_cap(mesh);
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const GreensFunctions g = compute_greens_functions(mesh, fixed, Material{1.0, 0.3});
    benchmark::DoNotOptimize(g.xi.data());
    std::printf("BEM %d vertices: assembly %.2f s, LU %.2f s, solve %.2f s; total %.2f s; peak RSS %.2f GB\n",
                mesh.num_vertices(), g.timings.assembly_seconds, g.timings.factor_seconds, g.timings.solve_seconds,
                seconds(t0), peak_rss_gb());
  }
}

// One direct-solve frame: a traction patch on top, the cap clamped, gravity.
void BM_FemReferenceFrame(benchmark::State& state) {
  const TriMesh mesh = make_icosphere(static_cast<int>(state.range(0)));
  const std::vector<std::uint8_t> fixed = clamped_cap(mesh);
  MaterialLayout layout;
  TetMeshOptions tets;
  tets.order = static_cast<int>(state.range(1));
  tets.max_volume = 0;  // surface kept, no interior bound (the frames timed before the automatic bound)
  const FemReferenceSolver solver(mesh, tets, layout, "icosphere");
  BoundaryConditions bc = BoundaryConditions::traction_free(mesh.num_vertices());
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    if (fixed[static_cast<std::size_t>(i)]) bc.type[static_cast<std::size_t>(i)] = NodeCondition::displacement;
    if (mesh.V(i, 2) > 0.9) {
      bc.type[static_cast<std::size_t>(i)] = NodeCondition::normal_displacement;
      bc.normal.row(i) << 0, 0, 1;
      bc.normal_value[i] = -0.01;
    }
  }
  bc.body_force << 0, 0, -0.1;
  for (auto _ : state) {
    const BoundarySolution s = solver.solve(bc);
    benchmark::DoNotOptimize(s.displacement.data());
    const FemSolveStatistics& st = solver.last_statistics();
    state.counters["factor_s"] = st.factor_seconds;
    std::printf("FEM frame, order %d, %d vertices, %d tets: set-up %.3f s, factor %.3f s, solve %.3f s (nnz(L) %lld)\n",
                tets.order, mesh.num_vertices(), solver.mesh().num_tets(), st.assemble_seconds, st.factor_seconds,
                st.solve_seconds, static_cast<long long>(st.factor_nonzeros));
  }
}

}  // namespace

BENCHMARK(BM_FemGreensFunctions)
    ->Args({3, 1, 0})
    ->Args({3, 2, 0})
    ->Args({4, 1, 0})
    ->Args({4, 1, 1})
    ->Args({4, 2, 0})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->Name("Fem");
BENCHMARK(BM_BemGreensFunctions)->Arg(3)->Arg(4)->Iterations(1)->Unit(benchmark::kSecond)->Name("Bem");
BENCHMARK(BM_FemReferenceFrame)
    ->Args({4, 1})
    ->Args({4, 2})
    ->Iterations(3)
    ->Unit(benchmark::kMillisecond)
    ->Name("FemFrame");

BENCHMARK_MAIN();
