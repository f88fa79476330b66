// Hierarchical constraints in the simulator (docs/algorithms.md §10, paper eq. 65-69): the CMA on the
// hierarchy equals a direct BEM solve of the same hierarchical boundary value problem, in which
// every constrained level-l vertex k carries the traction field g φ[l,k] with g unknown.
#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <random>

#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "gf/bem/bem_assembly.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/models/hierarchical_model.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/level_blend.h"
#include "gf/runtime/simulator.h"
#include "gf/studies/degradation_study.h"
#include "gf/wavelets/hierarchical_greens.h"
#include "sphere_models.h"

using namespace gf;

namespace {

struct Model {
  formats::MeshFile mesh;
  formats::GreensFile greens;
  Material material{2.5, 0.3};
};

const Model& model() {
  static const Model m = [] {
    Model out;
    const test::SphereModel& sphere = test::sphere_model(3, out.material);
    out.mesh = sphere.mesh;
    out.greens = *sphere.greens;
    return out;
  }();
  return m;
}

// Every level of the model's hierarchy stored dense (float64, unthresholded), built once.
std::shared_ptr<const DenseGreensOperator> dense_hierarchy() {
  static const auto op = std::make_shared<const DenseGreensOperator>(
      build_hierarchical_model(model().greens, "ico", {.filter = HierarchicalFilter::linear, .dense = true}));
  return op;
}

// The free vertices above z = 0.55 (73 of them): a large patch on top of the sphere.
std::vector<std::int32_t> top_patch() {
  const Model& m = model();
  const auto& V = m.mesh.mesh.V;
  std::vector<std::int32_t> patch;
  for (std::int64_t v = 0; v < V.rows(); ++v)
    if (!m.mesh.support->fixed[v] && V(v, 2) > 0.55) patch.push_back(static_cast<std::int32_t>(v));
  return patch;
}

struct HierConstraint {
  std::int32_t vertex;
  int level;
  Eigen::Vector3d u;
};

// Direct solve of H u = G p with p = Σ_i g_i φ[l_i, k_i] + p̄ (physical units).
void direct_solve(const Model& m, HierarchicalFilter filter, const std::vector<HierConstraint>& cs, std::int32_t loaded,
                  const Eigen::Vector3d& load, Eigen::MatrixXd& u, Eigen::MatrixXd& p) {
  const TriMesh mesh = m.mesh.mesh.finest_mesh();
  const std::int64_t n = mesh.num_vertices();
  const BemMatrices bem = assemble_bem_matrices(mesh, m.material);
  const Support& sup = *m.mesh.support;
  const HierarchicalBasis H(m.mesh.mesh, sup, filter);
  const std::vector<std::int32_t> free = sup.free_domain();
  std::vector<int> constrained(static_cast<std::size_t>(n), -1);
  for (std::size_t i = 0; i < cs.size(); ++i) constrained[cs[i].vertex] = static_cast<int>(i);
  // Unknown columns: u at free unconstrained vertices, p at fixed ones, g per constraint.
  Eigen::MatrixXd A(3 * n, 3 * n);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(3 * n);
  std::vector<std::pair<char, std::int32_t>> unknown;  // ('u', v), ('p', v), ('g', i)
  Eigen::Index col = 0;
  for (std::int64_t v = 0; v < n; ++v) {
    if (sup.fixed[v]) {
      A.middleCols<3>(col) = -bem.G.middleCols<3>(3 * v);
      unknown.push_back({'p', static_cast<std::int32_t>(v)});
    } else if (constrained[v] < 0) {
      A.middleCols<3>(col) = bem.H.middleCols<3>(3 * v);
      unknown.push_back({'u', static_cast<std::int32_t>(v)});
    } else {
      const HierConstraint& c = cs[static_cast<std::size_t>(constrained[v])];
      b.noalias() -= bem.H.middleCols<3>(3 * v) * c.u;
      // -G φ[l,k]: the traction field's columns, weighted by the basis function's nodal values.
      const Eigen::SparseMatrix<double> B = H.basis(c.level);
      const std::int64_t k = std::lower_bound(free.begin(), free.end(), c.vertex) - free.begin();
      Eigen::MatrixXd gcol = Eigen::MatrixXd::Zero(3 * n, 3);
      for (Eigen::SparseMatrix<double>::InnerIterator it(B, k); it; ++it)
        gcol.noalias() -= it.value() * bem.G.middleCols<3>(3 * static_cast<Eigen::Index>(free[it.row()]));
      A.middleCols<3>(col) = gcol;
      unknown.push_back({'g', constrained[v]});
    }
    col += 3;
  }
  b.noalias() += bem.G.middleCols<3>(3 * loaded) * load;
  const Eigen::VectorXd x = DenseLU(A).solve(b);
  u = Eigen::MatrixXd::Zero(n, 3);
  p = Eigen::MatrixXd::Zero(n, 3);
  p.row(loaded) = load.transpose();
  for (std::size_t j = 0; j < unknown.size(); ++j) {
    const Eigen::Vector3d xj = x.segment<3>(3 * static_cast<Eigen::Index>(j));
    const auto [kind, idx] = unknown[j];
    if (kind == 'u')
      u.row(idx) = xj.transpose();
    else if (kind == 'p')
      p.row(idx) = xj.transpose();
    else {
      const HierConstraint& c = cs[static_cast<std::size_t>(idx)];
      u.row(c.vertex) = c.u.transpose();
      const Eigen::SparseMatrix<double> B = H.basis(c.level);
      const std::int64_t k = std::lower_bound(free.begin(), free.end(), c.vertex) - free.begin();
      for (Eigen::SparseMatrix<double>::InnerIterator it(B, k); it; ++it)
        p.row(free[it.row()]) += it.value() * xj.transpose();
    }
  }
}

double relative(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).norm() / b.norm(); }

}  // namespace

