// A sphere pressed into a model and dragged across it: contact that changes every frame, the
// haptic loop's hardest case (issue "runtime at the hardware limit").
//
//   bench_drag [MODEL] [--frames N] [--csv FILE]
//
// MODEL: any GF file (by default the 642-vertex sphere at ε = 0.05, computed here; the figures the
// issue asks for are on the compressed dragon, models/dragon3.sparse.h5 of `make -f Makefile.models
// dragon3`). The sphere (radius GF_DRAG_RADIUS, default 0.1, times the bounding-box diagonal)
// moves in a straight line through the press vertex (press_vertex: the flattest region far from
// the support) along the model's longest extent in that vertex's tangent plane, GF_DRAG_LENGTH
// (default 0.2) diagonals long, in N frames (default 1000); at every frame its height is set so
// that it reaches GF_DRAG_DEPTH (default 0.02) diagonals below the rest surface.
//
// Each frame is solved twice on the same GFs:
//   - exactly: gf's Simulator (local contact, the active set of normal constraints; warm-started
//     from the last frame), then the whole field for display (the reconstruction);
//   - by the peer baseline, the way SOFA's haptics solve contact on a precomputed compliance
//     (LCPForceFeedback): the candidate vertices are those within the sphere inflated by half the
//     depth at rest, their normal compliance W_ij = n_i^T Ξ_ij n_j / E is read from the GFs, and
//     projected Gauss-Seidel solves the LCP W λ - a >= 0, λ >= 0, λ (W λ - a) = 0 from the last
//     frame's λ, for at most 100 sweeps, until no λ_i changes the normal displacement by more than
//     1e-3 of the depth, or 0.8 ms.
// Per frame (to --csv): contact vertices, active-set rounds, joins and leaves, solve µs and its
// parts (capacitance, the constraint solve, the field sum, the active set's checks), the
// reconstruction µs; the baseline's µs (compliance reading and iterations apart), sweeps, and its
// force and penetration error against the exact solution. The summary gives medians, the 99th
// percentile and the maximum, beside the bounds measured in this run (hardware_bounds.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iterator>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include <fmt/core.h>

#include "bench_models.h"
#include "formats/wavelet_greens_file.h"
#include "gf/core/error.h"
#include "gf/models/compressed_models.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"
#include "hardware_bounds.h"

namespace {

using Clock = std::chrono::steady_clock;
double us_since(Clock::time_point t0) { return std::chrono::duration<double, std::micro>(Clock::now() - t0).count(); }

double env_number(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::atof(v) : fallback;
}

// Where the sphere presses: the free vertex (with a column, in the half of the free vertices
// farthest from the support's centroid) with the most vertices within `reach` whose normals are
// within 25 degrees of its own: the flattest, densest-sampled open region, where a sphere touches
// many vertices at once (the top of a scan is often a spike or a ridge).
std::int32_t press_vertex(const gf::GreensOperator& op, const Eigen::MatrixXd& normals, double reach) {
  const auto& V = op.mesh().V;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  std::int64_t k = 0;
  for (Eigen::Index v = 0; v < V.rows(); ++v)
    if (op.is_fixed(static_cast<std::int32_t>(v))) {
      c += V.row(v).transpose();
      ++k;
    }
  c /= static_cast<double>(std::max<std::int64_t>(k, 1));
  std::vector<std::pair<double, std::int32_t>> by_distance;
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    const std::int32_t vi = static_cast<std::int32_t>(v);
    if (!op.is_fixed(vi) && op.has_column(vi)) by_distance.push_back({(V.row(v).transpose() - c).norm(), vi});
  }
  std::sort(by_distance.begin(), by_distance.end(), std::greater<>());
  by_distance.resize(std::max<std::size_t>(1, by_distance.size() / 2));
  const double cos25 = std::cos(25.0 * M_PI / 180.0);
  std::int32_t best = by_distance.front().second;
  std::int64_t best_count = -1;
  for (std::size_t i = 0; i < by_distance.size(); i += 7) {  // a sample: O(n^2 / 7) distance checks
    const std::int32_t v = by_distance[i].second;
    std::int64_t count = 0;
    for (Eigen::Index w = 0; w < V.rows(); ++w)
      if ((V.row(w) - V.row(v)).squaredNorm() < reach * reach && normals.row(w).dot(normals.row(v)) > cos25) ++count;
    if (count > best_count) {
      best_count = count;
      best = v;
    }
  }
  return best;
}

