// The capacitance matrix algorithm (dense and fast summation) against direct solves of the
// switched boundary value problem (docs/algorithms.md §5 "Exactness test", §8 last line), capacitance
// updates against refactoring, and frictionless contact.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <numeric>
#include <random>

#include "formats/greens_file.h"
#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/bem/bem_reference_solver.h"
#include "gf/core/error.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/models/compressed_models.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"
#include "sphere_models.h"

using namespace gf;

namespace {

struct Model {
  formats::MeshFile mesh;
  std::shared_ptr<formats::GreensFile> greens;
  std::shared_ptr<const DenseGreensOperator> dense;
  std::shared_ptr<const BemReferenceSolver> reference;
};

Model build_model(int levels) {
  Model out;
  const Material material{3.0, 0.28};
  const test::SphereModel& sphere = test::sphere_model(levels, material);
  out.mesh = sphere.mesh;
  out.greens = sphere.greens;
  out.dense = std::make_shared<DenseGreensOperator>(out.greens);
  out.reference = std::make_shared<BemReferenceSolver>(out.mesh.mesh.finest_mesh(), material);
  return out;
}

const Model& small_model() {  // 162 vertices
  static const Model m = build_model(2);
  return m;
}
const Model& medium_model() {  // 642 vertices
  static const Model m = build_model(3);
  return m;
}

double relative(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

// A random problem: `s` constrained vertices (about a third normal-only), tractions on 5 others, gravity.
void random_problem(Simulator& sim, int s, std::uint32_t seed) {
  const GreensOperator& op = sim.model();
  std::vector<std::int32_t> free = op.support().free_domain();
  std::mt19937 rng(seed);
  std::shuffle(free.begin(), free.end(), rng);
  std::uniform_real_distribution<double> u(-1, 1);
  const double size = sim.model_size();
  sim.clear();
  for (int i = 0; i < s; ++i) {
    const std::int32_t v = free[static_cast<std::size_t>(i)];
    if (i % 3 == 2)
      sim.constrain_normal(v, 0.01 * size * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng) + 2).normalized());
    else
      sim.displace(v, 0.01 * size * Eigen::Vector3d(u(rng), u(rng), u(rng)));
  }
  for (int i = s; i < s + 5 && i < static_cast<int>(free.size()); ++i)
    sim.set_traction(free[static_cast<std::size_t>(i)], 0.05 * Eigen::Vector3d(u(rng), u(rng), u(rng)));
  sim.set_body_force(Eigen::Vector3d(0.02, -0.01, -0.3));
}

}  // namespace

// Dense CMA = direct BEM solve of the switched problem, to round-off, for constraint sets of
// 1 to 200 vertices mixing full and normal-only constraints, with tractions and a body force.
TEST(Simulator, DenseEqualsTheReferenceSolve) {
  const Model& m = medium_model();
  Simulator cma(m.dense), direct(m.dense, m.reference);
  for (int s : {1, 2, 13, 60, 200}) {
    random_problem(cma, s, 100 + s);
    random_problem(direct, s, 100 + s);
    const SolveReport a = cma.solve(), b = direct.solve();
    EXPECT_EQ(a.constraints, s);
    EXPECT_LT(relative(cma.displacements(), direct.displacements()), 1e-9) << s;
    EXPECT_LT(relative(cma.tractions(), direct.tractions()), 1e-9) << s;
    EXPECT_LT((a.force - b.force).norm() / b.force.norm(), 1e-9) << s;
  }
}