TEST(HierarchicalSimulator, MixedLevelsEqualADirectSolveOfTheHierarchicalProblem) {
  const Model& m = model();
  for (HierarchicalFilter filter : {HierarchicalFilter::linear, HierarchicalFilter::butterfly}) {
    const formats::HierGreensFile h = build_hierarchical_model(m.greens, "ico", {.filter = filter, .dense = true});
    auto op = std::make_shared<DenseGreensOperator>(h);
    Simulator sim(op);
    // Constraints at levels 0, 1, 2 and 3 (finest), on free vertices of those levels near the top.
    std::vector<HierConstraint> cs;
    const auto& V = m.mesh.mesh.V;
    const auto& lc = m.mesh.mesh.level_count;
    for (int level = 0; level <= 3; ++level) {
      int taken = 0;
      for (std::int64_t v = level ? lc[level - 1] : 0; v < lc[level] && taken < 2; ++v)
        if (!m.mesh.support->fixed[v] && V(v, 2) > 0.2) {
          cs.push_back(
              {static_cast<std::int32_t>(v), level, Eigen::Vector3d(0.01 * level, -0.02, -0.03 + 0.005 * taken)});
          ++taken;
        }
    }
    ASSERT_EQ(cs.size(), 8u);
    for (const auto& c : cs) {
      sim.set_constraint_level(c.level);
      sim.displace(c.vertex, c.u);
    }
    std::int32_t loaded = -1;
    for (std::int64_t v = lc[3] - 1; v >= 0 && loaded < 0; --v)
      if (!m.mesh.support->fixed[v] && V(v, 2) < 0.1) loaded = static_cast<std::int32_t>(v);
    const Eigen::Vector3d load(0.05, 0.02, -0.04);
    sim.set_traction(loaded, load);
    const SolveReport r = sim.solve();
    EXPECT_EQ(r.constraints, 8);
    Eigen::MatrixXd u, p;
    direct_solve(m, filter, cs, loaded, load, u, p);
    EXPECT_LT(relative(sim.displacements(), u), 1e-9) << to_string(filter);
    EXPECT_LT(relative(sim.tractions(), p), 1e-9) << to_string(filter);
    // The force is Σ g_i ∫φ[l_i, k_i] = Σ_v a_v (p_v - p̄_v) over the free vertices.
    Eigen::Vector3d reaction = Eigen::Vector3d::Zero();
    const Eigen::MatrixXd P = sim.tractions();
    for (std::int64_t v = 0; v < P.rows(); ++v)
      if (!m.mesh.support->fixed[v])
        reaction += m.greens.nodal_area[v] * (P.row(v).transpose() - (v == loaded ? load : Eigen::Vector3d::Zero()));
    EXPECT_LT((r.force - reaction).norm(), 1e-9 * r.force.norm()) << to_string(filter);
  }
}

TEST(HierarchicalSimulator, CoarseConstraintsCutTheCapacitanceSize) {
  const Model& m = model();
  const auto op = dense_hierarchy();
  EXPECT_EQ(op->levels_text(), "0, 1, 2, 3");
  Simulator sim(op);
  EXPECT_THROW(sim.set_constraint_level(7), Error);
  sim.set_constraint_level(1);
  // A level-3 vertex is not a level-1 vertex.
  const std::int32_t fine = static_cast<std::int32_t>(m.mesh.mesh.level_count[2] + 5);
  try {
    sim.displace(fine, Eigen::Vector3d::Zero());
    ADD_FAILURE() << "accepted a fine vertex at level 1";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a level-1 vertex"), std::string::npos) << e.what();
  }
}