// The sphere centres: a straight path through `start` along the model's longest extent in its
// tangent plane, `length` long; each centre at the height where the sphere reaches `depth` below
// the rest surface there (bisection on the deepest rest penetration among the vertices facing it).
std::vector<Eigen::Vector3d> drag_path(const gf::GreensOperator& op, const Eigen::MatrixXd& normals, std::int32_t start,
                                       double radius, double depth, double length, int frames) {
  const auto& V = op.mesh().V;
  const Eigen::Vector3d X = V.row(start).transpose(), n = normals.row(start).transpose();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  const Eigen::Vector3d mean = V.colwise().mean().transpose();
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    Eigen::Vector3d d = V.row(v).transpose() - mean;
    d -= n * n.dot(d);
    cov += d * d.transpose();
  }
  Eigen::Vector3d e = n.unitOrthogonal();
  for (int it = 0; it < 50; ++it) {
    e = cov * e;
    e -= n * n.dot(e);
    e.normalize();
  }
  auto deepest = [&](const Eigen::Vector3d& centre) {
    double pen = -1e300;
    for (Eigen::Index v = 0; v < V.rows(); ++v)
      if (normals.row(v).dot(n) > 0) pen = std::max(pen, radius - (V.row(v).transpose() - centre).norm());
    return pen;
  };
  std::vector<Eigen::Vector3d> centres;
  for (int f = 0; f < frames; ++f) {
    const double t = frames > 1 ? static_cast<double>(f) / (frames - 1) - 0.5 : 0.0;
    const Eigen::Vector3d p = X + length * t * e;
    double lo = -2 * radius, hi = 2 * radius + length;  // heights of the centre above p + R n
    for (int it = 0; it < 60; ++it) {
      const double h = 0.5 * (lo + hi);
      (deepest(p + (radius + h) * n) > depth ? lo : hi) = h;
    }
    centres.push_back(p + (radius + hi) * n);
  }
  return centres;
}

// The peer baseline's state across frames: λ by vertex (the warm start).
struct Baseline {
  std::unordered_map<std::int32_t, double> last;
  std::unique_ptr<gf::GreensOperator::ColumnScratch> scratch;
};

struct BaselineFrame {
  double assembly_us = 0, iterations_us = 0;
  int sweeps = 0;
  bool converged = false;
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  double max_penetration = 0;
  std::size_t candidates = 0;
};

BaselineFrame solve_baseline(const gf::GreensOperator& op, Baseline& state, const Eigen::Vector3d& centre,
                             double radius, double depth) {
  BaselineFrame out;
  const auto& V = op.mesh().V;
  const double E = op.youngs_modulus();
  auto t0 = Clock::now();
  // Candidates: free vertices with a column within the sphere inflated by depth / 2 (the alarm distance).
  std::vector<std::int32_t> cand;
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    const std::int32_t vi = static_cast<std::int32_t>(v);
    if (op.is_fixed(vi) || !op.has_column(vi)) continue;
    if ((V.row(v).transpose() - centre).norm() < radius + 0.5 * depth) cand.push_back(vi);
  }
  const std::size_t c = cand.size();
  out.candidates = c;
  Eigen::MatrixXd normal(3, static_cast<Eigen::Index>(c));
  Eigen::VectorXd a(static_cast<Eigen::Index>(c));
  for (std::size_t i = 0; i < c; ++i) {
    const Eigen::Vector3d d = V.row(cand[i]).transpose() - centre;
    normal.col(static_cast<Eigen::Index>(i)) = d.normalized();
    a[static_cast<Eigen::Index>(i)] = radius - d.norm();  // normal displacement that clears the sphere
  }
  // The compliance: the GF blocks of every candidate pair, projected on the normals.
  Eigen::MatrixXd blocks(3 * static_cast<Eigen::Index>(c), 3 * static_cast<Eigen::Index>(c));
  for (std::size_t j = 0; j < c; ++j)
    op.column_blocks_with(state.scratch.get(), cand[j], cand, blocks.middleCols(3 * static_cast<Eigen::Index>(j), 3),
                          -1);
  Eigen::MatrixXd W(static_cast<Eigen::Index>(c), static_cast<Eigen::Index>(c));
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(c); ++j)
    for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(c); ++i)
      W(i, j) = normal.col(i).dot(blocks.block<3, 3>(3 * i, 3 * j) * normal.col(j)) / E;
  out.assembly_us = us_since(t0);
  t0 = Clock::now();
  Eigen::VectorXd lambda(static_cast<Eigen::Index>(c));
  for (std::size_t i = 0; i < c; ++i) {
    auto it = state.last.find(cand[i]);
    lambda[static_cast<Eigen::Index>(i)] = it == state.last.end() ? 0.0 : it->second;
  }
  const double tol = 1e-3 * depth;
  for (out.sweeps = 0; out.sweeps < 100;) {
    double change = 0;
    for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(c); ++i) {
      const double r = W.col(i).dot(lambda) - a[i];  // W symmetric up to the GFs' asymmetry: row i by column
      const double next = std::max(0.0, lambda[i] - r / W(i, i));
      change = std::max(change, std::abs(next - lambda[i]) * W(i, i));
      lambda[i] = next;
    }
    ++out.sweeps;
    if (change <= tol) {
      out.converged = true;
      break;
    }
    if (us_since(t0) > 800) break;
  }
  out.iterations_us = us_since(t0);
  state.last.clear();
  for (std::size_t i = 0; i < c; ++i)
    if (lambda[static_cast<Eigen::Index>(i)] > 0) state.last[cand[i]] = lambda[static_cast<Eigen::Index>(i)];
  // Its force and the penetration it leaves (the candidates' displaced positions against the sphere).
  for (std::size_t j = 0; j < c; ++j)
    out.force +=
        op.nodal_area()[cand[j]] * lambda[static_cast<Eigen::Index>(j)] * normal.col(static_cast<Eigen::Index>(j));
  for (std::size_t i = 0; i < c; ++i) {
    Eigen::Vector3d u = Eigen::Vector3d::Zero();
    for (std::size_t j = 0; j < c; ++j)
      u += blocks.block<3, 3>(3 * static_cast<Eigen::Index>(i), 3 * static_cast<Eigen::Index>(j)) *
           normal.col(static_cast<Eigen::Index>(j)) * (lambda[static_cast<Eigen::Index>(j)] / E);
    const double gap = (V.row(cand[i]).transpose() + u - centre).norm() - radius;
    out.max_penetration = std::max(out.max_penetration, -gap);
  }
  return out;
}