// Fast summation on every block of the wavelet GFs (float64) = the dense CMA, for every scheme.
TEST(Simulator, FastSummationUnthresholdedEqualsTheReferenceSolve) {
  const Model& m = small_model();
  Simulator direct(m.dense, m.reference);
  for (WaveletScheme scheme : {WaveletScheme::linear, WaveletScheme::lifted_linear, WaveletScheme::butterfly,
                               WaveletScheme::lifted_butterfly}) {
    const formats::WaveletGreensFile w = wavelet_transform_model(*m.greens, {.scheme = scheme});
    Simulator fast(std::make_shared<WaveletGreensOperator>(w));
    for (int s : {1, 9, 40}) {
      random_problem(fast, s, 7 * s);
      random_problem(direct, s, 7 * s);
      const SolveReport a = fast.solve(), b = direct.solve();
      EXPECT_LT(relative(fast.displacements(), direct.displacements()), 1e-9) << to_string(scheme) << " s=" << s;
      EXPECT_LT(relative(fast.tractions(), direct.tractions()), 1e-9) << to_string(scheme) << " s=" << s;
      EXPECT_LT((a.force - b.force).norm() / b.force.norm(), 1e-9);
      // Selective evaluation at single vertices equals the whole field.
      const Eigen::MatrixXd all = fast.displacements();
      Simulator again(std::make_shared<WaveletGreensOperator>(w));
      random_problem(again, s, 7 * s);
      again.solve();
      for (std::int32_t v : {0, 17, 100, 161})
        EXPECT_LT((again.displacement(v) - all.row(v).transpose()).norm(), 1e-12 * all.norm());
    }
  }
}

// The CMA's displacement at a fully constrained vertex is the prescribed value (before the
// simulator overwrites it with the exact value) and its field elsewhere is continuous with it.
TEST(Simulator, SelectiveEvaluationMatchesTheWholeField) {
  const Model& m = small_model();
  Simulator a(m.dense), b(m.dense);
  random_problem(a, 10, 5);
  random_problem(b, 10, 5);
  a.solve();
  b.solve();
  const Eigen::MatrixXd all = a.displacements();
  std::vector<std::int32_t> some = {3, 50, 90, 120, 161};
  EXPECT_LT(relative(b.displacements(some), all(some, Eigen::all)), 1e-13);
  // Temporal coherence: a change of one traction updates the kept field incrementally; the
  // result equals a fresh simulator's.
  const std::int32_t v = m.mesh.support->free_domain()[40];
  a.set_traction(v, Eigen::Vector3d(0.1, 0.2, -0.3));
  a.solve();
  Simulator fresh(m.dense);
  random_problem(fresh, 10, 5);
  fresh.set_traction(v, Eigen::Vector3d(0.1, 0.2, -0.3));
  fresh.solve();
  EXPECT_LT(relative(a.displacements(), fresh.displacements()), 1e-12);
}

// Bordering and downdating the inverse agree with refactoring (docs/algorithms.md §5, "updating").
TEST(Capacitance, UpdatesAgreeWithRefactoring) {
  const Model& m = medium_model();
  std::vector<std::int32_t> free = m.mesh.support->free_domain();
  std::mt19937 rng(3);
  std::shuffle(free.begin(), free.end(), rng);
  CapacitanceOptions opt;
  opt.refactor_after = 1 << 30;  // updates only
  opt.cache_bytes = 0;
  CapacitanceMatrix updated(*m.dense, opt), fresh(*m.dense, opt);
  std::vector<Constraint> set;
  std::uniform_real_distribution<double> u(-1, 1);
  double worst = 0;
  for (int step = 0; step < 160; ++step) {
    const bool remove = set.size() > 20 && step % 3 == 0;
    if (remove) {
      const std::size_t i = static_cast<std::size_t>(rng() % set.size());
      updated.remove(set[i].vertex);
      set.erase(set.begin() + static_cast<std::ptrdiff_t>(i));
    } else {
      Constraint c;
      c.vertex = free[static_cast<std::size_t>(step)];
      c.normal_only = step % 4 == 1;
      if (c.normal_only) c.normal = Eigen::Vector3d(u(rng), u(rng), u(rng) + 2).normalized();
      updated.add(c);
      set.push_back(c);
    }
    if (step % 20 == 19 || step == 159) {
      fresh.refactor(updated.constraints());  // same order
      worst = std::max(worst, relative(updated.inverse(), fresh.inverse()));
      EXPECT_LT(relative(updated.inverse(), fresh.inverse()), 1e-12) << step;
    }
  }
  EXPECT_EQ(updated.counters().factorisations, 1);  // the empty set at construction
  EXPECT_GT(updated.counters().removals, 10);
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", worst);
  RecordProperty("worst_relative_difference", text);
}

