// The RMS budget selection (gf/wavelets/coefficient_selection.h, docs/algorithms.md §7) on the tests'
// sphere (642 vertices, BEM GFs, lifted Linear wavelets), against the dense GFs and the paper's rule.
//
// Tolerances: the budget's search measures the RMS in float64 on the dropped blocks and accepts a cut
// whose RMS lies in [0.98 R, R] (BudgetOptions::tolerance); the stored blocks are float32 (relative
// round-off 6e-8, amplified by the inverse transform's modest norm at L = 3), so the RMS of the stored
// model differs from the search's by < 1e-6 relative: bounds are widened by 1e-5. The MAX bound is
// checked by reconstruction column by column during the search, so eq. 71 holds to the same round-off.
// GCC 12 reports false "may be used uninitialized" warnings inside Eigen's AVX-512 reductions.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/bem/bem_reference_solver.h"
#include "gf/core/error.h"
#include "gf/models/compressed_models.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"
#include "gf/wavelets/coefficient_selection.h"
#include "gf/wavelets/wavelet_greens.h"
#include "sphere_models.h"

using namespace gf;

namespace {

struct Fixture {
  const test::SphereModel* sphere = nullptr;
  formats::WaveletGreensFile wavelet;
  std::vector<bool> free_column;
};

const Fixture& sphere3() {
  static const Fixture f = [] {
    Fixture x;
    x.sphere = &test::sphere_model(3);
    x.wavelet = wavelet_transform_model(*x.sphere->greens, {.scheme = WaveletScheme::lifted_linear});
    x.free_column = free_columns(x.sphere->greens->column_vertices, *x.sphere->mesh.support);
    return x;
  }();
  return f;
}

GreensFigures figures(const formats::SparseGreensFile& s) {
  const Fixture& f = sphere3();
  return compare_with_dense(formats::domain_wavelets(s), s.sparse, f.sphere->greens->xi, f.free_column);
}

// The selection rules alone: without the near field, which gf-threshold adds after either rule
// (its blocks would blur what the rules keep; tests/runtime/test_solution_error.cpp tests it).
formats::SparseGreensFile budget(double R) {
  return threshold_wavelet_model(sphere3().wavelet,
                                 {.selection = Selection::budget, .rms_target = R, .near_field_rings = 0});
}
formats::SparseGreensFile paper(double eps) {
  return threshold_wavelet_model(sphere3().wavelet,
                                 {.selection = Selection::paper, .epsilon = eps, .near_field_rings = 0});
}

}  // namespace

// synthesis_norms = ||W^-1 e_i|| computed one unit vector at a time, and a finest-level detail of the
// unlifted Linear scheme is its own synthesis function (norm 1 exactly).
TEST(CoefficientSelection, SynthesisNormsAreThoseOfTheInverseTransform) {
  const Fixture& f = sphere3();
  for (WaveletScheme scheme : {WaveletScheme::linear, WaveletScheme::lifted_linear, WaveletScheme::lifted_butterfly}) {
    const SurfaceWaveletTransform W(f.sphere->mesh.mesh, f.sphere->mesh.support->free_domain(), scheme);
    const std::vector<double> w = synthesis_norms(W);
    ASSERT_EQ(static_cast<std::int64_t>(w.size()), W.size());
    for (std::int64_t i = 0; i < W.size(); i += 7) {
      Eigen::VectorXd x = Eigen::VectorXd::Zero(W.rows());
      x(3 * i + 1) = 1;  // component 1: the same scalar transform as component 0
      W.inverse(x);
      EXPECT_NEAR(w[static_cast<std::size_t>(i)], x.norm(), 1e-12 * x.norm()) << to_string(scheme) << " " << i;
      if (scheme == WaveletScheme::linear && W.level(i) == W.levels()) {
        EXPECT_EQ(w[static_cast<std::size_t>(i)], 1.0);
      }
    }
  }
}

