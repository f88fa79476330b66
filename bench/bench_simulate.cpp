// The simulator's per-frame costs (paper Table II and Fig. 17).
//
// Models: the files in GF_BENCH_MODELS (comma-separated gf-greens / gf-wavelet-greens /
// gf-sparse-greens paths, e.g. a dense Rabbit 4 and its sparse file), else a sphere of 642 vertices
// (icosahedron L3, support lowest 15%) computed here, dense and sparse at ε = 0.05.
//
// simulate/<model>/point_force      point contact, force only: one solve with a moving probe
// simulate/<model>/point_full       the same plus every vertex's displacement
// simulate/<model>/patch100_full    100 held vertices moved each frame: solve + every displacement
// simulate/<model>/capacitance100   one vertex removed or added at s = 100 (m = 300)
// simulate/<model>/capacitance100n  the same with normal-only constraints (m = 100)
// simulate/<model>/capacitance100_frame8  4 vertices out and 4 in by one set() (a frame of contact
//                                   changes: one downdating and one bordering); per change
// simulate/<model>/factor100        the capacitance matrix of 100 vertices (m = 300) from scratch:
//                                   its GF blocks, LU and inverse
// simulate/<model>/factor100_realtime  the same after reserve_capacity (the C API's mode)
// simulate/<model>/column_sum       one GF column summed (dense: 3n rows; sparse: its kept blocks)
//
// After the benchmarks, a summary per model from gf::measure_runtime with the ratios the targets
// are stated in: fast summation speedup per column against the dense model's (baseline in the
// same run) beside the compression factor, and the CMA frame against a direct solve (when
// GF_BENCH_REFERENCE=1, or the model has at most 1000 vertices), and the capacitance figures
// beside the bounds measured in the same run (bench/hardware_bounds.h): one change (a join or a
// leave) by its streaming of C^-1 or its flops at the matrix product's rate, whichever is larger;
// a factorisation by dgetrf's rate; and the held patch beside the time to read its 100 columns
// once at the read bandwidth measured then for a working set of their size.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/core.h>

#include "bench_models.h"
#include "formats/greens_file.h"
#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/models/compressed_models.h"
#include "gf/precompute/reference_solvers.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"
#include "gf/studies/runtime_figures.h"
#include "hardware_bounds.h"