// Graceful degradation: a large patch at the finest level is over a small budget; the simulator
// moves it to coarser levels, predicts within the budget, and the solution stays close to the
// finest one (the popping: the jump when the level changes).
TEST(HierarchicalSimulator, DegradesToACoarserLevelUnderABudget) {
  const auto op = dense_hierarchy();
  const std::vector<std::int32_t> patch = top_patch();
  ASSERT_GT(patch.size(), 60u);
  auto press = [&](Simulator& sim, double depth) {
    for (std::int32_t v : patch) sim.displace(v, Eigen::Vector3d(0, 0, -depth));
  };
  Simulator fine(op), degraded(op);
  press(fine, 0.02);
  press(degraded, 0.02);
  const SolveReport rf = fine.solve();
  EXPECT_FALSE(rf.degraded);
  EXPECT_EQ(rf.level, 3);
  // A budget the finest patch cannot meet: the cost model says so and a coarser level is used.
  const double budget = 50;  // us; the finest patch (m = 3 x 73) predicts about 1 ms
  degraded.set_budget(budget);
  const SolveReport rd = degraded.solve();
  EXPECT_TRUE(rd.degraded);
  EXPECT_LT(rd.level, 3);
  EXPECT_LT(rd.constraints, rf.constraints);
  EXPECT_TRUE(rd.over_budget || rd.predicted_us <= budget);
  // Coarse constraints hold the coarse vertices; the force and the field stay close.
  const double force_jump = (rd.force - rf.force).norm() / rf.force.norm();
  const double field_jump = (degraded.displacements() - fine.displacements()).norm() / fine.displacements().norm();
  std::printf(
      "degradation: %lld -> %lld constraints, level %d, force jump %.3g, field jump %.3g, predicted %.1f us (budget "
      "%.1f)\n",
      static_cast<long long>(rf.constraints), static_cast<long long>(rd.constraints), rd.level, force_jump, field_jump,
      rd.predicted_us, budget);
  EXPECT_LT(field_jump, 0.5);
  // No budget again: back to the finest level, exactly the finest solution.
  degraded.set_budget(0);
  degraded.solve();
  EXPECT_LT((degraded.displacements() - fine.displacements()).norm(), 1e-12 * fine.displacements().norm());
}

// Graded degradation (beyond the paper): only part of an over-budget patch coarsens, as few
// constraints as the budget needs, the middle first (graded) or the outskirts first; the set
// still solves and holds its vertices.
TEST(HierarchicalSimulator, GradedDegradationCoarsensPartOfTheSet) {
  const Model& m = model();
  const auto op = dense_hierarchy();
  const auto& V = m.mesh.mesh.V;
  const std::vector<std::int32_t> patch = top_patch();
  SimulatorOptions so;
  so.flops_per_us = 2000;  // a fixed cost model: the same sets on every machine
  Simulator probe(op, so);
  probe.set_budget(1e12);  // predictions only
  for (std::int32_t v : patch) probe.displace(v, Eigen::Vector3d(0, 0, -0.02));
  const double budget = 0.5 * probe.solve().predicted_us;
  Simulator uniform(op, so), graded(op, so), outskirts(op, so), fine(op, so);
  graded.set_degradation(Degradation::graded);
  outskirts.set_degradation(Degradation::graded_outskirts);
  for (Simulator* s : {&uniform, &graded, &outskirts, &fine}) {
    for (std::int32_t v : patch) s->displace(v, Eigen::Vector3d(0, 0, -0.02));
    if (s != &fine) s->set_budget(budget);
  }
  const SolveReport ru = uniform.solve();
  fine.solve();
  ASSERT_TRUE(ru.degraded);
  EXPECT_EQ(ru.coarsened, ru.constraints);  // uniform moved every constraint
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (std::int32_t v : patch) centre += V.row(v).transpose();
  centre /= static_cast<double>(patch.size());
  const double fine_norm = fine.displacements().norm();
  const double eu = (uniform.displacements() - fine.displacements()).norm() / fine_norm;
  for (Simulator* s : {&graded, &outskirts}) {
    const SolveReport r = s->solve();
    ASSERT_TRUE(r.degraded);
    EXPECT_TRUE(r.over_budget || r.predicted_us <= budget * (1 + 1e-9));
    EXPECT_GT(r.coarsened, 0);
    EXPECT_LT(r.coarsened, r.constraints);  // only part of the set moved
    EXPECT_GT(r.constraints, ru.constraints);
    // Where the coarse constraints are: the middle (graded) or the outskirts.
    double fine_r = 0, coarse_r = 0;
    int fine_n = 0, coarse_n = 0;
    for (const Constraint& c : s->constrained()) {
      const double rr = (V.row(c.vertex).transpose() - centre).norm();
      if (c.level == 3)
        fine_r += rr, ++fine_n;
      else
        coarse_r += rr, ++coarse_n;
    }
    ASSERT_GT(fine_n, 0);
    ASSERT_GT(coarse_n, 0);
    if (s == &graded)
      EXPECT_LT(coarse_r / coarse_n, fine_r / fine_n);
    else
      EXPECT_GT(coarse_r / coarse_n, fine_r / fine_n);
    // It solves the set it chose: the constrained vertices sit where prescribed.
    for (const Constraint& c : s->constrained())
      EXPECT_LT((s->displacement(c.vertex) - Eigen::Vector3d(0, 0, -0.02)).norm(), 1e-10);
    const double e = (s->displacements() - fine.displacements()).norm() / fine_norm;
    std::printf("%s: %lld of %lld constraints coarsened (uniform %lld of %lld); field error %.3g (uniform %.3g)\n",
                s == &graded ? "graded" : "graded-outskirts", static_cast<long long>(r.coarsened),
                static_cast<long long>(r.constraints), static_cast<long long>(ru.coarsened),
                static_cast<long long>(ru.constraints), e, eu);
    EXPECT_LT(e, eu);
  }
}