// The budget reaches its RMS target (eq. 70 by reconstruction of the stored blocks) within the
// search's tolerance, and no column's largest block error exceeds the cap M (eq. 71).
TEST(CoefficientSelection, BudgetMeetsItsRmsTargetAndMaxCapOnTheSphere) {
  const Fixture& f = sphere3();
  const DomainWavelets W = formats::domain_wavelets(f.wavelet);
  for (double R : {0.01, 0.03, 0.1}) {
    BudgetSearch search;
    const SparseGreens S =
        select_budget(W, f.wavelet.greens.xi, f.wavelet.reference_max, f.free_column, {.rms_target = R}, &search);
    EXPECT_EQ(S.selection, Selection::budget);
    EXPECT_EQ(S.rms_target, R);
    EXPECT_GT(S.epsilon, 0) << R;
    const GreensFigures g = compare_with_dense(W, S, f.sphere->greens->xi, f.free_column);
    EXPECT_LE(g.free_free.rms_error, R * (1 + 1e-5)) << R;
    EXPECT_GE(g.free_free.rms_error, 0.98 * R * (1 - 1e-5)) << R;
    EXPECT_NEAR(g.free_free.rms_error, search.rms_error, 1e-5 * R) << R;
    EXPECT_GT(search.max_cap, 0) << R;
    EXPECT_LE(g.free_free.max_error, search.max_cap * (1 + 1e-5)) << R;
    std::printf(
        "R=%g: rms %.5g max %.5g (cap %.4g, paper eps %.4g) kept %lld compression %.4g cut %.4g, %d "
        "reconstructions\n",
        R, g.free_free.rms_error, g.free_free.max_error, search.max_cap, search.paper_epsilon,
        static_cast<long long>(g.free_free.kept_blocks), g.free_free.compression(), S.epsilon, search.reconstructions);
  }
}

// At the RMS the paper's rule reaches with ε = 0.05 and 0.2, the budget keeps fewer free-free blocks,
// and its MAX error grows by at most budget_max_ratio (plus the 2% to which the cap's search matches
// the paper's RMS: 1.5 in all). On the sphere every column responds alike, so the one global cut has
// little to redistribute: the gain is a few percent here (measured: 1.03x and 1.01x); on models whose
// responses differ across the surface it is larger (Rabbit 4: scripts/selection_table.py).
TEST(CoefficientSelection, BudgetKeepsFewerBlocksThanPaperAtEqualRms) {
  for (double eps : {0.05, 0.2}) {
    const GreensFigures p = figures(paper(eps));
    const GreensFigures b = figures(budget(p.free_free.rms_error));
    std::printf("eps=%g: paper rms %.5g kept %lld max %.4g; budget rms %.5g kept %lld max %.4g (%.3gx fewer)\n", eps,
                p.free_free.rms_error, static_cast<long long>(p.free_free.kept_blocks), p.free_free.max_error,
                b.free_free.rms_error, static_cast<long long>(b.free_free.kept_blocks), b.free_free.max_error,
                static_cast<double>(p.free_free.kept_blocks) / static_cast<double>(b.free_free.kept_blocks));
    EXPECT_LE(b.free_free.rms_error, p.free_free.rms_error * (1 + 1e-5));
    EXPECT_LT(b.free_free.kept_blocks, p.free_free.kept_blocks) << eps;
    EXPECT_LE(b.free_free.max_error, 1.5 * p.free_free.max_error) << eps;
  }
}

// R = 0 keeps every block of both domains, bit for bit the blocks of the paper's rule at ε = 0, so
// fast summation on it is the unthresholded model's up to float32 storage: against a direct solve of
// the switched problem, the float32 blocks (6e-8) amplified by the capacitance matrix's conditioning
// leave < 1e-5.
TEST(CoefficientSelection, ZeroTargetKeepsEveryBlock) {
  const Fixture& f = sphere3();
  const formats::SparseGreensFile b = budget(0), p = paper(0);
  const std::int64_t n = f.sphere->mesh.support->num_free(), c = static_cast<std::int64_t>(f.free_column.size());
  EXPECT_EQ(b.sparse.free.nnz(), n * c);
  EXPECT_EQ(b.sparse.fixed.nnz(), f.sphere->mesh.support->num_fixed() * c);
  EXPECT_EQ(b.sparse.epsilon, 0.0);
  EXPECT_EQ(b.sparse.free.row, p.sparse.free.row);
  EXPECT_EQ(b.sparse.free.blocks, p.sparse.free.blocks);
  EXPECT_EQ(b.sparse.fixed.blocks, p.sparse.fixed.blocks);

  auto reference = std::make_shared<BemReferenceSolver>(f.sphere->mesh.mesh.finest_mesh(), f.sphere->material);
  Simulator fast(std::make_shared<WaveletGreensOperator>(b)),
      direct(std::make_shared<DenseGreensOperator>(f.sphere->greens), reference);
  const std::vector<std::int32_t> free = f.sphere->mesh.support->free_domain();
  std::uniform_real_distribution<double> u(-1, 1);
  for (Simulator* sim : {&fast, &direct}) {
    std::mt19937 rng(5);  // the same problem for both
    for (int i = 0; i < 12; ++i)
      sim->displace(free[static_cast<std::size_t>(37 * i) % free.size()],
                    0.01 * sim->model_size() * Eigen::Vector3d(u(rng), u(rng), u(rng)));
  }
  fast.solve();
  direct.solve();
  const double err = (fast.displacements() - direct.displacements()).norm() / direct.displacements().norm();
  EXPECT_LT(err, 1e-5);
}

