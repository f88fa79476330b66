// The haptic probe tick through the C API (gf/gf.h, docs/c-api.md): gf_simulator_probe only
// (force, no field), with the tool moving in and out of the model's top as examples/haptic_loop.c
// moves it (a 1 Hz stroke at 1 kHz ticks; tool radius 5% of the bounding-box diagonal, 1% deep,
// 0.5% out). Prints the median, p99, p99.9 and worst tick over GF_BENCH_TICKS ticks (default 10^6)
// after a warm-up of 2000.
//
// Models: a sphere computed here (icosahedron L3, 642 vertices, support lowest 20%), dense and
// wavelet-compressed (lifted linear, ε = 0.05), always; and the files named by GF_BENCH_DENSE and
// GF_BENCH_COMPRESSED (any gf model file, e.g. the dragon's .greens.h5 and .sparse.h5), or by the
// command line's arguments, when given.
//
// Beside it, a bound measured in the same run: the machine's streaming read bandwidth (a 256 MiB
// sum) and the time it gives for reading one dense GF column (3n x 3 doubles) once from memory,
// which is what one contact vertex entering the set costs at least on dense storage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <unistd.h>

#include "bench_models.h"
#include "formats/greens_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/gf.h"
#include "gf/models/compressed_models.h"

namespace {

using Clock = std::chrono::steady_clock;

struct Sphere {
  std::string dense, sparse;
};

Sphere write_sphere(const std::string& dir) {
  const gf::formats::GreensFile greens = gf::bench::sphere642(0.2);
  Sphere s{dir + "/sphere3.greens.h5", dir + "/sphere3.sparse.h5"};
  gf::h5::Provenance p;
  p.writer = "bench_probe";
  gf::formats::write_greens_file(s.dense, greens, p);
  const gf::formats::WaveletGreensFile w = gf::wavelet_transform_model(greens, {});
  gf::formats::write_sparse_greens_file(s.sparse, gf::threshold_wavelet_model(w, {.epsilon = 0.05}), p);
  return s;
}

double read_bandwidth_gb_s() {
  std::vector<double> a(32u << 20, 1.0);  // 256 MiB
  double best = 0, sum = 0;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = Clock::now();
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    for (std::size_t i = 0; i < a.size(); i += 4) {
      s0 += a[i];
      s1 += a[i + 1];
      s2 += a[i + 2];
      s3 += a[i + 3];
    }
    const double sec = std::chrono::duration<double>(Clock::now() - t0).count();
    sum += s0 + s1 + s2 + s3;
    best = std::max(best, static_cast<double>(a.size() * sizeof(double)) / sec / 1e9);
  }
  if (sum < 0) std::printf("%g\n", sum);  // keeps the loop
  return best;
}

double percentile(const std::vector<double>& sorted, double p) {
  const std::size_t n = sorted.size();
  std::size_t i = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(n)));
  i = std::clamp<std::size_t>(i, 1, n) - 1;
  return sorted[i];
}

