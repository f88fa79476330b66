// Hierarchical constraints at run time (paper §8): what each constraint level costs to
// factorise, and what graceful degradation does to a growing contact patch under a time budget:
// the plain switch of the paper (uniform) against graded degradation and blending over the
// switch (beyond the paper), with the plain switch as the baseline of the ratios.
//
// Model: GF_BENCH_HIER (a gf-hier file, or any model with levels); optional GF_BENCH_REFERENCE
// (a model of the same mesh whose finest level can hold the whole patch, e.g. the dense GFs: the
// reference run; default the model itself). Without them, a dense hierarchy of a 642-vertex sphere
// (icosahedron L3, support lowest 15%) computed here.
// Settings: GF_BENCH_BUDGET_US (default 1000), GF_BENCH_PATCH (finest vertices at full depth;
// default 500, at most a third of the free vertices), GF_BENCH_FRAMES (40), GF_BENCH_BLEND (4),
// GF_BENCH_REGION (finest vertices of the factorisation region; default 1000, at most the free ones),
// GF_BENCH_FLOPS_PER_US (a fixed cost-model rate; default 0: calibrated on this machine, as in use).
//
// Prints two tables; no Google Benchmark loop (each figure is a whole run, timed inside).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <fmt/core.h>

#include "bench_models.h"
#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "gf/models/hierarchical_model.h"
#include "gf/runtime/greens_operator.h"
#include "gf/studies/degradation_study.h"

namespace {

double env_number(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::atof(v) : fallback;
}

std::shared_ptr<const gf::GreensOperator> sphere_hierarchy() {
  const gf::formats::GreensFile dense = gf::bench::sphere642(0.15);
  const gf::formats::HierGreensFile h =
      gf::build_hierarchical_model(dense, "icosahedron", {.filter = gf::HierarchicalFilter::linear, .dense = true});
  return std::make_shared<gf::DenseGreensOperator>(h);
}

}  // namespace