namespace {

struct BenchModel {
  std::string name;
  std::shared_ptr<const gf::GreensOperator> op;
};

std::vector<BenchModel> load_models() {
  std::vector<BenchModel> out;
  if (const char* env = std::getenv("GF_BENCH_MODELS"); env && *env) {
    std::stringstream ss(env);
    for (std::string path; std::getline(ss, path, ',');) {
      if (path.empty()) continue;
      std::fprintf(stderr, "loading %s\n", path.c_str());
      std::string name = path.substr(path.find_last_of('/') + 1);
      out.push_back({name, gf::load_greens_operator(path)});
    }
    return out;
  }
  auto dense = std::make_shared<gf::formats::GreensFile>(gf::bench::sphere642(0.15));
  const gf::formats::WaveletGreensFile w =
      gf::wavelet_transform_model(*dense, {.scheme = gf::WaveletScheme::lifted_linear});
  out.push_back({"sphere642.dense", std::make_shared<gf::DenseGreensOperator>(dense)});
  out.push_back({"sphere642.sparse0.05",
                 std::make_shared<gf::WaveletGreensOperator>(gf::threshold_wavelet_model(w, {.epsilon = 0.05}))});
  return out;
}

std::vector<BenchModel>& models() {
  static std::vector<BenchModel> m = load_models();
  return m;
}

using gf::bench::patch;
using gf::bench::top_vertex;

void point(benchmark::State& state, const BenchModel& m, bool full) {
  gf::Simulator sim(m.op);
  const std::int32_t top = top_vertex(*m.op);
  const Eigen::Vector3d X = m.op->mesh().V.row(top).transpose(), n = sim.vertex_normals().row(top).transpose(),
                        t = n.unitOrthogonal();
  gf::Obstacle probe;
  probe.kind = gf::Obstacle::Kind::point;
  int i = 0;
  for (auto _ : state) {
    probe.center = X - 0.01 * sim.model_size() * n + 1e-5 * sim.model_size() * static_cast<double>(++i % 7) * t;
    sim.set_obstacle(probe);
    benchmark::DoNotOptimize(sim.solve().force);
    if (full) benchmark::DoNotOptimize(sim.displacements().data());
  }
  state.counters["vertices"] = static_cast<double>(m.op->num_vertices());
}

void patch_full(benchmark::State& state, const BenchModel& m) {
  gf::Simulator sim(m.op);
  const std::int32_t top = top_vertex(*m.op);
  const std::vector<std::int32_t> p = patch(*m.op, top, 100);
  const Eigen::Vector3d n = sim.vertex_normals().row(top).transpose();
  int i = 0;
  for (auto _ : state) {
    const double depth = 0.005 * sim.model_size() * (1.0 + 0.01 * (++i % 5));
    for (std::int32_t v : p) sim.displace(v, -depth * n);
    benchmark::DoNotOptimize(sim.solve().force);
    benchmark::DoNotOptimize(sim.displacements().data());
  }
  state.counters["s"] = static_cast<double>(p.size());
}

void capacitance(benchmark::State& state, const BenchModel& m, bool normal_only) {
  gf::CapacitanceOptions opt;
  opt.cache_bytes = 0;
  opt.refactor_after = 1 << 30;
  gf::CapacitanceMatrix cap(*m.op, opt);
  std::vector<gf::Constraint> set;
  for (std::int32_t v : patch(*m.op, top_vertex(*m.op), 100))
    set.push_back(gf::Constraint{v, normal_only, Eigen::Vector3d(0, 0, 1)});
  cap.refactor(set);
  std::size_t i = 0;
  bool removed = false;
  for (auto _ : state) {
    const gf::Constraint& c = set[i % set.size()];
    if (!removed)
      cap.remove(c.vertex);
    else {
      cap.add(c);
      ++i;
    }
    removed = !removed;
  }
  state.counters["m"] = static_cast<double>(cap.scalar_size());
}

void capacitance_frame(benchmark::State& state, const BenchModel& m, std::size_t changes) {
  gf::CapacitanceOptions opt;
  opt.cache_bytes = 0;
  opt.refactor_after = 1 << 30;
  gf::CapacitanceMatrix cap(*m.op, opt);
  const std::vector<std::int32_t> vertices = patch(*m.op, top_vertex(*m.op), 100 + changes / 2);
  std::vector<gf::Constraint> set;
  for (std::int32_t v : vertices) set.push_back(gf::Constraint{v});
  std::vector<gf::Constraint> out(set.end() - static_cast<std::ptrdiff_t>(changes / 2), set.end());
  set.resize(set.size() - changes / 2);
  cap.refactor(set);
  for (auto _ : state) {
    // The first changes/2 of the set leave, the ones out come back in.
    std::vector<gf::Constraint> next(set.begin() + static_cast<std::ptrdiff_t>(changes / 2), set.end());
    next.insert(next.end(), out.begin(), out.end());
    out.assign(set.begin(), set.begin() + static_cast<std::ptrdiff_t>(changes / 2));
    cap.set(next);
    set = cap.constraints();
  }
  state.counters["m"] = static_cast<double>(cap.scalar_size());
  state.counters["us_per_change"] = benchmark::Counter(
      static_cast<double>(changes), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

void factorisation(benchmark::State& state, const BenchModel& m, bool real_time) {
  gf::CapacitanceOptions opt;
  opt.cache_bytes = 0;
  gf::CapacitanceMatrix cap(*m.op, opt);
  if (real_time) cap.reserve_capacity(100, 300);
  std::vector<gf::Constraint> set;
  for (std::int32_t v : patch(*m.op, top_vertex(*m.op), 100)) set.push_back(gf::Constraint{v});
  for (auto _ : state) cap.refactor(set);
  state.counters["m"] = static_cast<double>(cap.scalar_size());
}

void column_sum(benchmark::State& state, const BenchModel& m) {
  auto acc = m.op->accumulator();
  std::vector<std::int32_t> cols = patch(*m.op, top_vertex(*m.op), 64);
  Eigen::MatrixXd out(m.op->num_vertices(), 3);
  for (auto _ : state) {
    for (std::int32_t v : cols) acc->add(v, Eigen::Vector3d(1, -0.5, 0.25));
    acc->all(out);  // dense accumulators sum here
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["columns"] = static_cast<double>(cols.size());
  state.counters["blocks_per_column"] = m.op->blocks_per_column();
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  for (const BenchModel& m : models()) {
    const std::string p = "simulate/" + m.name + "/";
    benchmark::RegisterBenchmark((p + "point_force").c_str(), [&m](benchmark::State& s) {
      point(s, m, false);
    })->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((p + "point_full").c_str(), [&m](benchmark::State& s) {
      point(s, m, true);
    })->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((p + "patch100_full").c_str(), [&m](benchmark::State& s) {
      patch_full(s, m);
    })->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((p + "capacitance100").c_str(), [&m](benchmark::State& s) {
      capacitance(s, m, false);
    })->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((p + "capacitance100n").c_str(), [&m](benchmark::State& s) {
      capacitance(s, m, true);
    })->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((p + "capacitance100_frame8").c_str(), [&m](benchmark::State& s) {
      capacitance_frame(s, m, 8);
    })->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((p + "factor100").c_str(), [&m](benchmark::State& s) {
      factorisation(s, m, false);
    })->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((p + "factor100_realtime").c_str(), [&m](benchmark::State& s) {
      factorisation(s, m, true);
    })->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((p + "column_sum64").c_str(), [&m](benchmark::State& s) {
      column_sum(s, m);
    })->Unit(benchmark::kMicrosecond);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();

  // Ratios against baselines measured in this run.
  const bool want_reference =
      std::getenv("GF_BENCH_REFERENCE") && std::string(std::getenv("GF_BENCH_REFERENCE")) == "1";
  std::vector<gf::RuntimeFigures> figs;
  for (const BenchModel& m : models()) {
    std::shared_ptr<const gf::ReferenceSolver> ref;
    gf::RuntimeOptions opt;
    if ((want_reference || m.op->num_vertices() <= 1000) && m.op->kind() == "dense") {
      ref = gf::make_reference_solver(*m.op);
      opt.reference = true;
    }
    figs.push_back(gf::measure_runtime(m.op, opt, ref));
  }
  std::printf("\n%-28s %7s %9s %9s %9s %9s %10s %10s %10s %11s\n", "model", "n", "point_us", "ptfull_us", "s100_us",
              "cap100_us", "cap100n_us", "column_us", "blocks/col", "ref/CMA");
  const gf::RuntimeFigures* dense = nullptr;
  for (const auto& f : figs)
    if (f.kind == "dense") dense = &f;
  for (std::size_t i = 0; i < figs.size(); ++i) {
    const auto& f = figs[i];
    std::printf("%-28s %7lld %9.3g %9.3g %9.3g %9.3g %10.3g %10.3g %10.4g %11s\n", models()[i].name.c_str(),
                static_cast<long long>(f.vertices), f.point_force_us, f.point_full_us, f.patch_full_us,
                f.capacitance_update_us, f.capacitance_update_normal_us, f.column_sum_us, f.blocks_per_column,
                f.reference_frame_us > 0 ? fmt::format("{:.3g}", f.reference_frame_us / f.point_full_us).c_str() : "-");
  }
  // The capacitance figures beside their bounds, measured now.
  const gf::bench::Bounds b300 = gf::bench::measure_bounds(300), b100 = gf::bench::measure_bounds(100);
  gf::bench::print_bounds(b300);
  gf::bench::print_bounds(b100);
  // One change (the mean of a join and a leave, k = 3 or 1 rows): a join streams C^-1 once for its
  // two products and once for its update (6 m^2 k flops), a leave once for its update (2 m^2 k);
  // the bound is the larger of the streaming time and the flops at the matrix product's rate.
  auto change_bound = [](const gf::bench::Bounds& b, double k) {
    const double m = static_cast<double>(b.m);
    const double stream = (b.read_us + 2 * b.update_us) / 2, flops = 4.0 * m * m * k / (b.gemm * 1e3);
    return std::max(stream, flops);
  };
  const double change300 = change_bound(b300, 3), change100 = change_bound(b100, 1);
  const double factor300 = gf::CapacitanceMatrix::factor_flops(300) / (b300.getrf * 1e3);
  for (std::size_t i = 0; i < figs.size(); ++i) {
    const auto& f = figs[i];
    std::printf(
        "%-28s one change at m = 300: %.3g us, bound %.3g us (%.0f%% of the bound's speed); at m = 100: %.3g us, bound "
        "%.3g us (%.0f%%); factorisation at m = 300: %.3g us, LU plus inverse at dgetrf's rate %.3g us (%.0f%%)\n",
        models()[i].name.c_str(), f.capacitance_update_us, change300, 100 * change300 / f.capacitance_update_us,
        f.capacitance_update_normal_us, change100, 100 * change100 / f.capacitance_update_normal_us,
        f.capacitance_factor_us, factor300, 100 * factor300 / f.capacitance_factor_us);
  }
  // The held patch beside the time to read its columns once at the read bandwidth measured now
  // for a working set of their size (they stay in the cache that holds them from frame to frame):
  // the summation's bound (docs/algorithms.md §8), with the model's mean bytes per column (storage
  // over columns) standing for the patch's; the inverse transform and the solve come on top.
  for (std::size_t i = 0; i < figs.size(); ++i) {
    const gf::GreensOperator& op = *models()[i].op;
    std::int64_t columns = 0;
    for (std::int32_t v = 0; v < op.num_vertices(); ++v) columns += op.has_column(v) ? 1 : 0;
    const double column_bytes =
        static_cast<double>(op.storage_bytes()) / static_cast<double>(std::max<std::int64_t>(columns, 1));
    const double gbs = gf::bench::read_gbs(100 * column_bytes), read_us = 100 * column_bytes / (gbs * 1e3);
    std::printf(
        "%-28s patch of 100: %.3g us; reading its columns once (%.3g kB each, mean; %.3g MB in all) at the %.3g GB/s "
        "measured for that working set: %.3g us (%.0f%% of the frame)\n",
        models()[i].name.c_str(), figs[i].patch_full_us, column_bytes / 1e3, 100 * column_bytes / 1e6, gbs, read_us,
        100 * read_us / figs[i].patch_full_us);
  }
  if (dense)
    for (const auto& f : figs)
      if (f.kind != "dense" && f.vertices == dense->vertices) {
        const double compression = static_cast<double>(f.vertices) / f.blocks_per_column;
        const double speedup = dense->column_sum_us / f.column_sum_us;
        std::printf(
            "fast summation %s: %.3g x faster per column than dense, compression %.3g x: ratio %.2f (target >= 0.7)\n",
            f.kind.c_str(), speedup, compression, speedup / compression);
      }
  return 0;
}