// Several joins and leaves in one set() are one downdating and one bordering (rank-k updates, in
// blocks of at most kMaxBlock scalars): the inverse agrees with refactoring to 1e-12, as one-at-a-time updates do.
TEST(Capacitance, ManyChangesInOneSetAreBlockUpdatesThatAgreeWithRefactoring) {
  const Model& m = medium_model();
  const WaveletGreensOperator wavelet(wavelet_transform_model(*m.greens, {.scheme = WaveletScheme::lifted_linear}));
  double worst = 0;
  for (const GreensOperator* op :
       {static_cast<const GreensOperator*>(m.dense.get()), static_cast<const GreensOperator*>(&wavelet)}) {
    std::vector<std::int32_t> free = m.mesh.support->free_domain();
    std::mt19937 rng(5);
    std::shuffle(free.begin(), free.end(), rng);
    CapacitanceOptions opt;
    opt.refactor_after = 1 << 30;
    opt.cache_bytes = 0;
    CapacitanceMatrix updated(*op, opt), fresh(*op, opt);
    std::uniform_real_distribution<double> u(-1, 1);
    auto constraint = [&](std::size_t i) {
      Constraint c{free[i]};
      c.normal_only = i % 3 == 1;
      if (c.normal_only) c.normal = Eigen::Vector3d(u(rng), u(rng), u(rng) + 2).normalized();
      return c;
    };
    std::vector<Constraint> set;
    for (std::size_t i = 0; i < 40; ++i) set.push_back(constraint(i));
    updated.refactor(set);
    std::size_t next = 40;
    // Frames of 1 to 12 leaves and joins: 12 full joins are 36 scalars, two blocks.
    for (int frame = 0; frame < 12; ++frame) {
      const std::size_t leaves = 1 + static_cast<std::size_t>(frame) % 12, joins = 12 - static_cast<std::size_t>(frame);
      std::shuffle(set.begin(), set.end(), rng);
      set.resize(set.size() - leaves);
      for (std::size_t j = 0; j < joins; ++j) set.push_back(constraint(next++));
      const CapacitanceCounters before = updated.counters();
      updated.set(set);
      EXPECT_EQ(updated.counters().factorisations, before.factorisations) << op->kind() << " frame " << frame;
      EXPECT_EQ(updated.counters().removals - before.removals, static_cast<std::int64_t>(leaves));
      EXPECT_EQ(updated.counters().additions - before.additions, static_cast<std::int64_t>(joins));
      fresh.refactor(updated.constraints());  // same order
      worst = std::max(worst, relative(updated.inverse(), fresh.inverse()));
      EXPECT_LT(relative(updated.inverse(), fresh.inverse()), 1e-12) << op->kind() << " frame " << frame;
      // The node blocks of the joins (read a column at a time for all of them) are the GFs'.
      EXPECT_EQ(updated.matrix(), fresh.matrix()) << op->kind() << " frame " << frame;
    }
  }
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", worst);
  RecordProperty("worst_relative_difference", text);
}