// The popping of a growing pressed patch: graded degradation (the middle first) cuts the largest
// frame-to-frame jump and the error of the plain (uniform) switch (measured: 2.3x and 1.8x).
TEST(HierarchicalSimulator, GradedDegradationPopsLessThanTheUniformSwitch) {
  const auto op = dense_hierarchy();
  PressedPatchOptions o;
  o.patch_vertices = 90;
  o.frames = 24;
  o.depth = 0.01;
  o.budget_us = 1e12;     // predictions only, to size the budget below
  o.flops_per_us = 2000;  // a fixed cost model: the same levels on every machine
  const PressedPatchStudy none = study_pressed_patch(op, o);
  EXPECT_FALSE(none.frames.back().degraded);
  EXPECT_LT(none.max_error_u, 1e-12);
  EXPECT_LT(none.max_pop_u, 1e-12);
  double most = 0;
  for (const auto& f : none.frames) most = std::max(most, f.predicted_us);
  o.budget_us = most / 2;  // the patch outgrows the budget late in the run
  const PressedPatchStudy plain = study_pressed_patch(op, o);
  o.degradation = Degradation::graded;
  const PressedPatchStudy graded = study_pressed_patch(op, o);
  for (const auto* s : {&plain, &graded})
    std::printf("pressed patch: switches %d, max pop u %.4f f %.4f, max error u %.4f f %.4f, levels %d..%d\n",
                s->level_switches, s->max_pop_u, s->max_pop_f, s->max_error_u, s->max_error_f, s->frames.front().level,
                s->frames.back().level);
  ASSERT_GT(plain.level_switches, 0);
  ASSERT_TRUE(plain.frames.back().degraded);
  ASSERT_TRUE(graded.frames.back().degraded);
  EXPECT_GT(plain.max_pop_u, 0.05);
  EXPECT_LT(graded.max_pop_u, 0.5 * plain.max_pop_u);
  EXPECT_LT(graded.max_error_u,
            0.75 * plain.max_error_u);  // measured 0.55x: the rim it keeps fine is where most error is
  EXPECT_LT(graded.max_pop_f, 0.5 * plain.max_pop_f);
}

