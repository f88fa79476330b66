#include "gf/studies/degradation_study.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/level_blend.h"

namespace gf {

namespace {

// The `count` free finest-level vertices (with a top-level column) nearest `centre`, nearest first.
std::vector<std::int32_t> nearest_free(const GreensOperator& model, std::int32_t centre, std::int64_t count) {
  const MatrixX3d& V = model.mesh().V;
  std::vector<std::pair<double, std::int32_t>> by_distance;
  for (std::int64_t v = 0; v < model.num_vertices(); ++v) {
    const auto vi = static_cast<std::int32_t>(v);
    if (model.is_fixed(vi) || !model.has_column(vi)) continue;
    by_distance.emplace_back((V.row(v) - V.row(centre)).squaredNorm(), vi);
  }
  const auto k = static_cast<std::size_t>(std::min<std::int64_t>(count, static_cast<std::int64_t>(by_distance.size())));
  std::partial_sort(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(k), by_distance.end());
  std::vector<std::int32_t> out;
  for (std::size_t i = 0; i < k; ++i) out.push_back(by_distance[i].second);
  return out;
}

}  // namespace

std::int32_t farthest_from_support(const GreensOperator& model) {
  const MatrixX3d& V = model.mesh().V;
  std::vector<std::int32_t> fixed;
  for (std::int64_t v = 0; v < model.num_vertices(); ++v)
    if (model.is_fixed(static_cast<std::int32_t>(v))) fixed.push_back(static_cast<std::int32_t>(v));
  std::int32_t best = -1;
  double best_d = -1;
  for (std::int64_t v = 0; v < model.num_vertices(); ++v) {
    const auto vi = static_cast<std::int32_t>(v);
    if (model.is_fixed(vi) || !model.has_column(vi)) continue;
    double d = std::numeric_limits<double>::infinity();
    for (std::int32_t f : fixed) d = std::min(d, (V.row(v) - V.row(f)).squaredNorm());
    if (d > best_d) {
      best_d = d;
      best = vi;
    }
  }
  if (best < 0) throw Error("the model has no free vertex");
  return best;
}

PressedPatchStudy study_pressed_patch(std::shared_ptr<const GreensOperator> model, const PressedPatchOptions& options,
                                      std::shared_ptr<const GreensOperator> reference) {
  if (!reference) reference = model;
  if (reference->num_vertices() != model->num_vertices())
    throw Error(fmt::format("the reference model has {} vertices, the model {}", reference->num_vertices(),
                            model->num_vertices()));
  if (options.frames < 2) throw UsageError("the pressed patch needs at least 2 frames");
  if (options.patch_vertices < 1) throw UsageError("the pressed patch needs at least 1 vertex");
  if (!(options.depth > 0)) throw UsageError("the tool depth must be > 0");
  PressedPatchStudy out;
  out.centre = options.centre >= 0 ? options.centre : farthest_from_support(*model);
  if (out.centre >= model->num_vertices() || model->is_fixed(out.centre) || !model->has_column(out.centre))
    throw Error(fmt::format("the patch centre {} is not a free vertex with a GF column", out.centre));
  const std::vector<std::int32_t> patch = nearest_free(*model, out.centre, options.patch_vertices);
  const MatrixX3d& V = model->mesh().V;

  SimulatorOptions so;
  so.capacitance.cache_bytes = static_cast<std::int64_t>(options.cache_mb * 1024 * 1024);
  so.flops_per_us = options.flops_per_us;
  Simulator degraded(model, so), fine(reference, so);
  degraded.set_degradation(options.degradation);
  degraded.set_budget(options.budget_us);
  const Eigen::Vector3d n = degraded.vertex_normals().row(out.centre).transpose();
  const Eigen::Vector3d lo = V.colwise().minCoeff().transpose(), hi = V.colwise().maxCoeff().transpose();
  out.depth = options.depth * (hi - lo).norm();
  std::vector<double> r2(patch.size());
  for (std::size_t i = 0; i < patch.size(); ++i) r2[i] = (V.row(patch[i]) - V.row(out.centre)).squaredNorm();
  const double a2_max = std::max(r2.back(), 1e-300) * (1 + 1e-12);  // every patch vertex is in at the last frame
  out.patch_radius = std::sqrt(a2_max);
  const double tool_radius = a2_max / (2 * out.depth);

  LevelBlend blend(options.blend_frames);
  std::vector<Eigen::MatrixXd> u_frames, ref_frames;
  std::vector<Eigen::Vector3d> f_frames, fref_frames;
  SolveReport previous;
  for (int t = 1; t <= options.frames; ++t) {
    const double a2 = a2_max * static_cast<double>(t) / options.frames;
    std::int64_t asked = 0;
    for (std::size_t i = 0; i < patch.size() && r2[i] <= a2; ++i, ++asked) {
      const Eigen::Vector3d u = -(a2 - r2[i]) / (2 * tool_radius) * n;
      degraded.displace(patch[i], u);
      fine.displace(patch[i], u);
    }
    const SolveReport r = degraded.solve();
    const SolveReport rf = fine.solve();
    PressedPatchFrame f;
    f.level = r.level;
    f.degraded = r.degraded;
    f.over_budget = r.over_budget;
    f.asked = asked;
    f.constraints = r.constraints;
    f.coarsened = r.coarsened;
    f.microseconds = r.microseconds;
    f.predicted_us = r.predicted_us;
    Eigen::MatrixXd u = degraded.displacements();
    Eigen::Vector3d force = r.force;
    const bool switched = t > 1 && level_switched(previous, r);
    if (switched) ++out.level_switches;
    previous = r;
    blend.apply(switched, u, force, [&](const Eigen::MatrixXd& field) { return degraded.reproduce(field); });
    u_frames.push_back(std::move(u));
    f_frames.push_back(force);
    ref_frames.push_back(fine.displacements());
    fref_frames.push_back(rf.force);
    out.frames.push_back(f);
  }
  for (std::size_t t = 0; t < out.frames.size(); ++t) {
    out.peak_displacement = std::max(out.peak_displacement, ref_frames[t].rowwise().norm().maxCoeff());
    out.peak_force = std::max(out.peak_force, fref_frames[t].norm());
  }
  const double su = out.peak_displacement > 0 ? out.peak_displacement : 1, sf = out.peak_force > 0 ? out.peak_force : 1;
  double total_us = 0;
  for (std::size_t t = 0; t < out.frames.size(); ++t) {
    PressedPatchFrame& f = out.frames[t];
    f.error_u = (u_frames[t] - ref_frames[t]).rowwise().norm().maxCoeff() / su;
    f.error_f = (f_frames[t] - fref_frames[t]).norm() / sf;
    if (t > 0) {
      f.pop_u =
          ((u_frames[t] - u_frames[t - 1]) - (ref_frames[t] - ref_frames[t - 1])).rowwise().norm().maxCoeff() / su;
      f.pop_f = ((f_frames[t] - f_frames[t - 1]) - (fref_frames[t] - fref_frames[t - 1])).norm() / sf;
    }
    out.max_error_u = std::max(out.max_error_u, f.error_u);
    out.max_error_f = std::max(out.max_error_f, f.error_f);
    out.max_pop_u = std::max(out.max_pop_u, f.pop_u);
    out.max_pop_f = std::max(out.max_pop_f, f.pop_f);
    total_us += f.microseconds;
    out.max_us = std::max(out.max_us, f.microseconds);
    if (t > 0) out.max_us_after_first = std::max(out.max_us_after_first, f.microseconds);
  }
  out.mean_us = total_us / static_cast<double>(out.frames.size());
  return out;
}

std::vector<LevelFactorisation> time_factorisation_by_level(const GreensOperator& model, std::int32_t centre,
                                                            std::int64_t finest_vertices, int repeats) {
  const std::vector<std::int32_t> region = nearest_free(model, centre, finest_vertices);
  if (region.empty()) throw Error("the model has no free vertex");
  const MatrixX3d& V = model.mesh().V;
  const double radius2 = (V.row(region.back()) - V.row(centre)).squaredNorm() * (1 + 1e-12);
  CapacitanceOptions co;
  co.cache_bytes = 0;
  co.max_condition = std::numeric_limits<double>::infinity();  // time every level, regular or not
  std::vector<LevelFactorisation> out;
  for (int l = 0; l <= model.mesh().levels; ++l) {
    if (!model.has_level(l)) continue;
    std::vector<Constraint> set;
    for (std::int64_t v = 0; v < model.mesh().level_count[static_cast<std::size_t>(l)]; ++v) {
      const auto vi = static_cast<std::int32_t>(v);
      if (model.is_fixed(vi) || !model.has_column(vi, l) || (V.row(v) - V.row(centre)).squaredNorm() > radius2)
        continue;
      Constraint c;
      c.vertex = vi;
      c.level = l;
      set.push_back(c);
    }
    if (set.empty()) continue;
    LevelFactorisation f;
    f.level = l;
    f.vertices = static_cast<std::int64_t>(set.size());
    f.microseconds = std::numeric_limits<double>::infinity();
    for (int rep = 0; rep < std::max(repeats, 1); ++rep) {
      CapacitanceMatrix C(model, co);
      const auto t0 = std::chrono::steady_clock::now();
      try {
        C.refactor(set);
      } catch (const Error&) {
        f.condition = std::numeric_limits<double>::infinity();  // singular: NaN in the inverse
      }
      f.microseconds = std::min(
          f.microseconds, std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
      f.scalar_size = C.scalar_size() > 0 ? C.scalar_size() : 3 * f.vertices;
      if (C.scalar_size() > 0) f.condition = C.condition_1();
    }
    out.push_back(f);
  }
  return out;
}

}  // namespace gf
