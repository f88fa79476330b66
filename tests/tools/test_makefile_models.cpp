// Makefile.models end to end: the procedural part of `make -f Makefile.models paper` on the small
// sphere (icosahedron2, L = 2, 162 vertices) into a scratch OUT, with a short eps sweep, small
// pictures, one gf-hier threshold and two contact patches: the tables, figures (CSV, PNG, SVG),
// the poke picture and RESULTS.md are written, the numbers in them are the model's, and a second
// make has nothing to do.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "gf/bem/bem_hmatrix.h"
#include "test_support.h"

namespace {

using gf::test::file_exists;
using gf::test::read_text;
using gf::test::run;
using gf::test::scratch;

bool have(const std::string& program) { return run("command -v " + program + " >/dev/null 2>&1").exit_code == 0; }

// The row of a CSV file whose first field is `key`, as header -> value.
std::map<std::string, std::string> csv_row(const std::string& path, const std::string& key) {
  std::istringstream in(read_text(path));
  std::string line;
  std::vector<std::string> header;
  auto split = [](const std::string& s) {
    std::vector<std::string> f;
    std::string cur;
    std::istringstream ss(s);
    while (std::getline(ss, cur, ',')) f.push_back(cur);
    return f;
  };
  std::getline(in, line);
  header = split(line);
  while (std::getline(in, line)) {
    const auto f = split(line);
    if (!f.empty() && f[0] == key) {
      std::map<std::string, std::string> row;
      for (std::size_t i = 0; i < header.size() && i < f.size(); ++i) row[header[i]] = f[i];
      return row;
    }
  }
  return {};
}

bool is_png(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char sig[8] = {};
  f.read(sig, 8);
  return f.gcount() == 8 && std::string(sig, 8) == std::string("\x89PNG\r\n\x1a\n", 8);
}

class MakefileModels : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* p : {"make", "python3", "gnuplot", "povray", "flock"})
      if (!have(p)) GTEST_SKIP() << p << " is not installed (scripts/install-deps.sh installs it)";
  }
};

