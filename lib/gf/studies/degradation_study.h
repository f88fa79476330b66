// What graceful degradation costs in accuracy and smoothness (paper §8.2; "popping": the jump of a level switch),
// and what the capacitance factorisation costs per constraint level (paper §8: about 4x fewer
// constraints and 64x less work per coarser level).
//
// The pressed patch: a spherical tool pressed into the surface at `centre` over `frames` frames.
// Its contact radius grows as sqrt(t) (a Hertz-like contact), so the patch grows from one vertex
// to `patch_vertices` finest-level vertices, each held (whole displacement) on the tool's surface:
// u_i = -(a(t)^2 - r_i^2) / (2 R) n_centre for the vertices within the contact radius a(t), which
// enter the patch with zero displacement. Run twice, on `model` with the budget (the degraded
// run) and on `reference` (default: the same model) with no budget (the finest solution), the
// study reports per frame the level solved, the solve's time and prediction, and
//   error: max over vertices |u - u_ref| (and |f - f_ref|), relative to the peak displacement
//          (the tool's depth) and the peak force of the reference run;
//   pop:   max over vertices |(u(t) - u(t-1)) - (u_ref(t) - u_ref(t-1))|, the same relative
//          measure of the frame-to-frame jump beyond the true motion (the "popping").
// Units: as the model's; times in microseconds.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"

namespace gf {

struct PressedPatchOptions {
  std::int32_t centre = -1;           // free vertex under the tool; -1: the free vertex farthest from the support
  std::int64_t patch_vertices = 500;  // finest-level free vertices in contact at full depth
  int frames = 40;
  double depth = 0.005;     // tool depth at the last frame, relative to the bounding-box diagonal
  double budget_us = 1000;  // 0: no degradation
  Degradation degradation = Degradation::uniform;
  int blend_frames = 0;     // LevelBlend over level switches (0: none)
  double cache_mb = 256;    // capacitance factorisation cache of both simulators
  double flops_per_us = 0;  // the cost model's rate (SimulatorOptions; 0: calibrated, machine-dependent)
};

struct PressedPatchFrame {
  int level = -1;
  bool degraded = false, over_budget = false;
  std::int64_t asked = 0, constraints = 0, coarsened = 0;  // user constraints asked, solved, solved coarser
  double microseconds = 0, predicted_us = 0;
  double error_u = 0, error_f = 0, pop_u = 0, pop_f = 0;
};

struct PressedPatchStudy {
  std::int32_t centre = -1;
  double depth = 0, patch_radius = 0;            // length units
  double peak_displacement = 0, peak_force = 0;  // of the reference run
  std::vector<PressedPatchFrame> frames;
  double max_error_u = 0, max_error_f = 0, max_pop_u = 0, max_pop_f = 0;
  double mean_us = 0, max_us = 0, max_us_after_first = 0;
  int level_switches = 0;  // frames with level_switched() against the previous frame (level_blend.h)
};

// Throws gf::Error when a solve of either run fails (a singular set: give a reference model whose
// finest level can hold the patch, e.g. the dense GFs).
PressedPatchStudy study_pressed_patch(std::shared_ptr<const GreensOperator> model, const PressedPatchOptions& options,
                                      std::shared_ptr<const GreensOperator> reference = nullptr);

// The free vertex farthest from the support (deterministic: the lowest index among equals).
std::int32_t farthest_from_support(const GreensOperator& model);

struct LevelFactorisation {
  int level = 0;
  std::int64_t vertices = 0, scalar_size = 0;  // constrained level-l vertices, m = 3 x vertices
  double microseconds = 0;                     // best of the repeats: block reads, LU and inverse
  double condition = 0;                        // cond_1(C)
};

// Factorises the capacitance matrix of every free level-l vertex within the region of the
// `finest_vertices` finest-level vertices nearest `centre`, for every level the model stores.
std::vector<LevelFactorisation> time_factorisation_by_level(const GreensOperator& model, std::int32_t centre,
                                                            std::int64_t finest_vertices, int repeats = 3);

}  // namespace gf