int main() {
  std::shared_ptr<const gf::GreensOperator> model, reference;
  std::string name = "sphere642.dense-hierarchy";
  if (const char* path = std::getenv("GF_BENCH_HIER"); path && *path) {
    std::fprintf(stderr, "loading %s\n", path);
    model = gf::load_greens_operator(path);
    name = std::string(path).substr(std::string(path).find_last_of('/') + 1);
  } else {
    model = sphere_hierarchy();
  }
  if (const char* path = std::getenv("GF_BENCH_REFERENCE"); path && *path) {
    std::fprintf(stderr, "loading %s\n", path);
    reference = gf::load_greens_operator(path);
  }
  const std::int64_t free = model->support().num_free();
  const std::int32_t centre = gf::farthest_from_support(*model);

  const auto region =
      static_cast<std::int64_t>(std::min<double>(env_number("GF_BENCH_REGION", 1000), static_cast<double>(free)));
  fmt::print("# {}: capacitance factorisation per constraint level ({} finest vertices around vertex {})\n", name,
             region, centre);
  fmt::print("{:>5} {:>8} {:>7} {:>12} {:>14} {:>14} {:>10}\n", "level", "vertices", "m", "factor us", "finer/this t",
             "finer/this m^3", "cond_1");
  const auto levels = gf::time_factorisation_by_level(*model, centre, region, 3);
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const auto& l = levels[i];
    std::string ratio = "-", cube = "-";
    if (i + 1 < levels.size()) {
      ratio = fmt::format("{:.1f}", levels[i + 1].microseconds / l.microseconds);
      cube = fmt::format(
          "{:.1f}", std::pow(static_cast<double>(levels[i + 1].scalar_size) / static_cast<double>(l.scalar_size), 3));
    }
    fmt::print("{:>5} {:>8} {:>7} {:>12.1f} {:>14} {:>14} {:>10.3g}\n", l.level, l.vertices, l.scalar_size,
               l.microseconds, ratio, cube, l.condition);
  }

  gf::PressedPatchOptions o;
  o.centre = centre;
  o.patch_vertices =
      static_cast<std::int64_t>(std::min<double>(env_number("GF_BENCH_PATCH", 500), static_cast<double>(free) / 3));
  o.frames = static_cast<int>(env_number("GF_BENCH_FRAMES", 40));
  o.budget_us = env_number("GF_BENCH_BUDGET_US", 1000);
  o.flops_per_us = env_number("GF_BENCH_FLOPS_PER_US", 0);
  const int blend = static_cast<int>(env_number("GF_BENCH_BLEND", 4));
  fmt::print("\n# {}: a pressed patch growing to {} finest vertices over {} frames, budget {} us (reference: {})\n",
             name, o.patch_vertices, o.frames, o.budget_us, reference ? "GF_BENCH_REFERENCE" : "the model, no budget");
  fmt::print("{:<22} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>8} {:>8}\n", "mode", "switches",
             "pop u", "pop f", "error u", "error f", "pop u/x", "pop f/x", "mean us", "max us*", "levels", "over");
  struct Mode {
    const char* name;
    gf::Degradation d;
    int blend;
  };
  const Mode modes[] = {{"uniform (paper)", gf::Degradation::uniform, 0},
                        {"graded", gf::Degradation::graded, 0},
                        {"uniform + blend", gf::Degradation::uniform, blend},
                        {"graded + blend", gf::Degradation::graded, blend}};
  double base_pop_u = 0, base_pop_f = 0;
  for (const Mode& mode : modes) {
    o.degradation = mode.d;
    o.blend_frames = mode.blend;
    try {
      const gf::PressedPatchStudy s = gf::study_pressed_patch(model, o, reference);
      if (base_pop_u == 0) {
        base_pop_u = s.max_pop_u;
        base_pop_f = s.max_pop_f;
      }
      int lo = 99, hi = -1, over = 0;
      for (const auto& f : s.frames) {
        lo = std::min(lo, f.level);
        hi = std::max(hi, f.level);
        over += f.microseconds > o.budget_us;
      }
      const std::string label = mode.blend > 0 ? fmt::format("{} {}", mode.name, mode.blend) : mode.name;
      fmt::print("{:<22} {:>8} {:>9.4f} {:>9.4f} {:>9.4f} {:>9.4f} {:>9.2f} {:>9.2f} {:>10.1f} {:>10.1f} {:>8} {:>8}\n",
                 label, s.level_switches, s.max_pop_u, s.max_pop_f, s.max_error_u, s.max_error_f,
                 base_pop_u > 0 ? s.max_pop_u / base_pop_u : 0.0, base_pop_f > 0 ? s.max_pop_f / base_pop_f : 0.0,
                 s.mean_us, s.max_us_after_first, fmt::format("{}..{}", lo, hi), over);
      if (std::getenv("GF_BENCH_VERBOSE"))
        for (std::size_t t = 0; t < s.frames.size(); ++t) {
          const auto& f = s.frames[t];
          fmt::print(
              "    frame {:>3}: asked {:>4} solved {:>4} coarsened {:>4} level {} {:>9.1f} us (predicted {:>9.1f}) "
              "error u {:.4f} pop u {:.4f} f {:.4f}\n",
              t, f.asked, f.constraints, f.coarsened, f.level, f.microseconds, f.predicted_us, f.error_u, f.pop_u,
              f.pop_f);
        }
    } catch (const std::exception& e) {
      fmt::print("{:<22} failed: {}\n", mode.name, e.what());
    }
  }
  fmt::print(
      "pop, error: max over frames and vertices, relative to the tool depth (u) and the peak force (f) of the "
      "reference run;\n"
      "pop u/x, pop f/x: against the uniform switch of this run; max us*: the slowest frame after the first (cold) "
      "one;\n"
      "over: frames over the budget\n");
  return 0;
}