// Each active-set round re-aims every contact normal, which changes every constraint: set() takes
// the node blocks of the vertices that stay from its last set instead of the GFs, on wavelet GFs
// too, and the result is bit for bit that of reading them afresh (the same blocks, copied).
TEST(Capacitance, ReAimedNormalsTakeTheirNodeBlocksFromTheLastSetBitForBit) {
  const Model& m = medium_model();
  const std::vector<std::int32_t> free = m.mesh.support->free_domain();
  const formats::WaveletGreensFile w = wavelet_transform_model(*m.greens, {.scheme = WaveletScheme::lifted_linear});
  const WaveletGreensOperator op(w);
  CapacitanceOptions opt;
  opt.cache_bytes = 0;
  CapacitanceMatrix kept(op, opt), fresh(op, opt);
  auto set_of = [&](double tilt, std::size_t first, std::size_t count) {
    std::vector<Constraint> set;
    for (std::size_t i = first; i < first + count; ++i)
      set.push_back(Constraint{free[i], true, Eigen::Vector3d(tilt * static_cast<double>(i % 5), 0.1, 1).normalized()});
    return set;
  };
  kept.set(set_of(0.1, 0, 30));
  for (int round = 1; round < 4; ++round) {
    const std::vector<Constraint> next = set_of(0.1 + 0.05 * round, static_cast<std::size_t>(round), 30);
    kept.set(next);  // every normal new, one vertex out and one in
    fresh.refactor(kept.constraints());
    EXPECT_EQ(kept.matrix(), fresh.matrix()) << "round " << round;
    EXPECT_EQ(kept.inverse(), fresh.inverse()) << "round " << round;
  }
}

TEST(Capacitance, CacheReturnsAFactorisationWhenASetComesBack) {
  const Model& m = small_model();
  const std::vector<std::int32_t> free = m.mesh.support->free_domain();
  CapacitanceMatrix cap(*m.dense);
  std::vector<Constraint> a, b;
  for (int i = 0; i < 30; ++i) a.push_back(Constraint{free[static_cast<std::size_t>(i)]});
  for (int i = 50; i < 90; ++i) b.push_back(Constraint{free[static_cast<std::size_t>(i)]});
  cap.set(a);
  const Eigen::MatrixXd inv_a = cap.inverse();
  cap.set(b);
  cap.set(a);
  EXPECT_EQ(cap.counters().cache_hits, 1);
  EXPECT_EQ(cap.counters().factorisations, 3);  // empty, a, b
  EXPECT_LT(relative(cap.inverse(), inv_a), 1e-15);
  // One vertex more: an update, not a refactorisation.
  a.push_back(Constraint{free[40]});
  cap.set(a);
  EXPECT_EQ(cap.counters().factorisations, 3);
  EXPECT_EQ(cap.counters().additions, 1);
}

// A removal moves the last constraint into the gap when it has as many rows (a symmetric
// permutation of C^-1, O(m k)), and keeps the order otherwise; either way C^-1 is that of the set in
// the order constraints() reports, to round-off.
TEST(Capacitance, RemovalMovesTheLastConstraintIntoTheGap) {
  const Model& m = small_model();
  const std::vector<std::int32_t> f = m.mesh.support->free_domain();
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.3, 1).normalized();
  CapacitanceMatrix cap(*m.dense), fresh(*m.dense);
  cap.refactor({Constraint{f[0]}, Constraint{f[5]}, Constraint{f[10]}, Constraint{f[15]}, Constraint{f[20], true, n}});
  cap.remove(f[5]);  // the last (normal) has 1 row, f[5] 3: the rest moves up
  ASSERT_EQ(cap.constraints().size(), 4u);
  EXPECT_EQ(cap.constraints()[1].vertex, f[10]);
  EXPECT_EQ(cap.constraints()[3].vertex, f[20]);
  cap.remove(f[20]);  // the last itself
  cap.remove(f[0]);   // the last (f[15], 3 rows) takes its place
  ASSERT_EQ(cap.constraints().size(), 2u);
  EXPECT_EQ(cap.constraints()[0].vertex, f[15]);
  EXPECT_EQ(cap.constraints()[1].vertex, f[10]);
  fresh.refactor(cap.constraints());
  EXPECT_LT(relative(cap.inverse(), fresh.inverse()), 1e-13);
  EXPECT_LT(relative(cap.matrix(), fresh.matrix()), 1e-15);
}

