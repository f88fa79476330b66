// Helpers shared by the tests: a scratch folder, running the tools, the optional shared scans.
#pragma once
#include <optional>
#include <string>

namespace gf::test {

// A fresh folder for this test process (removed at exit unless GF_KEEP_TEST_FILES is set).
const std::string& scratch_dir();
std::string scratch(const std::string& name);  // scratch_dir() + "/" + name

struct RunResult {
  int exit_code = -1;
  std::string out, err;
};
// Runs a shell command line with stdout and stderr captured.
RunResult run(const std::string& command_line);
// Path of a built tool, e.g. tool("gf-subdivide"), shell-quoted.
std::string tool(const std::string& name);
std::string source_path(const std::string& relative);

// ../shared/models/<name> when present; tests that need it call GTEST_SKIP() otherwise.
std::optional<std::string> shared_model(const std::string& name);

void write_text(const std::string& path, const std::string& text);
std::string read_text(const std::string& path);
bool file_exists(const std::string& path);

}  // namespace gf::test
