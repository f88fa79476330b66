// The first solve after loading against the ones after it: no first-touch stall. A haptic loop
// feels the first touch: whatever the first solve pays for that later ones do not (code run for
// the first time, page faults, scratch growth, caches) should be paid when the model is loaded.
//
// Each model is measured in a fresh process (this program runs itself with --one PATH on|off), so
// the first solve of each is a process's first: load the file (load_greens_operator), construct a
// Simulator (SimulatorOptions::warm_up on, the default, and off: the figure without it), then 31
// solves, each on a new set of two neighbouring free vertices pushed in along their normals
// (release the last pair, displace the next, solve), and after each solve every vertex's
// displacement. Prints per model the load and construction times, the first solve, the median of
// the other 30 and their ratio (the goal: at most 2), and the same for the field.
//
// Models: a sphere computed here (icosahedron L3, 642 vertices, support lowest 15%): dense GFs,
// wavelet GFs at ε = 0.05, and the dense hierarchy (gf-hier --dense); then every file named by
// GF_BENCH_MODELS (comma-separated) or on the command line.
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "bench_models.h"
#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/models/compressed_models.h"
#include "gf/models/hierarchical_model.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"

extern char** environ;

namespace {

using Clock = std::chrono::steady_clock;
double us_since(Clock::time_point t0) { return std::chrono::duration<double, std::micro>(Clock::now() - t0).count(); }

constexpr int kSets = 31;

std::vector<std::string> write_sphere(const std::string& dir) {
  const gf::formats::GreensFile greens = gf::bench::sphere642(0.15);
  const std::vector<std::string> paths{dir + "/sphere3.greens.h5", dir + "/sphere3.sparse.h5",
                                       dir + "/sphere3.hier.h5"};
  gf::h5::Provenance p;
  p.writer = "bench_first_touch";
  gf::formats::write_greens_file(paths[0], greens, p);
  const gf::formats::WaveletGreensFile w = gf::wavelet_transform_model(greens, {});
  gf::formats::write_sparse_greens_file(paths[1], gf::threshold_wavelet_model(w, {.epsilon = 0.05}), p);
  gf::HierarchicalModelOptions h;
  h.dense = true;
  gf::formats::write_hier_greens_file(paths[2], gf::build_hierarchical_model(greens, "sphere3", h), p);
  return paths;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// One model, in this process: prints one line of figures. Returns the process's exit code.
int measure(const std::string& path, bool warm_up) {
  auto t0 = Clock::now();
  const std::shared_ptr<const gf::GreensOperator> op = gf::load_greens_operator(path);
  const double load_us = us_since(t0);
  t0 = Clock::now();
  gf::SimulatorOptions options;
  options.warm_up = warm_up;
  gf::Simulator sim(op, options);
  const double construct_us = us_since(t0);
  // Free vertices with columns nearest the top (the highest free vertex), in pairs of neighbours.
  const auto& V = op->mesh().V;
  std::vector<std::int32_t> free;
  for (std::int32_t v = 0; v < op->num_vertices(); ++v)
    if (!op->is_fixed(v) && op->has_column(v)) free.push_back(v);
  if (free.size() < 2 * kSets) {
    std::fprintf(stderr, "bench_first_touch: %s has %zu free vertices, fewer than %d\n", path.c_str(), free.size(),
                 2 * kSets);
    return 1;
  }
  const std::int32_t top = *std::max_element(
      free.begin(), free.end(), [&](std::int32_t a, std::int32_t b) { return V(a, 1) + V(a, 2) < V(b, 1) + V(b, 2); });
  std::partial_sort(free.begin(), free.begin() + 2 * kSets, free.end(), [&](std::int32_t a, std::int32_t b) {
    return (V.row(a) - V.row(top)).squaredNorm() < (V.row(b) - V.row(top)).squaredNorm();
  });
  const double depth = 1e-3 * sim.model_size();
  std::vector<double> solve_us, field_us;
  for (int k = 0; k < kSets; ++k) {
    if (k > 0) {
      sim.release(free[2 * k - 2]);
      sim.release(free[2 * k - 1]);
    }
    for (int a = 0; a < 2; ++a) {
      const std::int32_t v = free[2 * k + a];
      sim.displace(v, -depth * sim.vertex_normals().row(v).transpose());
    }
    t0 = Clock::now();
    const gf::SolveReport r = sim.solve();
    solve_us.push_back(us_since(t0));
    t0 = Clock::now();
    const double u = sim.displacements().norm();
    field_us.push_back(us_since(t0));
    if (!(u > 0) || !r.force.allFinite()) {
      std::fprintf(stderr, "bench_first_touch: %s: solve %d gave no displacement\n", path.c_str(), k);
      return 1;
    }
  }
  const double solve_median = median({solve_us.begin() + 1, solve_us.end()});
  const double field_median = median({field_us.begin() + 1, field_us.end()});
  const std::string name = path.substr(path.find_last_of('/') + 1) + (warm_up ? "" : " (warm-up off)");
  std::printf("%-40s %7lld %10.0f %10.0f %9.1f %9.1f %7.1f %9.1f %9.1f %7.1f\n", name.c_str(),
              static_cast<long long>(op->num_vertices()), load_us, construct_us, solve_us[0], solve_median,
              solve_us[0] / solve_median, field_us[0], field_median, field_us[0] / field_median);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc == 4 && std::string(argv[1]) == "--one") return measure(argv[2], std::string(argv[3]) == "on");
    std::vector<std::string> paths;
    char dir_template[] = "/tmp/bench_first_touch_XXXXXX";
    const char* dir = mkdtemp(dir_template);
    if (!dir) {
      std::perror("bench_first_touch: mkdtemp");
      return 1;
    }
    const std::vector<std::string> sphere = write_sphere(dir);
    paths = sphere;
    if (const char* env = std::getenv("GF_BENCH_MODELS"); env && *env) {
      std::stringstream ss(env);
      for (std::string p; std::getline(ss, p, ',');)
        if (!p.empty()) paths.push_back(p);
    }
    for (int i = 1; i < argc; ++i) paths.emplace_back(argv[i]);
    std::printf("first solve after loading against the median of the next %d (new 2-vertex sets); us\n", kSets - 1);
    std::printf("%-40s %7s %10s %10s %9s %9s %7s %9s %9s %7s\n", "model", "n", "load", "construct", "solve1",
                "solve_med", "ratio", "field1", "field_med", "ratio");
    std::fflush(stdout);
    int failures = 0;
    for (const std::string& p : paths)
      for (const char* warm : {"off", "on"}) {
        // A fresh process per model: its first solve is the process's first, as in an application.
        std::string self = "/proc/self/exe", one = "--one", arg = p, mode = warm;
        char* child_argv[] = {self.data(), one.data(), arg.data(), mode.data(), nullptr};
        pid_t pid = 0;
        if (posix_spawn(&pid, "/proc/self/exe", nullptr, nullptr, child_argv, environ) != 0) {
          std::perror("bench_first_touch: posix_spawn");
          return 1;
        }
        int status = 0;
        waitpid(pid, &status, 0);
        if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) ++failures;
      }
    for (const std::string& p : sphere) std::remove(p.c_str());
    rmdir(dir);
    return failures ? 1 : 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_first_touch: %s\n", e.what());
    return 1;
  }
}
