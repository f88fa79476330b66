// The selection rules as users run them: gf-threshold and gf-hier --selection paper|budget with
// --epsilon / --rms-target, and gf-stats --sweep --selections (gf/wavelets/coefficient_selection.h,
// formats/gf-sparse-greens.md "The budget"). Model: the tests' sphere at L = 2 (162 vertices).
//
// Tolerances: errors are measured by gf-stats / hierarchy_figures on the stored float32 blocks; the
// budget's search measured them in float64 and accepted [0.98 R, R], so bounds carry 1e-5 relative.
#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/hier_greens_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/models/hierarchical_model.h"
#include "gf/wavelets/coefficient_selection.h"
#include "sphere_models.h"
#include "test_support.h"

using namespace gf;
using gf::test::run;
using gf::test::scratch;
using gf::test::tool;

namespace {

const std::string& greens_file() { return test::sphere_greens_file(2); }

const std::string& wavelet_file() {
  static const std::string out = [] {
    const std::string o = scratch("sel_sphere2.wavelet.h5");
    const auto r = run(tool("gf-wavelet") + " " + greens_file() + " -q -o " + o);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return o;
  }();
  return out;
}

void expect_refusal(const std::string& cmd, const std::string& what, const std::string& output) {
  const auto r = run(cmd);
  EXPECT_EQ(r.exit_code, 2) << cmd << "\n" << r.err;
  EXPECT_NE(r.err.find(what), std::string::npos) << cmd << "\n" << r.err;
  EXPECT_TRUE(r.out.empty()) << "no data on stdout on failure";
  EXPECT_FALSE(test::file_exists(output)) << output;
}

}  // namespace

