// The machine's bounds, measured in the benchmark's own run, that its figures are compared with
// (a figure is printed beside its bound and as a fraction of it; no bound is quoted that was not
// measured here).
//
//   pass_read_us(m)    one read of an m x m double matrix held in cache (a vectorised sum): what
//                      a matrix-vector product or the two products of a bordering must stream
//   pass_update_us(m)  one read-modify-write of it (a scaling): what a rank-k update must stream
//   dram_gbs           memory bandwidth, a STREAM-like triad over 3 x 64 MB
//   read_gbs(bytes)    read bandwidth for a working set of that size read again and again (a
//                      vectorised sum): the cache level it fits in, or memory
//   getrf_gflops(m)    LAPACK dgetrf (this build's, OpenBLAS) on an m x m matrix, one thread
//   gemm_gflops(m)     Eigen's m x m x m matrix product, one thread: the arithmetic peak in reach
// Each is the median of repeated runs after a warm-up.
#pragma once
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include <Eigen/Core>

#include "gf/core/dense_lu.h"

namespace gf::bench {

template <class F>
double median_us(F&& f, int repeats, int inner = 1) {
  for (int i = 0; i < 3; ++i) f();
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) {
    const auto a = std::chrono::steady_clock::now();
    for (int i = 0; i < inner; ++i) f();
    t.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - a).count() / inner);
  }
  std::nth_element(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(t.size() / 2), t.end());
  return t[t.size() / 2];
}

inline double pass_read_us(Eigen::Index m) {
  const Eigen::MatrixXd P = Eigen::MatrixXd::Random(m, m);
  volatile double sink = 0;
  return median_us([&] { sink = sink + P.sum(); }, 21, 50);
}

inline double pass_update_us(Eigen::Index m) {
  Eigen::MatrixXd P = Eigen::MatrixXd::Random(m, m);
  double s = 1.0000001;
  const double t = median_us(
      [&] {
        P *= s;
        s = 1.0 / s;  // stays bounded
      },
      21, 50);
  volatile double sink = P(0, 0);
  (void)sink;
  return t;
}

inline double dram_gbs() {
  const Eigen::Index n = 8 << 20;  // 64 MB per array
  Eigen::VectorXd a = Eigen::VectorXd::Zero(n), b = Eigen::VectorXd::Constant(n, 1.0),
                  c = Eigen::VectorXd::Constant(n, 2.0);
  const double us = median_us([&] { a.noalias() = b + 0.5 * c; }, 7);
  volatile double sink = a(n / 2);
  (void)sink;
  return 3.0 * static_cast<double>(n) * 8.0 / us * 1e-3;
}

inline double read_gbs(double bytes) {
  const Eigen::Index n = std::max<Eigen::Index>(1024, static_cast<Eigen::Index>(bytes / 8));
  const Eigen::VectorXd a = Eigen::VectorXd::Random(n);
  volatile double sink = 0;
  const int inner = static_cast<int>(std::clamp<Eigen::Index>((64 << 20) / (8 * n), 1, 1000));
  const double us = median_us([&] { sink = sink + a.sum(); }, 11, inner);
  return static_cast<double>(n) * 8.0 / us * 1e-3;
}

inline double getrf_gflops(Eigen::Index m) {
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(m, m) + static_cast<double>(m) * Eigen::MatrixXd::Identity(m, m);
  const double us = median_us([&] { DenseLU lu(A); }, 11);
  return DenseLU::factor_flops(static_cast<double>(m)) / us * 1e-3;
}

inline double gemm_gflops(Eigen::Index m) {
  const Eigen::MatrixXd A = Eigen::MatrixXd::Random(m, m), B = Eigen::MatrixXd::Random(m, m);
  Eigen::MatrixXd C(m, m);
  const double us = median_us([&] { C.noalias() = A * B; }, 11);
  return 2.0 * static_cast<double>(m) * static_cast<double>(m) * static_cast<double>(m) / us * 1e-3;
}

struct Bounds {
  Eigen::Index m = 300;
  double read_us = 0, update_us = 0, dram = 0, getrf = 0, gemm = 0;
};

inline Bounds measure_bounds(Eigen::Index m) {
  Bounds b;
  b.m = m;
  b.read_us = pass_read_us(m);
  b.update_us = pass_update_us(m);
  b.dram = dram_gbs();
  b.getrf = getrf_gflops(m);
  b.gemm = gemm_gflops(m);
  return b;
}

inline void print_bounds(const Bounds& b) {
  std::printf(
      "bounds (measured in this run, one thread): a %lld x %lld matrix in cache: read pass %.3g us, update pass %.3g "
      "us; memory %.3g GB/s; dgetrf %.3g Gflop/s and matrix product %.3g Gflop/s at %lld\n",
      static_cast<long long>(b.m), static_cast<long long>(b.m), b.read_us, b.update_us, b.dram, b.getrf, b.gemm,
      static_cast<long long>(b.m));
}

}  // namespace gf::bench