TEST(CoefficientSelection, RefusesTargetsOutsideZeroToOne) {
  for (double R : {-0.01, 1.0, 2.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    EXPECT_THROW(check_rms_target(R), UsageError) << R;
    EXPECT_THROW(budget(R), UsageError) << R;
  }
  EXPECT_NO_THROW(check_rms_target(0.0));
  EXPECT_NO_THROW(check_rms_target(0.999));
}

// --selection with --epsilon / --rms-target: the rule of the flag given; the flag of the other rule,
// both or neither are usage errors.
TEST(CoefficientSelection, FlagsResolveToOneRule) {
  EXPECT_EQ(resolve_selection("", true, false), Selection::paper);
  EXPECT_EQ(resolve_selection("", false, true), Selection::budget);
  EXPECT_EQ(resolve_selection("paper", true, false), Selection::paper);
  EXPECT_EQ(resolve_selection("budget", false, true), Selection::budget);
  EXPECT_THROW(resolve_selection("", true, true), UsageError);
  EXPECT_THROW(resolve_selection("", false, false), UsageError);
  EXPECT_THROW(resolve_selection("paper", false, true), UsageError);
  EXPECT_THROW(resolve_selection("paper", false, false), UsageError);
  EXPECT_THROW(resolve_selection("budget", true, false), UsageError);
  EXPECT_THROW(resolve_selection("budget", false, false), UsageError);
  EXPECT_THROW(resolve_selection("greedy", false, true), UsageError);
  EXPECT_THROW(selection_from_string("Paper"), UsageError);
  EXPECT_STREQ(to_string(Selection::budget), "budget");
}

// The one-copy sweep (gf-stats --sweep) gives the figures of the two-copy one to round-off, and
// gives the GFs back.
TEST(CoefficientSelection, InPlaceSweepEqualsTheSweepOnACopy) {
  const test::SphereModel& m = test::sphere_model(2);
  const std::vector<WaveletScheme> schemes{WaveletScheme::lifted_linear, WaveletScheme::linear};
  const std::vector<SweepRow> a = sweep_selections(m.mesh.mesh, *m.mesh.support, m.greens->xi,
                                                   m.greens->column_vertices, schemes, {0.05, 0.2}, {0.02, 0.05});
  Eigen::MatrixXd xi = m.greens->xi;
  const std::vector<SweepRow> b = sweep_selections_in_place(m.mesh.mesh, *m.mesh.support, xi, m.greens->column_vertices,
                                                            schemes, {0.05, 0.2}, {0.02, 0.05});
  EXPECT_LT((xi - m.greens->xi).norm(), 1e-12 * m.greens->xi.norm());
  ASSERT_EQ(a.size(), 12u);  // per scheme: 2 paper, then per R the budget and the paper's rule matched to R
  ASSERT_EQ(b.size(), a.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].selection, b[k].selection) << k;
    EXPECT_EQ(a[k].figures.free_free.kept_blocks, b[k].figures.free_free.kept_blocks) << k;
    EXPECT_EQ(a[k].figures.fixed_rows.kept_blocks, b[k].figures.fixed_rows.kept_blocks) << k;
    EXPECT_NEAR(a[k].figures.free_free.rms_error, b[k].figures.free_free.rms_error,
                1e-12 * a[k].figures.free_free.rms_error)
        << k;
    EXPECT_NEAR(a[k].figures.free_free.max_error, b[k].figures.free_free.max_error,
                1e-12 * a[k].figures.free_free.max_error)
        << k;
    EXPECT_NEAR(a[k].figures.fixed_rows.rms_error, b[k].figures.fixed_rows.rms_error,
                1e-12 * a[k].figures.fixed_rows.rms_error)
        << k;
  }
  EXPECT_EQ(a[0].selection, Selection::paper);
  EXPECT_EQ(a[4].selection, Selection::budget);
  EXPECT_EQ(a[4].rms_target, 0.05);
}