// --rms-target alone selects the budget; the file records the rule, R and the cut, and its RMS
// against the dense GFs is R within the search's tolerance.
TEST(GfThresholdSelection, RmsTargetSelectsTheBudgetAndRecordsIt) {
  const std::string out = scratch("sel_budget.sparse.h5");
  const auto r = run(tool("gf-threshold") + " " + wavelet_file() + " --rms-target 0.05 -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("budget R 0.05"), std::string::npos) << r.err;
  const formats::SparseGreensFile s = formats::read_sparse_greens_file(out);
  EXPECT_EQ(s.sparse.selection, Selection::budget);
  EXPECT_EQ(s.sparse.rms_target, 0.05);
  EXPECT_GT(s.sparse.epsilon, 0);
  const formats::GreensFile g = formats::read_greens_file(greens_file());
  const GreensFigures f =
      compare_with_dense(formats::domain_wavelets(s), s.sparse, g.xi, free_columns(g.column_vertices, *g.mesh.support));
  EXPECT_LE(f.free_free.rms_error, 0.05 * (1 + 1e-5));
  EXPECT_GT(f.free_free.compression(), 1.0);
  EXPECT_TRUE(h5::Reader(out).has_attr("/sparse", "selection"));
}

// --epsilon alone is the paper's rule, as before the budget existed: the same blocks and attributes
// as --selection paper --epsilon (gf-diff: equal), and no selection attribute in the file.
TEST(GfThresholdSelection, EpsilonAloneIsThePapersRule) {
  const std::string a = scratch("sel_paper_a.sparse.h5"), b = scratch("sel_paper_b.sparse.h5");
  ASSERT_EQ(run(tool("gf-threshold") + " " + wavelet_file() + " --epsilon 0.1 -q -o " + a).exit_code, 0);
  ASSERT_EQ(run(tool("gf-threshold") + " " + wavelet_file() + " --selection paper --epsilon 0.1 -q -o " + b).exit_code,
            0);
  const auto d = run(tool("gf-diff") + " " + a + " " + b);
  EXPECT_EQ(d.exit_code, 0) << d.out << d.err;
  const formats::SparseGreensFile s = formats::read_sparse_greens_file(a);
  EXPECT_EQ(s.sparse.selection, Selection::paper);
  EXPECT_EQ(s.sparse.epsilon, 0.1);
  EXPECT_FALSE(h5::Reader(a).has_attr("/sparse", "selection")) << "a paper file is as it always was";
}

TEST(GfThresholdSelection, RefusesUnknownRulesTargetsAndMixedFlags) {
  const std::string thr = tool("gf-threshold") + " " + wavelet_file(), out = scratch("sel_refused.sparse.h5");
  expect_refusal(thr + " --selection greedy --rms-target 0.05 -o " + out, "selection", out);
  expect_refusal(thr + " --rms-target 1 -o " + out, "--rms-target", out);
  expect_refusal(thr + " --rms-target -0.1 -o " + out, "--rms-target", out);
  expect_refusal(thr + " --rms-target nan -o " + out, "--rms-target", out);
  expect_refusal(thr + " --epsilon 0.1 --rms-target 0.05 -o " + out, "do not go together", out);
  expect_refusal(thr + " -o " + out, "--rms-target", out);
  expect_refusal(thr + " --selection budget --epsilon 0.1 -o " + out, "--selection budget", out);
  expect_refusal(thr + " --selection paper --rms-target 0.05 -o " + out, "--selection paper", out);
  expect_refusal(thr + " --selection paper -o " + out, "--epsilon", out);
}

// gf-hier --rms-target: every level's free-free RMS against that level's dense Ξ[l] is at most R.
TEST(GfHierSelection, BudgetHoldsOnEveryLevel) {
  const std::string out = scratch("sel_budget.hier.h5");
  const auto r = run(tool("gf-hier") + " " + greens_file() + " --rms-target 0.05 -q -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const formats::HierGreensFile h = formats::read_hier_greens_file(out);
  EXPECT_EQ(h.selection, Selection::budget);
  EXPECT_EQ(h.rms_target, 0.05);
  const formats::GreensFile g = formats::read_greens_file(greens_file());
  const std::vector<GreensFigures> f = hierarchy_figures(h, &g, greens_file());
  ASSERT_EQ(f.size(), h.levels.size());
  for (std::size_t l = 0; l < f.size(); ++l) {
    EXPECT_LE(f[l].free_free.rms_error, 0.05 * (1 + 1e-5)) << l;
    EXPECT_EQ(h.levels[l].sparse.selection, Selection::budget) << l;
  }
  const std::string hier = tool("gf-hier") + " " + greens_file(), bad = scratch("sel_refused.hier.h5");
  expect_refusal(hier + " --dense --rms-target 0.05 -o " + bad, "--dense", bad);
  expect_refusal(hier + " --selection budget --epsilon 0.05 -o " + bad, "--selection budget", bad);
  expect_refusal(hier + " --rms-target 1.5 -o " + bad, "--rms-target", bad);
}

// gf-stats --sweep --selections paper,budget: the paper's rows at each ε, then the budget's at each R
// followed by the paper's rule at the same RMS, with the selection and target in the last two
// columns; the budget's rows meet their targets.
TEST(GfStatsSelection, SweepComparesSelectionsSideBySide) {
  const auto r = run(tool("gf-stats") + " " + greens_file() +
                     " --sweep --schemes lifted-linear --selections paper,budget --epsilons 0.05,0.2 "
                     "--rms-targets 0.02,0.05");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream in(r.out);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("scheme,epsilon,kept_blocks,dense_blocks,compression,rms_error,max_error", 0), 0u) << line;
  EXPECT_NE(line.find(",selection,rms_target"), std::string::npos) << line;
  std::vector<std::string> rows;
  while (std::getline(in, line)) rows.push_back(line);
  ASSERT_EQ(rows.size(), 6u) << r.out;  // 2 paper, then per R the budget and the paper's rule at its RMS
  EXPECT_NE(rows[0].find(",paper,"), std::string::npos) << rows[0];
  EXPECT_NE(rows[4].find(",budget,0.05"), std::string::npos) << rows[4];
  EXPECT_NE(rows[5].find(",paper,0.05"), std::string::npos) << rows[5];
  const std::string stats = tool("gf-stats") + " " + greens_file() + " --sweep";
  const auto bad = run(stats + " --selections paper,greedy");
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
  const auto bad_r = run(stats + " --selections budget --rms-targets 0.1,1");
  EXPECT_EQ(bad_r.exit_code, 2) << bad_r.err;
  EXPECT_NE(bad_r.err.find("--rms-target"), std::string::npos) << bad_r.err;
}