// reset_to_empty (the Simulator's warm-up): back to a new matrix's state, the cache empty, and
// the same route afterwards (a set that was cached is factorised again); refused with a set.
TEST(Capacitance, ResetToEmptyForgetsTheHistory) {
  const Model& m = small_model();
  const std::vector<std::int32_t> free = m.mesh.support->free_domain();
  CapacitanceMatrix cap(*m.dense);
  std::vector<Constraint> a;
  for (int i = 0; i < 20; ++i) a.push_back(Constraint{free[static_cast<std::size_t>(i)]});
  cap.set(a);
  EXPECT_THROW(cap.reset_to_empty(), Error);
  cap.set({});
  EXPECT_GT(cap.cached_bytes(), 0);
  cap.reset_to_empty();
  EXPECT_EQ(cap.cached_bytes(), 0);
  EXPECT_EQ(cap.counters().factorisations, 1);
  EXPECT_EQ(cap.counters().additions + cap.counters().removals + cap.counters().cache_hits, 0);
  cap.set(a);
  EXPECT_EQ(cap.counters().cache_hits, 0);
  CapacitanceMatrix fresh(*m.dense);
  fresh.set(a);
  EXPECT_EQ(cap.counters().factorisations, fresh.counters().factorisations);
  EXPECT_EQ(cap.inverse(), fresh.inverse());
}

