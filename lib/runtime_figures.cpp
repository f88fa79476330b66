#include "gf/runtime_figures.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <vector>

#include <fmt/core.h>

#include "gf/capacitance_matrix.h"
#include "gf/error.h"
#include "gf/simulator.h"

namespace gf {

namespace {

using Clock = std::chrono::steady_clock;
double us_since(Clock::time_point t0) { return std::chrono::duration<double, std::micro>(Clock::now() - t0).count(); }

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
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

  // The free vertex farthest from the support (the top of a model standing on it).
  const MatrixX3d& V = op.mesh().V;
  std::vector<std::int32_t> free;
  Eigen::Vector3d support_centre = Eigen::Vector3d::Zero();
  std::int64_t fixed_count = 0;
  for (std::int64_t v = 0; v < op.num_vertices(); ++v) {
    if (op.is_fixed(static_cast<std::int32_t>(v))) {
      support_centre += V.row(v).transpose();
      ++fixed_count;
    } else if (op.has_column(static_cast<std::int32_t>(v))) {
      free.push_back(static_cast<std::int32_t>(v));
    }
  }
  if (free.empty()) throw Error("the model has no free vertex with a GF column");
  support_centre /= static_cast<double>(std::max<std::int64_t>(fixed_count, 1));
  const std::int32_t top = *std::max_element(free.begin(), free.end(), [&](std::int32_t a, std::int32_t b) {
    return (V.row(a).transpose() - support_centre).squaredNorm() < (V.row(b).transpose() - support_centre).squaredNorm();
  });

  SimulatorOptions sopt;
  {
    Simulator sim(model, sopt);
    const Eigen::Vector3d n = sim.vertex_normals().row(top).transpose();
    const double size = sim.model_size();
    const Eigen::Vector3d X = V.row(top).transpose();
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

  // A patch of the s free vertices nearest the top, held and moved together. Thresholded GFs
  // lose the fine detail that tells neighbouring vertices apart, so C of a dense patch can be
  // singular (the reason for hierarchical constraints, paper §6): then the s vertices are spread
  // over a wider area by farthest-point sampling (reported as patch_spread).
  const std::int64_t s = std::min<std::int64_t>(options.patch_size, static_cast<std::int64_t>(free.size()));
  auto nearest = [&](std::int64_t count) {
    std::vector<std::int32_t> p = free;
    count = std::min<std::int64_t>(count, static_cast<std::int64_t>(p.size()));
    std::partial_sort(p.begin(), p.begin() + count, p.end(), [&](std::int32_t a, std::int32_t b) {
      return (V.row(a) - V.row(top)).squaredNorm() < (V.row(b) - V.row(top)).squaredNorm();
    });
    p.resize(static_cast<std::size_t>(count));
    return p;
  };
  auto spread = [&](std::vector<std::int32_t> pool) {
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
  };
  auto usable = [&](const std::vector<std::int32_t>& p) {
    std::vector<Constraint> set;
    for (std::int32_t v : p) set.push_back(Constraint{v});
    try {
      CapacitanceMatrix(op).refactor(set);
      return true;
    } catch (const Error&) {
      return false;
    }
  };
  std::vector<std::int32_t> patch = nearest(s);
  bool patch_ok = true;
  for (std::int64_t widen = 4; patch_ok && !usable(patch); widen *= 4) {
    f.patch_spread = true;
    if (widen * s >= 4 * static_cast<std::int64_t>(free.size())) patch_ok = false;  // every spread tried
    else patch = spread(nearest(widen * s));
  }
  // No s vertices give a regular C (a very coarse threshold): the patch and capacitance figures
  // stay 0 with patch_size 0, the others are still measured.
  f.patch_size = patch_ok ? s : 0;
  if (patch_ok) {
  {
    Simulator sim(model, sopt);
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

  // Capacitance updates at s constrained vertices: one out, one in.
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

  }  // patch_ok

  // Column sums and the full evaluation. Dense accumulators defer their sums to the evaluation,
  // so a column's cost is (k columns + evaluation - evaluation alone) / k.
  {
    auto acc = op.accumulator();
    std::vector<double> add_t, all_t;
    Eigen::MatrixXd out(op.num_vertices(), 3);
    const int columns = static_cast<int>(std::min<std::size_t>(free.size(), 64));
    for (int r = 0; r < std::max(5, reps / 10); ++r) {
      auto t0 = Clock::now();
      acc->all(out);
      const double alone = us_since(t0);
      t0 = Clock::now();
      for (int c = 0; c < columns; ++c) acc->add(free[static_cast<std::size_t>(c) * free.size() / columns], Eigen::Vector3d(1, -0.5, 0.25));
      acc->all(out);
      add_t.push_back(std::max(0.0, us_since(t0) - alone) / columns);
      all_t.push_back(alone);
    }
    f.column_sum_us = median(add_t);
    f.full_evaluation_us = median(all_t);
  }

  if (reference) {
    Simulator sim(model, reference, sopt);
    sim.displace(top, -0.01 * sim.model_size() * sim.vertex_normals().row(top).transpose());
    auto t0 = Clock::now();
    sim.solve();
    f.reference_frame_us = us_since(t0);
  }
  return f;
}

std::string to_json(const RuntimeFigures& f) {
  return fmt::format(
      "{{\"kind\": \"{}\", \"vertices\": {}, \"free_vertices\": {}, \"blocks_per_column\": {:.6g}, \"point_force_us\": {:.4g}, "
      "\"point_full_us\": {:.4g}, \"patch_size\": {}, \"patch_spread\": {}, \"patch_solve_us\": {:.4g}, \"patch_full_us\": {:.4g}, "
      "\"capacitance_update_us\": {:.4g}, \"capacitance_update_normal_us\": {:.4g}, \"capacitance_factor_us\": {:.4g}, "
      "\"column_sum_us\": {:.4g}, \"full_evaluation_us\": {:.4g}, \"reference_frame_us\": {:.6g}}}",
      f.kind, f.vertices, f.free_vertices, f.blocks_per_column, f.point_force_us, f.point_full_us, f.patch_size, f.patch_spread ? "true" : "false", f.patch_solve_us,
      f.patch_full_us, f.capacitance_update_us, f.capacitance_update_normal_us, f.capacitance_factor_us, f.column_sum_us,
      f.full_evaluation_us, f.reference_frame_us);
}

}  // namespace gf
