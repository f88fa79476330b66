// Runtime figures of a model, measured on this machine (paper Table II, Fig. 17):
// what a haptics or graphics program pays per frame with this model and storage.
//
//   point contact, force only      one vertex pushed by a moving probe: solve() (g_S and the force)
//   point contact, full update     the same plus every vertex's displacement
//   s-vertex patch, full update    the s free vertices nearest the top held and moved each frame
//   capacitance update             one vertex added and one removed at s constrained vertices
//   column sums                    one GF column added into an accumulator: dense (3n rows) or
//                                  fast summation (the kept blocks), and the inverse transform that
//                                  fast summation pays once per full evaluation
//   reference frame                one direct solve of the switched problem (when a solver is given)
// Times are medians over repetitions, in microseconds.
#pragma once
#include <cstdint>
#include <memory>
#include <string>

#include "gf/core/boundary_conditions.h"
#include "gf/runtime/greens_operator.h"

namespace gf {

struct RuntimeFigures {
  std::string kind;
  std::int64_t vertices = 0, free_vertices = 0;
  double blocks_per_column = 0;  // n̄ (dense: n)
  double point_force_us = 0;     // point contact, force only
  double point_full_us = 0;      // point contact, solve + every displacement
  std::int64_t patch_size = 0;
  bool patch_spread = false;                // the nearest vertices gave a singular C: spread out instead
  double patch_solve_us = 0;                // s-vertex patch: solve only
  double patch_full_us = 0;                 // solve + every displacement
  double capacitance_update_us = 0;         // one add or remove at s = patch_size (full constraints, m = 3s)
  double capacitance_update_normal_us = 0;  // the same with normal-only constraints (m = s)
  double capacitance_factor_us = 0;         // refactoring the patch's C from its blocks
  double column_sum_us = 0;                 // one GF column into the accumulator
  double full_evaluation_us = 0;            // accumulator -> every vertex (fast summation: the inverse transform)
  double reference_frame_us = 0;            // 0 when not measured
};

struct RuntimeOptions {
  std::int64_t patch_size = 100;
  int repetitions = 200;   // per timed quantity (fewer for slow ones)
  bool reference = false;  // also time one direct solve (slow: O(n^3))
};

RuntimeFigures measure_runtime(std::shared_ptr<const GreensOperator> model, const RuntimeOptions& options = {},
                               std::shared_ptr<const ReferenceSolver> reference = nullptr);

std::string to_json(const RuntimeFigures& f);

}  // namespace gf