TEST(Capacitance, RefusesBadSetsAndKeepsTheCurrentOne) {
  const Model& m = small_model();
  const std::vector<std::int32_t> free = m.mesh.support->free_domain();
  const std::vector<std::int32_t> fixed = m.mesh.support->fixed_domain();
  CapacitanceMatrix cap(*m.dense);
  cap.set({Constraint{free[0]}, Constraint{free[1]}});
  auto expect_error = [&](const std::vector<Constraint>& set, const std::string& needle) {
    try {
      cap.set(set);
      ADD_FAILURE() << "accepted: " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_EQ(cap.constraints().size(), 2u);
  };
  expect_error({Constraint{free[3]}, Constraint{free[3]}}, "constrained twice");
  expect_error({Constraint{fixed[0]}}, "fixed by the support");
  expect_error({Constraint{99999}}, "not in the mesh");
  expect_error({Constraint{free[4], true, Eigen::Vector3d(0, 0, 2)}}, "not a unit vector");
  // An ill-conditioned set: the condition limit says what the method can trust.
  CapacitanceOptions strict;
  strict.max_condition = 1.0;
  CapacitanceMatrix tight(*m.dense, strict);
  EXPECT_THROW(tight.set({Constraint{free[0]}, Constraint{free[1]}}), Error);
  EXPECT_EQ(tight.constraints().size(), 0u);
}

// Thresholded GFs: the solution error follows the GFs' error.
TEST(Simulator, ThresholdedErrorTracksTheGreensFunctionError) {
  const Model& m = medium_model();
  const formats::WaveletGreensFile w = wavelet_transform_model(*m.greens, {.scheme = WaveletScheme::lifted_linear});
  Simulator dense(m.dense);
  double previous = 0;
  for (double eps : {0.01, 0.05, 0.2}) {
    const formats::SparseGreensFile s = threshold_wavelet_model(w, {.epsilon = eps});
    Simulator fast(std::make_shared<WaveletGreensOperator>(s));
    random_problem(fast, 20, 11);
    random_problem(dense, 20, 11);
    fast.solve();
    dense.solve();
    const double err = relative(fast.displacements(), dense.displacements());
    const GreensFigures fig = compare_with_dense(formats::domain_wavelets(s), s.sparse, m.greens->xi,
                                                 free_columns(m.greens->column_vertices, *m.mesh.support));
    const double rms = fig.free_free.rms_error;
    std::printf("eps=%g solution error %.4g, GF rms error %.4g, compression %.3g\n", eps, err, rms,
                fig.free_free.compression());
    EXPECT_LT(err, 3 * rms + 1e-6) << eps;
    EXPECT_GT(err, previous) << eps;
    previous = err;
  }
}

// A plane pressed onto the top: no penetration, no tension, converged.
TEST(Contact, PlaneLeavesNoPenetrationAndNoTension) {
  const Model& m = medium_model();
  Simulator sim(m.dense);
  const double top = m.mesh.mesh.V.col(2).maxCoeff();
  Obstacle plane;
  plane.kind = Obstacle::Kind::plane;
  plane.center = Eigen::Vector3d(0, 0, top - 0.05);
  plane.normal = Eigen::Vector3d(0.1, 0, -1).normalized();  // the obstacle is above, pushing down
  sim.set_obstacle(plane);
  const SolveReport r = sim.solve();
  EXPECT_TRUE(r.contact_converged);
  EXPECT_GT(r.contact_vertices, 3);
  EXPECT_LE(r.max_penetration, 1e-6 * sim.model_size());
  for (std::int32_t v : sim.contact_vertices()) EXPECT_GE(plane.normal.dot(sim.traction(v)), -1e-9 * r.force.norm());
  EXPECT_LT(r.force.z(), 0);  // the obstacle pushes down
}

// A sphere pressed in deeper: the force grows monotonically and faster than linearly (the contact
// area grows, Hertz-like), the contact set grows, and nothing penetrates.
TEST(Contact, SphereIndentationStiffens) {
  const Model& m = medium_model();
  Simulator sim(m.dense);
  const double top = m.mesh.mesh.V.col(2).maxCoeff();
  const double R = 0.5;
  std::vector<double> force, depth;
  std::vector<std::int64_t> area;
  for (double d : {0.01, 0.02, 0.04, 0.06, 0.08}) {
    Obstacle s;
    s.kind = Obstacle::Kind::sphere;
    s.radius = R;
    s.center = Eigen::Vector3d(0, 0, top + R - d);
    sim.set_obstacle(s);
    const SolveReport r = sim.solve();
    EXPECT_TRUE(r.contact_converged) << d;
    EXPECT_LE(r.max_penetration, 1e-6 * sim.model_size()) << d;
    for (std::int32_t v : sim.contact_vertices()) {
      const Eigen::Vector3d x = m.mesh.mesh.V.row(v).transpose() + sim.displacement(v);
      const Eigen::Vector3d n = (x - s.center).normalized();
      EXPECT_GE(n.dot(sim.traction(v)), -1e-9 * r.force.norm());
    }
    force.push_back(-r.force.z());
    std::printf("sphere d=%g force=%.6g contacts=%lld iterations=%d penetration=%.3g us=%.1f\n", d, -r.force.z(),
                static_cast<long long>(r.contact_vertices), r.contact_iterations, r.max_penetration, r.microseconds);
    depth.push_back(d);
    area.push_back(r.contact_vertices);
  }
  for (std::size_t i = 1; i < force.size(); ++i) {
    EXPECT_GT(force[i], force[i - 1]);
    EXPECT_GE(area[i], area[i - 1]);
    // Secant stiffness grows: F/d increases with d.
    EXPECT_GT(force[i] / depth[i], force[i - 1] / depth[i - 1] * 0.999);
  }
  EXPECT_GT(area.back(), area.front());
  // Hertz: F = 4/3 E* sqrt(R_e) d^(3/2), E* = E / (1 - ν²), 1/R_e = 1/R + 1/R_body (the body is a
  // sphere of radius top about the origin). On this 642-vertex mesh (spacing ~0.09) only 7 vertices
  // touch at d = 0.04..0.08 (contact radius sqrt(R_e d) ~ 0.11-0.15), so 15% is the discretisation's
  // share; docs/hertz.md (scripts/hertz.py) measures the same curve over depth and resolution.
  const double E = 3.0, nu = 0.28, Re = 1.0 / (1.0 / R + 1.0 / top);
  for (std::size_t i = 2; i < force.size(); ++i) {
    const double hertz = 4.0 / 3.0 * E / (1 - nu * nu) * std::sqrt(Re) * std::pow(depth[i], 1.5);
    EXPECT_NEAR(force[i] / hertz, 1.0, 0.15) << depth[i];
  }
}

// The warm-up at construction (SimulatorOptions::warm_up) changes when costs are paid, never an
// answer: a long scripted session (one vertex in or out a step, past the capacitance matrix's
// refactor_after updates and the field sums' rebuild rule, with tractions and gravity, then a
// sphere pressed in and moved) gives bit-identical forces and displacements with and without it, on dense and on
// thresholded GFs.
TEST(Simulator, WarmUpLeavesEverySolveBitForBitAsWithout) {
  const Model& m = medium_model();
  const formats::WaveletGreensFile w = wavelet_transform_model(*m.greens, {});
  const std::shared_ptr<const GreensOperator> sparse =
      std::make_shared<WaveletGreensOperator>(threshold_wavelet_model(w, {.epsilon = 0.05}));
  for (const std::shared_ptr<const GreensOperator>& op : {std::shared_ptr<const GreensOperator>(m.dense), sparse}) {
    SimulatorOptions off;
    off.warm_up = false;
    Simulator a(op), b(op, off);
    const double top = m.mesh.mesh.V.col(2).maxCoeff();
    std::vector<std::int32_t> free = op->support().free_domain(), held;
    std::mt19937 rng(7);
    std::shuffle(free.begin(), free.end(), rng);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int step = 0; step < 150; ++step) {
      if (step == 0) {  // loads on the far end of the list; the set grows from empty by updates
        for (Simulator* sim : {&a, &b}) {
          for (std::size_t i = free.size() - 5; i < free.size(); ++i)
            sim->set_traction(free[i], Eigen::Vector3d(0.03, -0.02, 0.05 * static_cast<double>(i % 3)));
          sim->set_body_force(Eigen::Vector3d(0.02, -0.01, -0.3));
        }
      } else if (step < 130) {  // one vertex in or out a step: capacitance updates, incremental sums
        if (step % 3 == 2 && !held.empty()) {
          const std::int32_t v = held[static_cast<std::size_t>(rng() % held.size())];
          held.erase(std::find(held.begin(), held.end(), v));
          a.release(v);
          b.release(v);
        } else {
          const std::int32_t v = free[static_cast<std::size_t>(step)];
          const Eigen::Vector3d d = 0.01 * a.model_size() * Eigen::Vector3d(u(rng), u(rng), u(rng));
          held.push_back(v);
          a.displace(v, d);
          b.displace(v, d);
        }
      } else {
        Obstacle s;
        s.kind = Obstacle::Kind::sphere;
        s.radius = 0.5;
        s.center = Eigen::Vector3d(0.002 * (step - 130), 0, top + 0.5 - 0.01 - 0.002 * (step - 130));
        for (Simulator* sim : {&a, &b}) {
          if (step == 130) sim->clear();
          sim->set_obstacle(s);
        }
      }
      const SolveReport ra = a.solve(), rb = b.solve();
      ASSERT_EQ(ra.force, rb.force) << op->kind() << " step " << step;
      ASSERT_EQ(ra.contact_vertices, rb.contact_vertices) << step;
      ASSERT_EQ((a.displacements() - b.displacements()).cwiseAbs().maxCoeff(), 0.0) << op->kind() << " step " << step;
    }
  }
}