bool bench(const std::string& label, const std::string& path, long ticks, double bandwidth) {
  gf_model* model = nullptr;
  if (gf_model_open(path.c_str(), &model) != GF_OK) {
    std::fprintf(stderr, "bench_probe: %s\n", gf_last_error());
    return false;
  }
  gf_simulator* sim = nullptr;
  if (gf_simulator_create(model, nullptr, &sim) != GF_OK) {
    std::fprintf(stderr, "bench_probe: %s\n", gf_last_error());
    gf_model_release(model);
    return false;
  }
  const std::size_t n = gf_model_num_vertices(model);
  std::vector<double> V(3 * n), N(3 * n);
  gf_model_rest_positions(model, V.data(), n);
  gf_model_vertex_normals(model, N.data(), n);
  std::size_t top = 0;
  double lo[3] = {V[0], V[1], V[2]}, hi[3] = {V[0], V[1], V[2]};
  for (std::size_t v = 0; v < n; ++v) {
    if (V[3 * v + 2] > V[3 * top + 2]) top = v;
    for (std::size_t a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], V[3 * v + a]);
      hi[a] = std::max(hi[a], V[3 * v + a]);
    }
  }
  const double size = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                                (hi[2] - lo[2]) * (hi[2] - lo[2]));
  const double radius = 0.05 * size, in = 0.01 * size, out = 0.005 * size;
  std::vector<double> us(static_cast<std::size_t>(ticks));
  long contact_ticks = 0, failures = 0;
  double contacts = 0, max_contacts = 0;
  gf_probe_result r;
  for (long t = -2000; t < ticks; ++t) {
    const double phase = 2 * M_PI * static_cast<double>(((t % 1000) + 1000) % 1000) / 1000.0;
    const double depth = -out + (in + out) * 0.5 * (1 - std::cos(phase));
    double tip[3];
    for (std::size_t a = 0; a < 3; ++a) tip[a] = V[3 * top + a] + N[3 * top + a] * (radius - depth);
    const auto t0 = Clock::now();
    const gf_status s = gf_simulator_probe(sim, tip, radius, &r);
    const double dt = std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
    if (s != GF_OK) ++failures;
    if (t < 0) continue;
    us[static_cast<std::size_t>(t)] = dt;
    if (r.contact_vertices > 0) {
      ++contact_ticks;
      contacts += r.contact_vertices;
      max_contacts = std::max(max_contacts, static_cast<double>(r.contact_vertices));
    }
  }
  std::sort(us.begin(), us.end());
  const double column_us = static_cast<double>(3 * n * 3 * sizeof(double)) / (bandwidth * 1e3);
  std::printf(
      "%-12s n %6zu  ticks %ld  median %7.2f us  p99 %7.2f us  p99.9 %7.2f us  worst %8.2f us  | in contact %.0f%% "
      "(mean %.1f, max %.0f vertices)  failures %ld  | one dense column from memory %.2f us\n",
      label.c_str(), n, ticks, percentile(us, 50), percentile(us, 99), percentile(us, 99.9), us.back(),
      100.0 * static_cast<double>(contact_ticks) / static_cast<double>(ticks),
      contact_ticks ? contacts / static_cast<double>(contact_ticks) : 0.0, max_contacts, failures, column_us);
  std::fflush(stdout);
  gf_simulator_destroy(sim);
  gf_model_release(model);
  return failures == 0;
}

}  // namespace

int main(int argc, char** argv) {
  long ticks = 1000000;
  if (const char* e = std::getenv("GF_BENCH_TICKS")) ticks = std::max(1L, std::atol(e));
  std::vector<std::pair<std::string, std::string>> models;
  char dir_template[] = "/tmp/bench_probe_XXXXXX";
  const char* dir = mkdtemp(dir_template);
  if (!dir) {
    std::perror("bench_probe: mkdtemp");
    return 1;
  }
  const Sphere sphere = write_sphere(dir);
  models.emplace_back("sphere dense", sphere.dense);
  models.emplace_back("sphere eps", sphere.sparse);
  if (const char* e = std::getenv("GF_BENCH_DENSE")) models.emplace_back("dense", e);
  if (const char* e = std::getenv("GF_BENCH_COMPRESSED")) models.emplace_back("compressed", e);
  for (int i = 1; i < argc; ++i) models.emplace_back(argv[i], argv[i]);
  const double bandwidth = read_bandwidth_gb_s();
  std::printf("probe tick (gf_simulator_probe, force only); streaming read bandwidth %.1f GB/s\n", bandwidth);
  bool ok = true;
  for (const auto& [label, path] : models) ok &= bench(label, path, ticks, bandwidth);
  std::remove(sphere.dense.c_str());
  std::remove(sphere.sparse.c_str());
  rmdir(dir);
  return ok ? 0 : 1;
}
