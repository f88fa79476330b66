// The hierarchical-matrix solver against the dense LU in the same run (gf/bem/bem_hmatrix.h;
// issue 17): the system's compression (H-matrix entries / 9 n²), the H-LU factors' memory, the
// H-LU's time and the time per right-hand side, each as a ratio to the dense LU's, and the relative
// difference of 64 free columns' solutions. Icosphere, cap z < -0.7 fixed, ν = 0.3, eps 1e-4.
// At level 5 (10242 vertices) the dense LU is not run: its time is the level-4 LU's GFLOP/s
// applied to the larger system's flops (DenseLU::factor_flops), and the columns are not compared.
// Also: a batch of 768 right-hand sides solved on one OpenBLAS thread and on all of them.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>

#include "gf/bem/bem_assembly.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/bem/bem_hmatrix.h"
#include "gf/core/dense_lu.h"
#include "gf/mesh/shapes.h"

using namespace gf;

namespace {

double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double dense_lu_gflops = 0;  // measured at the largest level that runs the dense LU

void BM_HMatrixAgainstDenseLU(benchmark::State& state) {
  if (!hmatrix_available()) {
    state.SkipWithError("this build lacks hmat-oss");
    return;
  }
  const int level = static_cast<int>(state.range(0));
  const bool dense = level <= 4;
  const TriMesh mesh = make_icosphere(level);
  std::vector<std::uint8_t> fixed(static_cast<std::size_t>(mesh.num_vertices()));
  for (int j = 0; j < mesh.num_vertices(); ++j) fixed[static_cast<std::size_t>(j)] = mesh.V(j, 2) < -0.7;
  std::vector<std::int32_t> columns;
  for (int j = 0; j < mesh.num_vertices() && columns.size() < 64; j += 7)
    if (!fixed[static_cast<std::size_t>(j)]) columns.push_back(j);
  const Eigen::Index m = 3 * static_cast<Eigen::Index>(mesh.num_vertices());
  for (auto _ : state) {
    RbvpRequest request;
    request.r_column_nodes = columns;
    request.form_a = false;
    auto t0 = std::chrono::steady_clock::now();
    RbvpSystem rows = assemble_rbvp(mesh, fixed, 0.3, request);
    const double sweep = seconds(t0);
    const RbvpBlocks blocks(mesh, fixed, 0.3, std::move(rows.a_diagonal));
    t0 = std::chrono::steady_clock::now();
    const HMatrixLU h(mesh, blocks, HMatrixOptions{});
    const double h_total = seconds(t0);
    const HMatrixReport& r = h.report();
    Eigen::MatrixXd x_h = rows.r_columns;
    t0 = std::chrono::steady_clock::now();
    h.solve_in_place(x_h);
    const double h_solve = seconds(t0) / static_cast<double>(x_h.cols());

    double lu = 0, lu_solve = 0, difference = 0;
    if (dense) {
      RbvpRequest full;
      full.r_column_nodes = columns;
      RbvpSystem sys = assemble_rbvp(mesh, fixed, 0.3, full);
      t0 = std::chrono::steady_clock::now();
      const DenseLU dlu(std::move(sys.A));
      lu = seconds(t0);
      dense_lu_gflops = DenseLU::factor_flops(double(m)) * 1e-9 / lu;
      t0 = std::chrono::steady_clock::now();
      dlu.solve_in_place(sys.r_columns);
      lu_solve = seconds(t0) / static_cast<double>(sys.r_columns.cols());
      difference = (x_h - sys.r_columns).norm() / sys.r_columns.norm();
    } else if (dense_lu_gflops > 0) {
      lu = DenseLU::factor_flops(double(m)) * 1e-9 / dense_lu_gflops;
    }
    // A streamed batch (256 block columns, gf-precompute's default) solved with one OpenBLAS thread
    // and with every thread OpenBLAS has: the solves' share of the second core.
    const Eigen::MatrixXd batch = Eigen::MatrixXd::Random(m, 768);
    const int threads = blas_threads();
    double batch_one = 0, batch_all = 0;
    for (int pass = 0; pass < 2; ++pass) {
      set_blas_threads(pass == 0 ? 1 : threads);
      Eigen::MatrixXd y = batch;
      t0 = std::chrono::steady_clock::now();
      h.solve_in_place(y);
      (pass == 0 ? batch_one : batch_all) = seconds(t0);
    }
    set_blas_threads(threads);
    std::printf(
        "%d vertices: a batch of 768 right-hand sides solved in %.3g s on one OpenBLAS thread, %.3g s on %d (%.2fx)\n",
        mesh.num_vertices(), batch_one, batch_all, threads, batch_one / batch_all);
    state.counters["batch_speedup"] = batch_one / batch_all;
    const double dense_entries = static_cast<double>(r.dense_entries);
    std::printf(
        "%d vertices: rows sweep %.2f s; H-matrix entries %.2f s, H-LU %.2f s; stored %.3g%% of 9n^2 (factors "
        "%.3g%%, %.3g GB against %.3g GB dense); H-LU / dense LU time %.3g%s; solve per column %.3g ms (dense "
        "%.3g ms); solution difference %.3g\n",
        mesh.num_vertices(), sweep, r.entries_seconds, h_total - r.entries_seconds,
        100.0 * static_cast<double>(r.assembled_entries) / dense_entries,
        100.0 * static_cast<double>(r.factor_entries) / dense_entries, 8e-9 * static_cast<double>(r.factor_entries),
        8e-9 * dense_entries, lu > 0 ? (h_total - r.entries_seconds) / lu : 0.0,
        dense ? "" : " (dense predicted from the level-4 GFLOP/s)", 1e3 * h_solve, 1e3 * lu_solve, difference);
    state.counters["compression"] = static_cast<double>(r.assembled_entries) / dense_entries;
    state.counters["factor_memory_ratio"] = static_cast<double>(r.factor_entries) / dense_entries;
    state.counters["hlu_over_lu_time"] = lu > 0 ? (h_total - r.entries_seconds) / lu : 0.0;
    state.counters["solve_ms_per_column"] = 1e3 * h_solve;
    state.counters["difference"] = difference;
  }
}

}  // namespace

BENCHMARK(BM_HMatrixAgainstDenseLU)->Arg(3)->Arg(4)->Arg(5)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

BENCHMARK_MAIN();
