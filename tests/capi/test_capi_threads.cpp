// One model, two simulators, two threads (the C API's threading rule: a model is shared, each
// simulator is confined to its thread): both threads probe at once, and each gets, tick for tick,
// what a single thread gets alone. Built and run under ThreadSanitizer by the `tsan` preset,
// which then also checks that nothing is shared unsynchronised (the wavelet storage's gather
// scratch, the accumulators).
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "capi_models.h"
#include "capi_probe.h"

namespace gf::test {
namespace {

// Forces along the path from `first` (a phase offset), so the two threads touch differently.
std::vector<double> forces(const gf_model* model, long first, long ticks) {
  std::vector<double> out;
  gf_simulator* sim = nullptr;
  if (gf_simulator_create(model, nullptr, &sim) != GF_OK) return out;
  const ProbePath path = probe_path(model);
  const std::size_t n = gf_model_num_vertices(model);
  std::vector<double> u(3 * n);
  for (long t = first; t < first + ticks; ++t) {
    double tip[3];
    path.tip(t, tip);
    gf_probe_result r;
    if (gf_simulator_probe(sim, tip, path.radius, &r) != GF_OK) break;
    out.insert(out.end(), r.force, r.force + 3);
    if (t % 40 == 0 && gf_simulator_displacements(sim, u.data(), n) != GF_OK) break;
  }
  gf_simulator_destroy(sim);
  return out;
}

void two_threads_on_one_model(const std::string& file) {
  ModelHandle model;
  ASSERT_EQ(gf_model_open(file.c_str(), &model.p), GF_OK) << gf_last_error();
  const long ticks = 600;
  const std::vector<double> alone_a = forces(model.p, 0, ticks), alone_b = forces(model.p, 150, ticks);
  ASSERT_EQ(alone_a.size(), 3u * ticks);
  ASSERT_EQ(alone_b.size(), 3u * ticks);
  std::vector<double> a, b;
  std::thread ta([&] { a = forces(model.p, 0, ticks); });
  std::thread tb([&] { b = forces(model.p, 150, ticks); });
  ta.join();
  tb.join();
  EXPECT_EQ(a, alone_a);
  EXPECT_EQ(b, alone_b);
}

TEST(CapiThreads, TwoSimulatorsOnOneDenseModelRunOnTwoThreadsAsTheyDoAlone) {
  two_threads_on_one_model(capi_sphere_files(2).dense);
}

TEST(CapiThreads, TwoSimulatorsOnOneWaveletModelRunOnTwoThreadsAsTheyDoAlone) {
  two_threads_on_one_model(capi_sphere_files(2).sparse);
}

}  // namespace
}  // namespace gf::test
