// Golden-file regression: rerun each command of tests/golden/commands.txt and compare the output
// with the committed file (gf-diff tolerances: rtol 1e-12, i.e. round-off of a different but
// equivalent evaluation order; integers and structure exactly).
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "formats/hdf5_diff.h"
#include "test_support.h"

namespace {
struct Golden {
  std::string file, tool, args;
};
std::vector<Golden> load() {
  std::ifstream in(gf::test::source_path("tests/golden/commands.txt"));
  std::vector<Golden> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto colon = line.find(": ");
    Golden g;
    g.file = line.substr(0, colon);
    std::string cmd = line.substr(colon + 2);
    g.tool = cmd.substr(0, cmd.find(' '));
    g.args = cmd.substr(cmd.find(' ') + 1);
    out.push_back(g);
  }
  return out;
}
}  // namespace

TEST(Golden, OutputsMatchTheCommittedFiles) {
  const auto goldens = load();
  ASSERT_FALSE(goldens.empty());
  for (const auto& g : goldens) {
    const std::string out = gf::test::scratch(g.file);
    std::string args = g.args;
    args.replace(args.find("OUT"), 3, "'" + out + "'");
    // Quote each argument: predicates like z<-0.5 hold shell metacharacters.
    std::istringstream ss(args);
    std::string tok, quoted;
    while (ss >> tok) quoted += (tok.front() == '\'' ? tok : "'" + tok + "'") + " ";
    const auto r =
        gf::test::run("cd '" + gf::test::source_path("") + "' && " + gf::test::tool(g.tool) + " " + quoted + " -q");
    ASSERT_EQ(r.exit_code, 0) << g.file << ": " << r.err;
    const auto d = gf::h5::diff_files(gf::test::source_path("tests/golden/" + g.file), out);
    std::string all;
    for (const auto& line : d.differences) all += line + "\n";
    EXPECT_TRUE(d.same()) << g.file << " differs from the golden file (regenerate on purpose with "
                          << "tests/golden/regenerate.sh):\n"
                          << all;
  }
}