TEST_F(MakefileModels, PaperOnTheSmallSphereWritesEverythingAndASecondMakeDoesNothing) {
  const std::string out = scratch("paper-models");
  const std::string make =
      "make -C '" GF_SOURCE_DIR "' -f Makefile.models BUILD='" GF_BINARY_DIR "' OUT='" + out + "' RESULTS='" + out +
      "/RESULTS.md' IMG='" + out +
      "/img' IMG_POKE=icosahedron2 IMG_COMPRESSION=fig14-icosahedron2 "
      "PROCEDURAL=icosahedron2 SCAN_MODELS= FAMILIES= "
      "FIG17_MODELS=icosahedron2 'FIG17_EPSILONS=0 0.05 0.2' SWEEP_EPSILONS=0,0.01,0.05,0.2 "
      "TABLE3_BENCH= HIER=yes HIER_MODELS=icosahedron2 HIER_EPSILONS=0.05 HIER_SCHEMES=lifted-linear "
      "PATCH_MODELS=icosahedron2 PATCH_SIZES=10,50 PATCH_SPHERE_CONTACTS=20 "
      "SELECTION_MODELS=icosahedron2 SELECTION_RMS_TARGETS=0.02,0.05 HIER_RMS_TARGETS=0.05 "
      "'PICTURE=+W320 +H180 +A0.3' ";
  // A model beyond dense memory, in miniature (make dragon4's rules: the H-matrix BEM, the hierarchy
  // and the finest model from one run, sampled errors), built first so that the paper's RESULTS.md
  // has its rows.
  const bool large = gf::hmatrix_available();
  const std::string large_vars =
      large ? "LARGE_MODELS=tiny tiny_SRC=examples/icosahedron.obj tiny_LEVELS=2 tiny_FIX=lowest:0.15 LARGE_SAMPLE=20 "
            : "LARGE_MODELS= ";
  if (large) {
    const auto l = run(make + large_vars + "tiny");
    ASSERT_EQ(l.exit_code, 0) << l.out << l.err;
    const std::string t = read_text(out + "/tiny.precompute.json");
    for (const char* key : {"\"sampled_columns\": 20", "\"hmatrix_factor_entries\"", "\"peak_resident_bytes\""})
      EXPECT_NE(t.find(key), std::string::npos) << key << "\n" << t;
    for (const std::string f : {"tiny.hier.h5", "tiny.sparse.h5", "paper/tiny/mesh.json", "paper/tiny/stats.json",
                                "paper/tiny/hier.json", "paper/tiny/timing-sparse.json"})
      EXPECT_TRUE(file_exists(out + "/" + f)) << f;
    EXPECT_TRUE(is_png(out + "/paper/tiny/poke.png"));
    EXPECT_EQ(run(make + large_vars + "-q tiny").exit_code, 0);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = run(make + large_vars + "-j2 paper");
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  RecordProperty("seconds", std::to_string(seconds));

  const std::string p = out + "/paper/";
  for (const std::string f :
       {"table1.csv", "table2.csv", "table3.csv", "machine.json", "fig14-icosahedron2.csv", "fig15-icosahedron2.csv",
        "fig17-icosahedron2.csv", "icosahedron2/sweep.csv", "icosahedron2/stats.json", "icosahedron2/poke.frames.h5",
        "icosahedron2/patches.json", "icosahedron2/selections.csv", "icosahedron2/selections.md",
        "icosahedron2/hier/budget-rms0.05.json"})
    EXPECT_TRUE(file_exists(p + f)) << f;
  for (const std::string f :
       {"fig14-icosahedron2", "fig15-icosahedron2", "fig17-icosahedron2", "fig18-icosahedron2", "fig19-icosahedron2"}) {
    EXPECT_TRUE(is_png(p + f + ".png")) << f;
    EXPECT_NE(read_text(p + f + ".svg").find("<svg"), std::string::npos) << f;
  }
  EXPECT_TRUE(is_png(p + "icosahedron2/poke.png"));
  EXPECT_TRUE(is_png(p + "icosahedron2/selections.png"));
  EXPECT_TRUE(is_png(out + "/img/poke.png"));  // the README's pictures
  EXPECT_TRUE(is_png(out + "/img/compression.png"));

  // Table I: Loop subdivision of the icosahedron twice has exactly 320 faces and 162 vertices; the
  // new free vertices per level add up to the free domain; the dense size is free^2 x 36 bytes.
  const auto t1 = csv_row(p + "table1.csv", "icosahedron2");
  ASSERT_FALSE(t1.empty());
  EXPECT_EQ(t1.at("faces"), "320");
  EXPECT_EQ(t1.at("vertices"), "162");
  const int free = std::stoi(t1.at("free"));
  int sum = 0;
  std::istringstream per(t1.at("free_per_level"));
  for (int k; per >> k;) sum += k;
  EXPECT_EQ(sum, free);
  EXPECT_NEAR(std::stod(t1.at("dense_free_free_mb")), free * free * 36.0 / 1e6, 1e-3 * free * free * 36.0 / 1e6);
  EXPECT_EQ(t1.at("paper_model"), "Rabbit 2");

  // Table II: the precomputation times are gf-precompute's, positive.
  const auto t2 = csv_row(p + "table2.csv", "icosahedron2");
  ASSERT_FALSE(t2.empty());
  EXPECT_GT(std::stod(t2.at("precompute_s")), 0.0);
  EXPECT_EQ(std::stoi(t2.at("gf_columns")), 3 * free);

  // Fig. 14: the eps = 0 row keeps every block (compression 1, error at float32 round-off).
  const std::string fig14 = read_text(p + "fig14-icosahedron2.csv");
  EXPECT_NE(fig14.find("lifted-linear,0,"), std::string::npos);
  const auto f17 = csv_row(p + "fig17-icosahedron2.csv", "0");
  ASSERT_FALSE(f17.empty());
  EXPECT_NEAR(std::stod(f17.at("free_free_compression")), 1.0, 1e-12);

  // Fig. 18: one row per constraint level 0..2 of the hierarchy at eps = 0.05; level l has the
  // level-l free vertices' columns (10, 35, 139: the cumulative free counts).
  const std::string fig18 = read_text(p + "fig18-icosahedron2.csv");
  for (const char* row : {"lifted-linear,0.05,0,10,", "lifted-linear,0.05,1,35,", "lifted-linear,0.05,2,139,"})
    EXPECT_NE(fig18.find(row), std::string::npos) << row << "\n" << fig18;

  const std::string results = read_text(out + "/RESULTS.md");
  for (const char* s :
       {"## Table I", "## Table II", "## Table III", "## Fig. 14-15", "## Fig. 17", "## Machine", "icosahedron2",
        "Rabbit 2", "poke.png", "## Contact patches", "icosahedron2.sparse.h5 | normal | 50 |",
        "## Coefficient selection", "### icosahedron2", "at the default selection (`gf-hier --rms-target R`"})
    EXPECT_NE(results.find(s), std::string::npos) << s;
  if (large) {
    for (const char* s : {"## Models beyond dense memory", "| tiny | 162 |", "of 139"})
      EXPECT_NE(results.find(s), std::string::npos) << s;
  }

  // A second make does nothing: `make -q` answers 0 and `make -n` runs no command.
  EXPECT_EQ(run(make + large_vars + "-q paper").exit_code, 0);
  const auto n = run(make + large_vars + "-n paper");
  EXPECT_EQ(n.exit_code, 0);
  EXPECT_NE(n.out.find("Nothing to be done"), std::string::npos) << n.out;
}

}  // namespace