// Blending over a level switch: a fixed patch pressed steadily deeper, whose budget drops mid-run,
// switches level once; LevelBlend spreads that jump over the next frames, measured against the
// finest solution's own motion, without holding the motion back.
TEST(HierarchicalSimulator, BlendingSpreadsTheJumpOfALevelSwitch) {
  const Model& m = model();
  const auto op = dense_hierarchy();
  const auto& V = m.mesh.mesh.V;
  const std::vector<std::int32_t> patch = top_patch();
  ASSERT_GT(patch.size(), 60u);
  SimulatorOptions so;
  so.flops_per_us = 2000;
  const int frames = 14, drop = 6, K = 4;
  auto run = [&](int blend_frames, std::vector<Eigen::MatrixXd>& u, std::vector<Eigen::Vector3d>& f, bool budget) {
    Simulator sim(op, so);
    LevelBlend blend(blend_frames);
    SolveReport previous;
    for (int t = 0; t < frames; ++t) {
      for (std::int32_t v : patch) sim.displace(v, Eigen::Vector3d(0, 0, -0.002 * (t + 1) * (1 + V(v, 0))));
      if (budget && t == drop) sim.set_budget(1);  // nothing fine fits: the coarsest level
      const SolveReport r = sim.solve();
      Eigen::MatrixXd x = sim.displacements();
      Eigen::Vector3d force = r.force;
      blend.apply(t > 0 && level_switched(previous, r), x, force,
                  [&](const Eigen::MatrixXd& field) { return sim.reproduce(field); });
      previous = r;
      u.push_back(x);
      f.push_back(force);
    }
  };
  std::vector<Eigen::MatrixXd> uf, up, ub;
  std::vector<Eigen::Vector3d> ff, fp, fb;
  run(0, uf, ff, false);
  run(0, up, fp, true);
  run(K, ub, fb, true);
  const double scale = uf.back().rowwise().norm().maxCoeff(), fscale = ff.back().norm();
  auto pop = [&](const std::vector<Eigen::MatrixXd>& u, int t) {
    return ((u[t] - u[t - 1]) - (uf[t] - uf[t - 1])).rowwise().norm().maxCoeff() / scale;
  };
  auto fpop = [&](const std::vector<Eigen::Vector3d>& f, int t) {
    return ((f[t] - f[t - 1]) - (ff[t] - ff[t - 1])).norm() / fscale;
  };
  double plain_max = 0, blend_max = 0, plain_fmax = 0, blend_fmax = 0;
  for (int t = 1; t < frames; ++t) {
    plain_max = std::max(plain_max, pop(up, t));
    blend_max = std::max(blend_max, pop(ub, t));
    plain_fmax = std::max(plain_fmax, fpop(fp, t));
    blend_fmax = std::max(blend_fmax, fpop(fb, t));
  }
  std::printf("level switch at frame %d: max pop u %.4f plain, %.4f blended over %d frames; force %.4f, %.4f\n", drop,
              plain_max, blend_max, K, plain_fmax, blend_fmax);
  EXPECT_GT(plain_max, 0.02);
  // The jump is spread over K + 1 frames: each frame's pop is about 1/(K+1) of it.
  EXPECT_LT(blend_max, 0.35 * plain_max);
  EXPECT_LT(blend_fmax, 0.35 * plain_fmax);
  // Before the switch and K frames after it the blended run is the plain one.
  for (int t : {drop - 1, drop + K, frames - 1}) EXPECT_LT((ub[t] - up[t]).norm(), 1e-9 * up[t].norm()) << t;
}

TEST(HierarchicalSimulator, FactorisationCostFallsPerCoarserLevel) {
  const auto op = dense_hierarchy();
  const auto levels = time_factorisation_by_level(*op, farthest_from_support(*op), 200, 1);
  ASSERT_EQ(levels.size(), 4u);
  for (std::size_t l = 1; l < levels.size(); ++l) {
    EXPECT_GT(levels[l].vertices, 2 * levels[l - 1].vertices) << l;  // about 4x per level
    EXPECT_EQ(levels[l].scalar_size, 3 * levels[l].vertices);
    EXPECT_LT(levels[l].condition, 1e12);
  }
}

// With degradation on, a set the capacitance matrix refuses as singular (thresholded GFs cannot
// tell adjacent fine vertices apart) moves a level coarser until it solves, and says so; without
// a budget the refusal stands.
TEST(HierarchicalSimulator, DegradationCoarsensASingularSet) {
  const Model& m = model();
  const formats::HierGreensFile h =
      build_hierarchical_model(m.greens, "ico", {.filter = HierarchicalFilter::linear, .epsilon = 2.0});
  auto op = std::make_shared<WaveletGreensOperator>(h);
  const std::vector<std::int32_t> patch = top_patch();
  SimulatorOptions so;
  so.flops_per_us = 2000;
  Simulator plain(op, so), degrading(op, so);
  degrading.set_budget(1e12);  // every set fits: only the conditioning coarsens
  for (Simulator* s : {&plain, &degrading})
    for (std::int32_t v : patch) s->displace(v, Eigen::Vector3d(0, 0, -0.02));
  EXPECT_THROW(plain.solve(), Error);
  const SolveReport r = degrading.solve();
  EXPECT_TRUE(r.degraded);
  EXPECT_TRUE(r.ill_conditioned);
  EXPECT_LT(r.level, 3);
  EXPECT_TRUE(degrading.displacements().allFinite());
  for (const Constraint& c : degrading.constrained())
    EXPECT_LT((degrading.displacement(c.vertex) - Eigen::Vector3d(0, 0, -0.02)).norm(), 1e-9);
}
