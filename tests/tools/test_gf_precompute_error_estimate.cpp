// gf-precompute's discretisation-error estimate as a user meets it: made by default and stored in
// /greens/error_estimate, skipped with --no-error-estimate, refused when asked for where it cannot
// be made, carried into the wavelet and sparse files and printed by gf-stats beside the
// compression errors.
#include <gtest/gtest.h>

#include <string>

#include <fmt/core.h>

#include "formats/greens_file.h"
#include "precompute_fixtures.h"

using namespace gf;
using namespace gf::test_precompute;

namespace {

bool contains(const std::string& text, const std::string& what) { return text.find(what) != std::string::npos; }

}  // namespace

TEST(GfPrecomputeErrorEstimate, ByDefaultTheFileHoldsTheEstimateOfItsFinestLevel) {
  const std::string out = scratch("ee_default.greens.h5");
  const auto r = run(precompute_tool() + " " + mesh_file() + " --threads 1 -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Level 0 of this support fixes 2 vertices, too few: levels 1 and 2, the order assumed.
  EXPECT_TRUE(contains(r.err, "discretisation error estimate (levels 1..2, order assumed 1)")) << r.err;
  const formats::GreensFile g = formats::read_greens_file(out, false);
  ASSERT_TRUE(g.error_estimate.has_value());
  const formats::GreensErrorEstimate& e = *g.error_estimate;
  EXPECT_EQ(e.level, 2);
  EXPECT_EQ(e.coarsest_level, 1);
  EXPECT_FALSE(e.order_observed);
  EXPECT_EQ(e.free_free, e.change_free_free) << "p = 1: the estimate is the change";
  EXPECT_GT(e.free_free, 0);
  EXPECT_GT(e.support, 0);
  EXPECT_GE(e.order_free_free, 0.5);
  EXPECT_LE(e.order_free_free, 2.0);
  EXPECT_EQ(g.responses.size(), 0) << "the estimate's loads are not stored as responses";

  const auto stats = run(tool("gf-stats") + " " + out);
  ASSERT_EQ(stats.exit_code, 0) << stats.err;
  EXPECT_TRUE(contains(stats.out, "discretisation error estimate of level 2")) << stats.out;
  const auto json = run(tool("gf-stats") + " " + out + " --json");
  EXPECT_TRUE(contains(json.out, fmt::format("\"error_estimate\": {{\"free_free\": {}", e.free_free))) << json.out;
}

TEST(GfPrecomputeErrorEstimate, NoErrorEstimateWritesNone) {
  const std::string out = scratch("ee_none.greens.h5");
  const auto r = run(precompute_tool() + " " + mesh_file() + " --no-error-estimate --threads 1 -q -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(formats::read_greens_file(out, false).error_estimate.has_value());
  const auto json = run(tool("gf-stats") + " " + out + " --json");
  EXPECT_TRUE(contains(json.out, "\"error_estimate\": null")) << json.out;
}

TEST(GfPrecomputeErrorEstimate, AskingForItAtLevelZeroOrForAHierarchicalLevelIsAUsageError) {
  const std::string obj = scratch("ico.obj"), mesh0 = scratch("ee_ico0.mesh.h5");
  (void)test::sphere_mesh_file(2);  // writes ico.obj
  const auto s = run(tool("gf-subdivide") + " " + obj + " -l 0 --fix lowest:0.3 -q -o " + mesh0);
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const std::string out = scratch("ee_refused.greens.h5");
  expect_failure(mesh0 + " --error-estimate -o " + out, 2, "only level 0", out);
  expect_failure(mesh_file() + " --level 1 --error-estimate -o " + out, 2, "not by a hierarchical level run", out);
  expect_failure(mesh_file() + " --error-estimate --no-error-estimate -o " + out, 2, "excludes", out);
  // Without the flag, a level-0 model is computed without an estimate.
  const auto r = run(precompute_tool() + " " + mesh0 + " -q -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(formats::read_greens_file(out, false).error_estimate.has_value());
}

TEST(GfPrecomputeErrorEstimate, WaveletAndSparseFilesCarryItAndGfStatsPrintsItBesideTheCompressionErrors) {
  const std::string dense = scratch("ee_chain.greens.h5"), wav = scratch("ee_chain.wavelet.h5"),
                    sparse = scratch("ee_chain.sparse.h5");
  ASSERT_EQ(run(precompute_tool() + " " + mesh_file() + " --threads 1 -q -o " + dense).exit_code, 0);
  ASSERT_EQ(run(tool("gf-wavelet") + " " + dense + " -q -o " + wav).exit_code, 0);
  ASSERT_EQ(run(tool("gf-threshold") + " " + wav + " --epsilon 0.05 -q -o " + sparse).exit_code, 0);
  const formats::GreensErrorEstimate e = *formats::read_greens_file(dense, false).error_estimate;
  const auto stats = run(tool("gf-stats") + " " + sparse + " --against " + dense);
  ASSERT_EQ(stats.exit_code, 0) << stats.err;
  const std::size_t errors = stats.out.find("free-free block (eq. 70-71): RMS error");
  const std::size_t estimate = stats.out.find("discretisation error estimate of level 2");
  ASSERT_NE(errors, std::string::npos) << stats.out;
  ASSERT_NE(estimate, std::string::npos) << stats.out;
  EXPECT_GT(estimate, errors) << "printed after the compression errors\n" << stats.out;
  EXPECT_TRUE(contains(stats.out, fmt::format("free-free {:.4g}", e.free_free))) << stats.out;
  const auto wstats = run(tool("gf-stats") + " " + wav);
  EXPECT_TRUE(contains(wstats.out, "discretisation error estimate of level 2")) << wstats.out;
}

TEST(GfPrecomputeErrorEstimate, CheckErrorEstimateWritesTheEstimateAndTrueErrorOfTheCoarseLevels) {
  const std::string out = scratch("ee_check.greens.h5"), json = scratch("ee_check.json");
  const std::string obj = scratch("ico.obj"), mesh = scratch("ee_half3.mesh.h5");
  (void)test::sphere_mesh_file(2);  // writes ico.obj
  ASSERT_EQ(run(tool("gf-subdivide") + " " + obj + " -l 3 --fix lowest:0.5 -q -o " + mesh).exit_code, 0);
  const auto r = run(precompute_tool() + " " + mesh +
                     " --columns none --no-body-force --threads 1 -q --check-error-estimate " + json + " -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string text = test::read_text(json);
  EXPECT_TRUE(contains(text, "{\"levels\": [{\"level\": 1, \"estimate_free_free\": ")) << text;
  EXPECT_TRUE(contains(text, "\"true_support\": ")) << text;
  // Levels 0..2 leave no finer pair to extrapolate from.
  const std::string out2 = scratch("ee_check2.greens.h5");
  expect_failure(mesh_file() + " --check-error-estimate " + scratch("ee_check2.json") + " -o " + out2, 1,
                 "needs levels 0..3 or more", out2);
}