struct Stats {
  double median = 0, p99 = 0, max = 0, mean = 0;
};
Stats stats(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.median = v[v.size() / 2];
  s.p99 = v[std::min(v.size() - 1, static_cast<std::size_t>(0.99 * static_cast<double>(v.size())))];
  s.max = v.back();
  for (double x : v) s.mean += x;
  s.mean /= static_cast<double>(v.size());
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::string path, csv;
  int frames = 1000;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--frames" && i + 1 < argc)
      frames = std::atoi(argv[++i]);
    else if (a == "--csv" && i + 1 < argc)
      csv = argv[++i];
    else if (a == "--help" || a == "-h") {
      std::printf("usage: bench_drag [MODEL] [--frames N] [--csv FILE]\n");
      return 0;
    } else if (!a.empty() && a[0] != '-')
      path = a;
    else {
      std::fprintf(stderr, "bench_drag: unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  if (frames < 1) {
    std::fprintf(stderr, "bench_drag: --frames must be at least 1\n");
    return 2;
  }
  try {
    std::shared_ptr<const gf::GreensOperator> op;
    std::string name = path;
    if (path.empty()) {
      const gf::formats::GreensFile dense = gf::bench::sphere642(0.15);
      const gf::formats::WaveletGreensFile w = gf::wavelet_transform_model(dense, {});
      op = std::make_shared<gf::WaveletGreensOperator>(gf::threshold_wavelet_model(w, {.epsilon = 0.05}));
      name = "sphere642 at eps 0.05 (computed here)";
    } else {
      op = gf::load_greens_operator(path);
    }
    gf::SimulatorOptions options;
    options.local_contact = true;
    gf::Simulator sim(op, options);
    const double size = sim.model_size();
    const double radius = env_number("GF_DRAG_RADIUS", 0.1) * size, depth = env_number("GF_DRAG_DEPTH", 0.02) * size;
    const double length = env_number("GF_DRAG_LENGTH", 0.2) * size;
    const std::int32_t start = press_vertex(*op, sim.vertex_normals(), std::sqrt(2 * radius * depth));
    const std::vector<Eigen::Vector3d> centres =
        drag_path(*op, sim.vertex_normals(), start, radius, depth, length, frames);
    Baseline baseline;
    baseline.scratch = op->column_scratch();

    std::FILE* out = nullptr;
    if (!csv.empty()) {
      out = std::fopen(csv.c_str(), "w");
      if (!out) throw gf::Error(fmt::format("{}: cannot open for writing", csv));
      std::fprintf(out,
                   "frame,contacts,rounds,joins,leaves,capacitance_updates,factorisations,solve_us,capacitance_us,"
                   "constraint_solve_us,"
                   "field_us,reconstruction_us,max_penetration,baseline_candidates,baseline_assembly_us,"
                   "baseline_iterations_us,baseline_sweeps,baseline_converged,baseline_force_error,"
                   "baseline_max_penetration\n");
    }
    std::vector<double> solve_us, cap_us, cs_us, field_us, recon_us, contacts, rounds, changes, per_change, base_us,
        base_asm_us, base_it_us, base_force_err, base_pen, exact_pen, sweeps, candidates;
    int refused = 0, over_1ms = 0, over_1ms_200 = 0, frames_200 = 0, base_unconverged = 0, factorisations = 0;
    gf::CapacitanceCounters prev = sim.solve().capacitance;  // no obstacle yet: the empty set
    std::vector<std::int32_t> previous_contacts;
    double total_updates = 0;
    for (int f = 0; f < frames; ++f) {
      gf::Obstacle sphere;
      sphere.kind = gf::Obstacle::Kind::sphere;
      sphere.center = centres[static_cast<std::size_t>(f)];
      sphere.radius = radius;
      sim.set_obstacle(sphere);
      gf::SolveReport r;
      try {
        r = sim.solve();
      } catch (const gf::Error& e) {
        ++refused;
        std::fprintf(stderr, "frame %d refused: %s\n", f, e.what());
        continue;
      }
      const auto t0 = Clock::now();
      const Eigen::MatrixXd& u = sim.displacements();
      const double recon = us_since(t0);
      (void)u;
      // Joins and leaves of the contact set since the last frame; the capacitance matrix's own
      // updates and factorisations (each active-set round re-aims every contact normal, which changes
      // the constraint, so a round changes more than the set does).
      std::vector<std::int32_t> now = sim.contact_vertices();
      std::sort(now.begin(), now.end());
      std::vector<std::int32_t> diff;
      std::set_difference(now.begin(), now.end(), previous_contacts.begin(), previous_contacts.end(),
                          std::back_inserter(diff));
      const std::int64_t joins = static_cast<std::int64_t>(diff.size());
      diff.clear();
      std::set_difference(previous_contacts.begin(), previous_contacts.end(), now.begin(), now.end(),
                          std::back_inserter(diff));
      const std::int64_t leaves = static_cast<std::int64_t>(diff.size());
      previous_contacts = std::move(now);
      const std::int64_t updates = r.capacitance.additions - prev.additions + r.capacitance.removals - prev.removals;
      const int refactored = static_cast<int>(r.capacitance.factorisations - prev.factorisations);
      factorisations += refactored;
      prev = r.capacitance;
      const BaselineFrame b = solve_baseline(*op, baseline, sphere.center, radius, depth);
      const double force_err = (b.force - r.force).norm() / std::max(r.force.norm(), 1e-300);
      solve_us.push_back(r.microseconds);
      cap_us.push_back(r.capacitance_us);
      cs_us.push_back(r.constraint_solve_us);
      field_us.push_back(r.field_us);
      recon_us.push_back(recon);
      contacts.push_back(static_cast<double>(r.contact_vertices));
      rounds.push_back(r.contact_iterations);
      changes.push_back(static_cast<double>(joins + leaves));
      total_updates += static_cast<double>(updates);
      if (updates > 0 && refactored == 0) per_change.push_back(r.capacitance_us / static_cast<double>(updates));
      exact_pen.push_back(r.max_penetration / depth);
      base_us.push_back(b.assembly_us + b.iterations_us);
      base_asm_us.push_back(b.assembly_us);
      base_it_us.push_back(b.iterations_us);
      base_force_err.push_back(force_err);
      base_pen.push_back(b.max_penetration / depth);
      sweeps.push_back(b.sweeps);
      candidates.push_back(static_cast<double>(b.candidates));
      if (!b.converged) ++base_unconverged;
      if (r.microseconds > 1000) ++over_1ms;
      if (r.contact_vertices <= 200) {
        ++frames_200;
        if (r.microseconds > 1000) ++over_1ms_200;
      }
      if (out)
        std::fprintf(out, "%d,%lld,%d,%lld,%lld,%lld,%d,%.4g,%.4g,%.4g,%.4g,%.4g,%.4g,%zu,%.4g,%.4g,%d,%d,%.4g,%.4g\n",
                     f, static_cast<long long>(r.contact_vertices), r.contact_iterations, static_cast<long long>(joins),
                     static_cast<long long>(leaves), static_cast<long long>(updates), refactored, r.microseconds,
                     r.capacitance_us, r.constraint_solve_us, r.field_us, recon, r.max_penetration, b.candidates,
                     b.assembly_us, b.iterations_us, b.sweeps, b.converged ? 1 : 0, force_err, b.max_penetration);
    }
    if (out && std::fclose(out) != 0) throw gf::Error(fmt::format("{}: write failed", csv));

    const Stats s = stats(solve_us), c = stats(contacts);
    double total = 0, tcap = 0, tcs = 0, tfield = 0;
    for (std::size_t i = 0; i < solve_us.size(); ++i) {
      total += solve_us[i];
      tcap += cap_us[i];
      tcs += cs_us[i];
      tfield += field_us[i];
    }
    std::printf("drag on %s: %d frames (%d refused), sphere radius %.3g, depth %.3g (model diagonal %.3g)\n",
                name.c_str(), frames, refused, radius, depth, size);
    std::printf(
        "contact vertices: median %.0f, max %.0f; active-set rounds: median %.0f, max %.0f; joins + leaves "
        "per frame: median %.0f, max %.0f; capacitance updates %.0f and factorisations %d in all\n",
        c.median, c.max, stats(rounds).median, stats(rounds).max, stats(changes).median, stats(changes).max,
        total_updates, factorisations);
    std::printf(
        "exact solve: median %.4g us, p99 %.4g, max %.4g; over 1 ms: %d frames (%d of the %d with at most "
        "200 contact vertices); goals: every frame with <= 200 contacts under 1 ms, median under 300 us\n",
        s.median, s.p99, s.max, over_1ms, over_1ms_200, frames_200);
    std::printf(
        "  shares of the solve time: capacitance %.0f%%, constraint solve %.0f%%, field sum %.0f%%, the active set's "
        "checks with the field rows they read %.0f%%\n",
        100 * tcap / total, 100 * tcs / total, 100 * tfield / total, 100 * (total - tcap - tcs - tfield) / total);
    const Stats pc = stats(per_change);
    double total_rounds = 0;
    for (double x : rounds) total_rounds += x;
    if (per_change.empty())
      std::printf(
          "  capacitance per round: %.3g us (no frame was solved by updates alone: each round re-aims every "
          "contact normal, and a set that changed that much is refactored)\n",
          tcap / std::max(total_rounds, 1.0));
    else
      std::printf(
          "  capacitance per round: %.3g us; per update (a constraint in or out, frames without a "
          "factorisation): median %.3g us\n",
          tcap / std::max(total_rounds, 1.0), pc.median);
    std::printf("  reconstruction (the whole field, for display): median %.4g us, max %.4g\n", stats(recon_us).median,
                stats(recon_us).max);
    std::printf("  penetration left, in depths: max %.3g\n", stats(exact_pen).max);
    const Stats bs = stats(base_us);
    std::printf(
        "baseline (projected Gauss-Seidel on the compliance, SOFA LCPForceFeedback's method), %.0f candidate "
        "vertices (median): median %.4g us (compliance %.4g + sweeps %.4g), p99 %.4g, max %.4g; sweeps median "
        "%.0f, max %.0f; not converged in 100 sweeps or 0.8 ms: %d frames\n",
        stats(candidates).median, bs.median, stats(base_asm_us).median, stats(base_it_us).median, bs.p99, bs.max,
        stats(sweeps).median, stats(sweeps).max, base_unconverged);
    std::printf(
        "  force error against the exact solution: median %.3g, p99 %.3g, max %.3g; penetration left, in "
        "depths: median %.3g, max %.3g\n",
        stats(base_force_err).median, stats(base_force_err).p99, stats(base_force_err).max, stats(base_pen).median,
        stats(base_pen).max);
    // Bounds at the median contact count (normal constraints: m = contacts).
    const Eigen::Index m = std::max<Eigen::Index>(8, static_cast<Eigen::Index>(c.median));
    const gf::bench::Bounds b = gf::bench::measure_bounds(m);
    gf::bench::print_bounds(b);
    // A round's capacitance work is at least a factorisation of the contact set's m x m matrix.
    const double factor_bound = gf::CapacitanceMatrix::factor_flops(static_cast<double>(m)) / (b.getrf * 1e3);
    std::printf("  capacitance per round at m = %lld: %.3g us; its LU and inverse at dgetrf's rate: %.3g us (%.0f%%)\n",
                static_cast<long long>(m), tcap / std::max(total_rounds, 1.0), factor_bound,
                100 * factor_bound / std::max(tcap / std::max(total_rounds, 1.0), 1e-9));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_drag: %s\n", e.what());
    return 1;
  }
}
