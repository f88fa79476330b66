#include "gf/studies/runtime_figures.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <vector>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/simulator.h"

namespace gf {

namespace {

using Clock = std::chrono::steady_clock;
double us_since(Clock::time_point t0) { return std::chrono::duration<double, std::micro>(Clock::now() - t0).count(); }

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// The free vertices with a GF column, and the one farthest from the support (the top of a model
// standing on it).
struct FreeVertices {
  std::vector<std::int32_t> free;
  std::int32_t top = -1;
};
FreeVertices free_vertices_and_top(const GreensOperator& op) {
  const MatrixX3d& V = op.mesh().V;
  FreeVertices out;
  Eigen::Vector3d support_centre = Eigen::Vector3d::Zero();
  std::int64_t fixed_count = 0;
  for (std::int64_t v = 0; v < op.num_vertices(); ++v) {
    if (op.is_fixed(static_cast<std::int32_t>(v))) {
      support_centre += V.row(v).transpose();
      ++fixed_count;
    } else if (op.has_column(static_cast<std::int32_t>(v))) {
      out.free.push_back(static_cast<std::int32_t>(v));
    }
  }
  if (out.free.empty()) throw Error("the model has no free vertex with a GF column");
  support_centre /= static_cast<double>(std::max<std::int64_t>(fixed_count, 1));
  out.top = *std::max_element(out.free.begin(), out.free.end(), [&](std::int32_t a, std::int32_t b) {
    return (V.row(a).transpose() - support_centre).squaredNorm() <
           (V.row(b).transpose() - support_centre).squaredNorm();
  });
  return out;
}

// One vertex pushed by a moving point probe: solve() alone, and with every displacement.
void time_point_contact(std::shared_ptr<const GreensOperator> model, std::int32_t top, int reps, RuntimeFigures& f) {
  Simulator sim(model, SimulatorOptions{});
  const Eigen::Vector3d n = sim.vertex_normals().row(top).transpose();
  const double size = sim.model_size();
  const Eigen::Vector3d X = model->mesh().V.row(top).transpose();
  const Eigen::Vector3d t = n.unitOrthogonal();
  Obstacle probe;
  probe.kind = Obstacle::Kind::point;
  auto place = [&](int i) {
    probe.center = X - 0.01 * size * n + 1e-5 * size * static_cast<double>(i % 7) * t;
    sim.set_obstacle(probe);
  };
  place(0);
  sim.solve();  // enter contact, factor
  std::vector<double> force, full;
  for (int i = 0; i < reps; ++i) {
    place(i + 1);
    auto t0 = Clock::now();
    sim.solve();
    force.push_back(us_since(t0));
  }
  for (int i = 0; i < reps; ++i) {
    place(i + 1);
    auto t0 = Clock::now();
    sim.solve();
    sim.displacements();
    full.push_back(us_since(t0));
  }
  f.point_force_us = median(force);
  f.point_full_us = median(full);
}

// The `count` vertices of `pool` nearest `centre`.
std::vector<std::int32_t> nearest_vertices(const MatrixX3d& V, std::vector<std::int32_t> pool, std::int32_t centre,
                                           std::int64_t count) {
  count = std::min<std::int64_t>(count, static_cast<std::int64_t>(pool.size()));
  std::partial_sort(pool.begin(), pool.begin() + count, pool.end(), [&](std::int32_t a, std::int32_t b) {
    return (V.row(a) - V.row(centre)).squaredNorm() < (V.row(b) - V.row(centre)).squaredNorm();
  });
  pool.resize(static_cast<std::size_t>(count));
  return pool;
}

// `s` vertices of `pool` by farthest-point sampling from its first.
std::vector<std::int32_t> spread_vertices(const MatrixX3d& V, const std::vector<std::int32_t>& pool, std::int64_t s) {
  std::vector<std::int32_t> chosen{pool.front()};
  std::vector<double> d(pool.size(), INFINITY);
  while (static_cast<std::int64_t>(chosen.size()) < s) {
    std::size_t best = 0;
    for (std::size_t i = 0; i < pool.size(); ++i) {
      d[i] = std::min(d[i], (V.row(pool[i]) - V.row(chosen.back())).squaredNorm());
      if (d[i] > d[best]) best = i;
    }
    chosen.push_back(pool[best]);
  }
  return chosen;
}

bool regular_capacitance(const GreensOperator& op, const std::vector<std::int32_t>& patch) {
  std::vector<Constraint> set;
  for (std::int32_t v : patch) set.push_back(Constraint{v});
  try {
    CapacitanceMatrix(op).refactor(set);
    return true;
  } catch (const Error&) {
    return false;
  }
}

// A patch of the s free vertices nearest the top, held and moved together. Thresholded GFs
// lose the fine detail that tells neighbouring vertices apart, so C of a dense patch can be
// singular (the reason for hierarchical constraints, paper §6): then the s vertices are spread
// over a wider area by farthest-point sampling (reported as patch_spread). Empty when no s
// vertices give a regular C (a very coarse threshold).
std::vector<std::int32_t> choose_patch(const GreensOperator& op, const FreeVertices& fv, std::int64_t s,
                                       RuntimeFigures& f) {
  const MatrixX3d& V = op.mesh().V;
  std::vector<std::int32_t> patch = nearest_vertices(V, fv.free, fv.top, s);
  for (std::int64_t widen = 4; !regular_capacitance(op, patch); widen *= 4) {
    f.patch_spread = true;
    if (widen * s >= 4 * static_cast<std::int64_t>(fv.free.size())) return {};  // every spread tried
    patch = spread_vertices(V, nearest_vertices(V, fv.free, fv.top, widen * s), s);
  }
  return patch;
}

// The patch held and moved each frame: solve only, and solve with every displacement.
void time_patch(std::shared_ptr<const GreensOperator> model, const std::vector<std::int32_t>& patch, std::int32_t top,
                int reps, RuntimeFigures& f) {
  Simulator sim(model, SimulatorOptions{});
  const double size = sim.model_size();
  const Eigen::Vector3d n = sim.vertex_normals().row(top).transpose();
  auto hold = [&](int i) {
    for (std::int32_t v : patch) sim.displace(v, -0.005 * size * (1.0 + 0.01 * (i % 5)) * n);
  };
  hold(0);
  sim.solve();
  sim.displacements();
  const int patch_reps = std::max(3, reps / 4);
  std::vector<double> solve_t, full_t;
  for (int i = 0; i < patch_reps; ++i) {
    hold(i + 1);
    auto t0 = Clock::now();
    sim.solve();
    solve_t.push_back(us_since(t0));
    hold(i + 2);
    t0 = Clock::now();
    sim.solve();
    sim.displacements();
    full_t.push_back(us_since(t0));
  }
  f.patch_solve_us = median(solve_t);
  f.patch_full_us = median(full_t);
}

// Capacitance updates at the patch's constrained vertices: one out, one in; and the refactoring.
void time_capacitance_updates(const GreensOperator& op, const std::vector<std::int32_t>& patch, int reps,
                              RuntimeFigures& f) {
  for (bool normal_only : {false, true}) {
    CapacitanceOptions copt;
    copt.cache_bytes = 0;
    copt.refactor_after = 1 << 30;
    CapacitanceMatrix cap(op, copt);
    std::vector<Constraint> set;
    for (std::int32_t v : patch) {
      Constraint c;
      c.vertex = v;
      c.normal_only = normal_only;
      c.normal = Eigen::Vector3d(0, 0, 1);
      set.push_back(c);
    }
    std::vector<double> factor_t;
    for (int i = 0; i < 3; ++i) {
      auto t0 = Clock::now();
      cap.refactor(set);
      factor_t.push_back(us_since(t0));
    }
    std::vector<double> update_t;
    const int update_reps = std::max(3, reps / 2);
    for (int i = 0; i < update_reps; ++i) {
      const Constraint c = set[static_cast<std::size_t>(i) % set.size()];
      auto t0 = Clock::now();
      cap.remove(c.vertex);
      update_t.push_back(us_since(t0));
      t0 = Clock::now();
      cap.add(c);
      update_t.push_back(us_since(t0));
    }
    (normal_only ? f.capacitance_update_normal_us : f.capacitance_update_us) = median(update_t);
    if (!normal_only) f.capacitance_factor_us = median(factor_t);
  }
}

// Column sums and the full evaluation. Dense accumulators defer their sums to the evaluation,
// so a column's cost is (k columns + evaluation - evaluation alone) / k.
void time_column_sums(const GreensOperator& op, const std::vector<std::int32_t>& free, int reps, RuntimeFigures& f) {
  auto acc = op.accumulator();
  std::vector<double> add_t, all_t;
  Eigen::MatrixXd out(op.num_vertices(), 3);
  const int columns = static_cast<int>(std::min<std::size_t>(free.size(), 64));
  for (int r = 0; r < std::max(5, reps / 10); ++r) {
    auto t0 = Clock::now();
    acc->all(out);
    const double alone = us_since(t0);
    t0 = Clock::now();
    for (int c = 0; c < columns; ++c)
      acc->add(free[static_cast<std::size_t>(c) * free.size() / columns], Eigen::Vector3d(1, -0.5, 0.25));
    acc->all(out);
    add_t.push_back(std::max(0.0, us_since(t0) - alone) / columns);
    all_t.push_back(alone);
  }
  f.column_sum_us = median(add_t);
  f.full_evaluation_us = median(all_t);
}

}  // namespace

RuntimeFigures measure_runtime(std::shared_ptr<const GreensOperator> model, const RuntimeOptions& options,
                               std::shared_ptr<const ReferenceSolver> reference) {
  const GreensOperator& op = *model;
  RuntimeFigures f;
  f.kind = op.kind();
  f.vertices = op.num_vertices();
  f.free_vertices = op.support().num_free();
  f.blocks_per_column = op.blocks_per_column();
  const int reps = std::max(3, options.repetitions);
  const FreeVertices fv = free_vertices_and_top(op);
  time_point_contact(model, fv.top, reps, f);
  const std::int64_t s = std::min<std::int64_t>(options.patch_size, static_cast<std::int64_t>(fv.free.size()));
  const std::vector<std::int32_t> patch = choose_patch(op, fv, s, f);
  // Without a patch the patch and capacitance figures stay 0 with patch_size 0; the others are still measured.
  f.patch_size = patch.empty() ? 0 : s;
  if (!patch.empty()) {
    time_patch(model, patch, fv.top, reps, f);
    time_capacitance_updates(op, patch, reps, f);
  }
  time_column_sums(op, fv.free, reps, f);
  if (reference) {
    Simulator sim(model, reference, SimulatorOptions{});
    sim.displace(fv.top, -0.01 * sim.model_size() * sim.vertex_normals().row(fv.top).transpose());
    auto t0 = Clock::now();
    sim.solve();
    f.reference_frame_us = us_since(t0);
  }
  return f;
}

std::string to_json(const RuntimeFigures& f) {
  return fmt::format(
      "{{\"kind\": \"{}\", \"vertices\": {}, \"free_vertices\": {}, \"blocks_per_column\": {:.6g}, \"point_force_us\": "
      "{:.4g}, "
      "\"point_full_us\": {:.4g}, \"patch_size\": {}, \"patch_spread\": {}, \"patch_solve_us\": {:.4g}, "
      "\"patch_full_us\": {:.4g}, "
      "\"capacitance_update_us\": {:.4g}, \"capacitance_update_normal_us\": {:.4g}, \"capacitance_factor_us\": {:.4g}, "
      "\"column_sum_us\": {:.4g}, \"full_evaluation_us\": {:.4g}, \"reference_frame_us\": {:.6g}}}",
      f.kind, f.vertices, f.free_vertices, f.blocks_per_column, f.point_force_us, f.point_full_us, f.patch_size,
      f.patch_spread ? "true" : "false", f.patch_solve_us, f.patch_full_us, f.capacitance_update_us,
      f.capacitance_update_normal_us, f.capacitance_factor_us, f.column_sum_us, f.full_evaluation_us,
      f.reference_frame_us);
}

}  // namespace gf
