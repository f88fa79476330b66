// BEM Green's function timings (issue goals on 2 cores: <= 3 s at 642 vertices, <= 60 s at 2562
// for all free columns): assembly, LU, solve, and the LU's GFLOP/s against dgetrf (DenseLU) on a
// random matrix of the same size in the same run. Icosphere, cap z < -0.7 fixed, E = 1, ν = 0.3.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <random>

#include "gf/bem/bem_assembly.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/dense_lu.h"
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

// One full run per size (these are seconds-long operations: one iteration is the measurement).
void BM_GreensFunctions(benchmark::State& state) {
  const int level = static_cast<int>(state.range(0));
  const TriMesh mesh = make_icosphere(level);
  const std::vector<std::uint8_t> fixed = clamped_cap(mesh);
  const Eigen::Index m = 3 * static_cast<Eigen::Index>(mesh.num_vertices());
  for (auto _ : state) {
    RbvpRequest request;
    for (int j = 0; j < mesh.num_vertices(); ++j)
      if (!fixed[static_cast<std::size_t>(j)]) request.r_column_nodes.push_back(j);
    auto t0 = std::chrono::steady_clock::now();
    RbvpSystem sys = assemble_rbvp(mesh, fixed, 0.3, request);
    const double assembly = seconds(t0);

    t0 = std::chrono::steady_clock::now();
    DenseLU lu(std::move(sys.A));
    const double factor = seconds(t0);

    t0 = std::chrono::steady_clock::now();
    lu.solve_in_place(sys.r_columns);
    const double solve = seconds(t0);
    benchmark::DoNotOptimize(sys.r_columns.data());

    // The same dgetrf on a random matrix of the same size, in the same run.
    std::mt19937 rng(1);
    std::normal_distribution<double> normal;
    Eigen::MatrixXd random = Eigen::MatrixXd::NullaryExpr(m, m, [&] { return normal(rng); });
    t0 = std::chrono::steady_clock::now();
    DenseLU lu_random(std::move(random));
    const double factor_random = seconds(t0);

    const double gflop = DenseLU::factor_flops(double(m)) * 1e-9;
    const double solve_gflop = DenseLU::solve_flops(double(m), double(sys.r_columns.cols())) * 1e-9;
    std::printf(
        "%d vertices (%lld unknowns, %lld free columns): assembly %.2f s, LU %.2f s (%.1f GFLOP/s; "
        "random matrix %.2f s, %.1f GFLOP/s), solve %.2f s (%.1f GFLOP/s), total %.2f s\n",
        mesh.num_vertices(), static_cast<long long>(m), static_cast<long long>(sys.r_columns.cols()), assembly, factor,
        gflop / factor, factor_random, gflop / factor_random, solve, solve_gflop / solve, assembly + factor + solve);
    state.counters["assembly_s"] = assembly;
    state.counters["lu_s"] = factor;
    state.counters["solve_s"] = solve;
    state.counters["total_s"] = assembly + factor + solve;
    state.counters["lu_gflops"] = gflop / factor;
    state.counters["random_lu_gflops"] = gflop / factor_random;
    state.counters["solve_gflops"] = solve_gflop / solve;
  }
}

}  // namespace

BENCHMARK(BM_GreensFunctions)->Arg(3)->Arg(4)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

BENCHMARK_MAIN();