// Beside each budget row the sweep gives the paper's rule at the ε where its RMS is R (within the
// budget search's 2% bisection tolerance), so the two rules are compared at equal RMS directly.
TEST(CoefficientSelection, SweepPairsEachBudgetRowWithThePaperRuleAtTheSameRms) {
  const test::SphereModel& m = test::sphere_model(2);
  const std::vector<SweepRow> rows =
      sweep_selections(m.mesh.mesh, *m.mesh.support, m.greens->xi, m.greens->column_vertices,
                       {WaveletScheme::lifted_linear}, {0.05}, {0.02, 0.05});
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_EQ(rows[0].rms_target, 0.0);
  for (std::size_t k : {1u, 3u}) {
    const SweepRow& budget = rows[k];
    const SweepRow& paper = rows[k + 1];
    EXPECT_EQ(budget.selection, Selection::budget);
    EXPECT_EQ(paper.selection, Selection::paper);
    EXPECT_EQ(paper.rms_target, budget.rms_target);
    EXPECT_GT(paper.epsilon, 0.0);
    EXPECT_NEAR(paper.figures.free_free.rms_error, budget.rms_target, 0.02 * budget.rms_target) << k;
    EXPECT_LE(budget.figures.free_free.rms_error, budget.rms_target);
  }
  // An R beyond the paper's rule (it keeps level 0 whole, so its RMS saturates below R) gets no pair.
  const std::vector<SweepRow> far =
      sweep_selections(m.mesh.mesh, *m.mesh.support, m.greens->xi, m.greens->column_vertices,
                       {WaveletScheme::lifted_linear}, {0.05, 1e6}, {0.9});
  ASSERT_EQ(far.size(), 3u);
  EXPECT_LT(far[1].figures.free_free.rms_error, 0.9);  // the paper's rule at its limit
  EXPECT_EQ(far[2].selection, Selection::budget);
  // Without the paper's rule in the sweep there is nothing to pair.
  EXPECT_EQ(sweep_selections(m.mesh.mesh, *m.mesh.support, m.greens->xi, m.greens->column_vertices,
                             {WaveletScheme::lifted_linear}, {}, {0.02})
                .size(),
            1u);
}

// Over a scratch file read a few columns at a time (the streamed compression's budget) the search
// makes the same passes in the same order: the same cut and the same kept blocks, bit for bit.
TEST(CoefficientSelection, BudgetOverAScratchFileInBatchesEqualsTheBudgetInMemory) {
  const Fixture& f = sphere3();
  const DomainWavelets W = formats::domain_wavelets(f.wavelet);
  const Eigen::MatrixXd& wxi = f.wavelet.greens.xi;
  BudgetSearch in_memory, streamed;
  const SparseGreens a =
      select_budget(W, wxi, f.wavelet.reference_max, f.free_column, BudgetOptions{.rms_target = 0.05}, &in_memory);
  ScratchBlockColumns scratch(test::scratch_dir(), wxi.rows(), wxi.cols() / 3, 37);
  for (Eigen::Index first = 0; first < wxi.cols(); first += 3 * 50)
    scratch.append(wxi.middleCols(first, std::min<Eigen::Index>(3 * 50, wxi.cols() - first)));
  const SparseGreens b =
      select_budget(W, scratch, f.wavelet.reference_max, f.free_column, BudgetOptions{.rms_target = 0.05}, &streamed);
  EXPECT_EQ(a.epsilon, b.epsilon);
  EXPECT_EQ(in_memory.rms_error, streamed.rms_error);
  EXPECT_EQ(in_memory.reconstructions, streamed.reconstructions);
  EXPECT_EQ(a.free.col_ptr, b.free.col_ptr);
  EXPECT_EQ(a.free.row, b.free.row);
  EXPECT_EQ(a.free.blocks, b.free.blocks);
  EXPECT_EQ(a.fixed.row, b.fixed.row);
  EXPECT_EQ(a.fixed.blocks, b.fixed.blocks);
  EXPECT_EQ(a.free_stats.kept, b.free_stats.kept);
}