// The point probe: enters at the nearest vertex, pushes back, slides, leaves.
TEST(Contact, PointProbeProxy) {
  const Model& m = medium_model();
  Simulator sim(m.dense);
  const Eigen::MatrixXd& V = m.mesh.mesh.V;
  Eigen::Index top = 0;
  V.col(2).maxCoeff(&top);
  Obstacle p;
  p.kind = Obstacle::Kind::point;
  p.center = V.row(top).transpose() + Eigen::Vector3d(0, 0, 0.1);
  sim.set_obstacle(p);
  EXPECT_EQ(sim.solve().constraints, 0);
  EXPECT_EQ(sim.proxy_vertex(), -1);
  p.center = V.row(top).transpose() + Eigen::Vector3d(0, 0, -0.05);
  sim.set_obstacle(p);
  const SolveReport r = sim.solve();
  EXPECT_EQ(sim.proxy_vertex(), top);
  EXPECT_EQ(r.constraints, 1);
  EXPECT_LT(r.force.z(), 0);  // pushed down: the probe holds the vertex down
  EXPECT_LT((sim.proxy_position() - p.center).norm(), 1e-12);
  // Slide sideways under the surface: the proxy follows.
  p.center += Eigen::Vector3d(0.2, 0, 0);
  sim.set_obstacle(p);
  sim.solve();
  EXPECT_NE(sim.proxy_vertex(), top);
  // Leave.
  p.center.z() += 0.5;
  sim.set_obstacle(p);
  EXPECT_EQ(sim.solve().constraints, 0);
}

