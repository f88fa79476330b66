// Wavelet transform and selective reconstruction throughput (docs/algorithms.md §6, §9).
//
// transform/<scheme>/<dir>/n: one forward or inverse transform of one block vector (a GF column's
//   3 components, 3n doubles) on the whole icosahedron mesh, L = 3, 4, 5 (642, 2562, 10242
//   vertices). Baseline in the same run: copy/n, a plain copy of the same 3n doubles (the least
//   any pass over the data costs).
// selective/<scheme>/<mode>/L: one 3x3 block of W^-1 x at one vertex, icosahedron L = 2, 3, 4
//   (the paper's 2, 3 and 4 levels: 8, 20 and 36 µs per block, Java on a 450 MHz Pentium III).
//   cold: a random vertex with the memo forgotten first (no reuse: the worst case); sweep: every
//   vertex of one column in random order sharing the memo (time per block). Baselines:
//   full_inverse/<scheme>/L (the full inverse of the 3x3 block column, per block) and block_copy/L
//   (reading one 3x3 block of a dense matrix, random vertex).
#include <benchmark/benchmark.h>

#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/wavelets/selective_reconstruction.h"

namespace {

const gf::WaveletScheme schemes[] = {gf::WaveletScheme::linear, gf::WaveletScheme::lifted_linear,
                                     gf::WaveletScheme::butterfly, gf::WaveletScheme::lifted_butterfly};

const gf::MultiresMesh& icosahedron(int L) {
  static std::vector<gf::MultiresMesh> cache(8);
  if (cache[L].levels != L || cache[L].V.rows() == 0) cache[L] = gf::loop_subdivide(gf::make_icosahedron(), L);
  return cache[L];
}

std::vector<std::int32_t> everything(const gf::MultiresMesh& mm) {
  std::vector<std::int32_t> d(static_cast<std::size_t>(mm.num_vertices()));
  std::iota(d.begin(), d.end(), 0);
  return d;
}

Eigen::MatrixXd random_matrix(Eigen::Index rows, Eigen::Index cols) {
  std::mt19937 rng(1);
  std::normal_distribution<double> g;
  Eigen::MatrixXd X(rows, cols);
  for (Eigen::Index c = 0; c < cols; ++c)
    for (Eigen::Index r = 0; r < rows; ++r) X(r, c) = g(rng);
  return X;
}

void transform(benchmark::State& state, gf::WaveletScheme s, bool forward, int L) {
  const gf::MultiresMesh& mm = icosahedron(L);
  const gf::SurfaceWaveletTransform W(mm, everything(mm), s);
  Eigen::VectorXd x = random_matrix(W.rows(), 1);
  for (auto _ : state) {
    if (forward)
      W.forward(x);
    else
      W.inverse(x);
    benchmark::DoNotOptimize(x.data());
    benchmark::ClobberMemory();
  }
  state.counters["n"] = static_cast<double>(W.size());
  state.counters["C_FWT"] = W.c_fwt();
  state.counters["flop/s"] = benchmark::Counter(3 * W.flops(), benchmark::Counter::kIsIterationInvariantRate);
}

void copy(benchmark::State& state, int L) {
  const gf::MultiresMesh& mm = icosahedron(L);
  const Eigen::VectorXd x = random_matrix(3 * mm.num_vertices(), 1);
  Eigen::VectorXd y(x.size());
  for (auto _ : state) {
    y = x;
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  state.counters["n"] = static_cast<double>(mm.num_vertices());
}

void selective(benchmark::State& state, gf::WaveletScheme s, bool cold, int L) {
  const gf::MultiresMesh& mm = icosahedron(L);
  const gf::SurfaceWaveletTransform W(mm, everything(mm), s);
  const Eigen::MatrixXd X = random_matrix(W.rows(), 3);
  gf::SelectiveReconstruction R(W);
  R.set_coefficients(X);
  std::vector<std::int32_t> order(static_cast<std::size_t>(W.size()));
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(2));
  std::size_t k = 0;
  std::int64_t states = 0, queries = 0;
  Eigen::Matrix3d b;
  for (auto _ : state) {
    if (k == order.size()) k = 0;
    if (cold || k == 0) R.set_coefficients(X);  // forget the memo (O(1))
    R.value(order[k++], b.data());
    benchmark::DoNotOptimize(b.data());
    if (cold) {
      states += R.states_evaluated();
      ++queries;
    }
  }
  state.counters["n"] = static_cast<double>(W.size());
  if (cold)
    state.counters["states/query"] =
        static_cast<double>(states) / static_cast<double>(std::max<std::int64_t>(1, queries));
}

void full_inverse(benchmark::State& state, gf::WaveletScheme s, int L) {
  const gf::MultiresMesh& mm = icosahedron(L);
  const gf::SurfaceWaveletTransform W(mm, everything(mm), s);
  const Eigen::MatrixXd X = random_matrix(W.rows(), 3);
  Eigen::MatrixXd Y(X.rows(), 3);
  for (auto _ : state) {
    Y = X;
    W.inverse(Y);
    benchmark::DoNotOptimize(Y.data());
    benchmark::ClobberMemory();
  }
  state.counters["n"] = static_cast<double>(W.size());
  // Time per block: all n blocks of the column come out of one inverse.
  state.counters["per_block"] = benchmark::Counter(
      static_cast<double>(W.size()), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

void block_copy(benchmark::State& state, int L) {
  const gf::MultiresMesh& mm = icosahedron(L);
  const Eigen::MatrixXd X = random_matrix(3 * mm.num_vertices(), 3);
  std::vector<std::int32_t> order(static_cast<std::size_t>(mm.num_vertices()));
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(2));
  std::size_t k = 0;
  Eigen::Matrix3d b;
  for (auto _ : state) {
    if (k == order.size()) k = 0;
    b = X.middleRows<3>(3 * order[k++]);
    benchmark::DoNotOptimize(b.data());
  }
}

}  // namespace

int main(int argc, char** argv) {
  for (int L : {3, 4, 5}) {
    const std::string n = std::to_string(icosahedron(L).num_vertices());
    for (gf::WaveletScheme s : schemes)
      for (bool fwd : {true, false})
        benchmark::RegisterBenchmark(
            ("transform/" + std::string(gf::to_string(s)) + (fwd ? "/forward/" : "/inverse/") + n).c_str(),
            [=](benchmark::State& st) { transform(st, s, fwd, L); })
            ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("copy/" + n).c_str(), [=](benchmark::State& st) {
      copy(st, L);
    })->Unit(benchmark::kMicrosecond);
  }
  for (int L : {2, 3, 4}) {
    const std::string l = std::to_string(L);
    for (gf::WaveletScheme s : schemes) {
      for (bool cold : {true, false})
        benchmark::RegisterBenchmark(
            ("selective/" + std::string(gf::to_string(s)) + (cold ? "/cold/" : "/sweep/") + l).c_str(),
            [=](benchmark::State& st) { selective(st, s, cold, L); })
            ->Unit(benchmark::kMicrosecond);
      benchmark::RegisterBenchmark(("full_inverse/" + std::string(gf::to_string(s)) + "/" + l).c_str(),
                                   [=](benchmark::State& st) { full_inverse(st, s, L); })
          ->Unit(benchmark::kMicrosecond);
    }
    benchmark::RegisterBenchmark(("block_copy/" + l).c_str(), [=](benchmark::State& st) {
      block_copy(st, L);
    })->Unit(benchmark::kMicrosecond);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
