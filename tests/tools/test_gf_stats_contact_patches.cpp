// gf-stats --contact-patches as users run it (gf/studies/contact_patches.h behind it): the CSV and
// JSON, identical bytes for the same input, and the refusals (exit 1 naming the files, exit 2 for
// flags that do not go together).
#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "sphere_models.h"
#include "test_support.h"

using gf::test::run;
using gf::test::scratch;
using gf::test::tool;

namespace {

const std::string stats = tool("gf-stats");

// The 162-vertex sphere's dense GFs, and its lifted Linear GFs thresholded at ε = 0.05.
const std::string& dense() { return gf::test::sphere_greens_file(2); }
const std::string& sparse() {
  static const std::string out = [] {
    const std::string w = scratch("cp.wavelet.h5"), s = scratch("cp.sparse.h5");
    auto r = run(tool("gf-wavelet") + " " + dense() + " -q -o " + w);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    r = run(tool("gf-threshold") + " " + w + " --epsilon 0.05 -q -o " + s);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return s;
  }();
  return out;
}

void expect_refusal(const std::string& command, int code, const std::string& message) {
  const auto r = run(command);
  EXPECT_EQ(r.exit_code, code) << command << "\n" << r.err;
  EXPECT_NE(r.err.find(message), std::string::npos) << command << "\n" << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

}  // namespace

TEST(GfStatsContactPatches, WritesOneCsvRowPerSizeAndKindAndTheSameBytesTwice) {
  const std::string cmd = stats + " " + sparse() + " --contact-patches --against " + dense() + " --sizes 5,20 --at +z";
  const auto r = run(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("seed_vertex,kind,vertices,scalars,cond1_reference,cond1_model,", 0), 0u) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 5) << r.out;  // header, 2 sizes x (full, normal)
  EXPECT_NE(r.out.find(",full,5,15,"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(",normal,20,20,"), std::string::npos) << r.out;
  EXPECT_EQ(run(cmd).out, r.out);
}

TEST(GfStatsContactPatches, JsonCarriesThePatchesAndTheSphereRun) {
  const auto r = run(stats + " " + sparse() + " --contact-patches --against " + dense() +
                     " --sizes 10 --seed-vertex 0 --sphere-contacts 10 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key : {"\"seed_vertex\": 0", "\"patches\": [", "\"kind\": \"normal\"", "\"cond_1\": ",
                          "\"sphere\": {", "\"target_contacts\": 10", "\"all_finest\": ", "\"frames\": ["})
    EXPECT_NE(r.out.find(key), std::string::npos) << key << "\n" << r.out;
  EXPECT_NE(r.out.find(sparse()), std::string::npos) << "names the model";
}

TEST(GfStatsContactPatches, BadInputGetsAClearErrorAndNoOutput) {
  const std::string other = gf::test::sphere_greens_file(3);  // the same sphere at L = 3: another mesh
  expect_refusal(stats + " " + sparse() + " --contact-patches --against " + other, 1,
                 sparse() + ": not a model of the mesh and support of " + other);
  expect_refusal(stats + " " + sparse() + " --contact-patches --against " + dense() + " --sizes 10,5000", 1,
                 sparse() + ": a patch of 5000 adjacent vertices asked, but only");
  const auto& fixed = gf::test::sphere_model(2).mesh.support->fixed;  // the same mesh and support, in process
  const auto v = std::to_string(std::find(fixed.begin(), fixed.end(), 1) - fixed.begin());
  expect_refusal(stats + " " + sparse() + " --contact-patches --against " + dense() + " --seed-vertex " + v, 1,
                 "seed vertex " + v + " is not a free vertex");
  expect_refusal(stats + " " + sparse() + " --contact-patches --against " + scratch("nothing.h5"), 1, "nothing.h5");
  expect_refusal(stats + " " + sparse() + " --contact-patches", 2, "--contact-patches needs --against");
  expect_refusal(stats + " " + sparse() + " --sizes 10 --against " + dense(), 2, "--sizes needs --contact-patches");
  expect_refusal(stats + " " + dense() + " --contact-patches --sweep --against " + dense(), 2, "do not go together");
  expect_refusal(stats + " " + sparse() + " --contact-patches --against " + dense() + " --sizes 0", 2, "--sizes");
  expect_refusal(stats + " " + sparse() + " --contact-patches --against " + dense() + " --at +w", 2, "--at");
  expect_refusal(stats + " " + sparse() + " --contact-patches --against " + dense() + " --at +x --seed-vertex 3", 2,
                 "excludes");
}