TEST(Simulator, BadInputIsRefusedAndTheStateSurvives) {
  const Model& m = small_model();
  Simulator sim(m.dense);
  const std::int32_t fixed = m.mesh.support->fixed_domain()[0];
  const std::int32_t free = m.mesh.support->free_domain()[0];
  EXPECT_THROW(sim.displace(fixed, Eigen::Vector3d::Zero()), Error);
  EXPECT_THROW(sim.displace(-1, Eigen::Vector3d::Zero()), Error);
  EXPECT_THROW(sim.set_traction(100000, Eigen::Vector3d::Zero()), Error);
  EXPECT_THROW(sim.set_traction(free, Eigen::Vector3d(NAN, 0, 0)), Error);
  EXPECT_THROW(sim.release(free), Error);
  Obstacle bad;
  bad.kind = Obstacle::Kind::sphere;
  bad.radius = -1;
  EXPECT_THROW(sim.set_obstacle(bad), Error);
  sim.displace(free, Eigen::Vector3d(0, 0, -0.01));
  EXPECT_EQ(sim.solve().constraints, 1);
}

// Level of detail: the field at the level-l vertices only, and the finest surface drawn from it.
TEST(Simulator, LevelOfDetail) {
  const Model& m = small_model();  // L = 2
  Simulator dense(m.dense);
  const formats::WaveletGreensFile w = wavelet_transform_model(*m.greens, {.scheme = WaveletScheme::linear});
  Simulator fast(std::make_shared<WaveletGreensOperator>(w));  // unlifted: coarse coefficients are samples
  random_problem(dense, 6, 21);
  random_problem(fast, 6, 21);
  dense.solve();
  fast.solve();
  const Eigen::MatrixXd& all = dense.displacements();
  for (int l = 0; l <= 2; ++l) {
    const std::int64_t nl = m.mesh.mesh.level_count[static_cast<std::size_t>(l)];
    EXPECT_LT(relative(dense.displacements_at_level(l), all.topRows(nl)), 1e-15) << l;
    EXPECT_LT(relative(fast.displacements_at_level(l), all.topRows(nl)), 1e-10) << l;
  }
  // Drawn at the finest level: exactly the rest positions plus the displacements.
  EXPECT_LT((dense.detail_positions(2) - (m.mesh.mesh.V + all)).norm(), 1e-15 * m.mesh.mesh.V.norm());
  // From level 1: the Loop-refined coarse displacements, close to the finest field.
  const double err = (dense.detail_positions(1) - (m.mesh.mesh.V + all)).norm() / all.norm();
  EXPECT_LT(err, 0.5);
  EXPECT_GT(err, 0.0);
  EXPECT_THROW(dense.displacements_at_level(3), Error);
}
