#include "test_support.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace gf::test {
namespace fs = std::filesystem;

namespace {
struct Scratch {
  std::string path;
  Scratch() {
    std::string tmpl = (fs::temp_directory_path() / "gf-test-XXXXXX").string();
    char* p = mkdtemp(tmpl.data());
    path = p ? p : "/tmp";
  }
  ~Scratch() {
    if (!std::getenv("GF_KEEP_TEST_FILES")) {
      std::error_code ec;
      fs::remove_all(path, ec);
    }
  }
};
}  // namespace

const std::string& scratch_dir() {
  static Scratch s;
  return s.path;
}

std::string scratch(const std::string& name) { return scratch_dir() + "/" + name; }

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

bool file_exists(const std::string& path) { return fs::exists(path); }

RunResult run(const std::string& command_line) {
  static int counter = 0;
  const std::string base = scratch(".run" + std::to_string(counter++));
  const std::string cmd = "( " + command_line + " ) >'" + base + ".out' 2>'" + base + ".err' </dev/null";
  const int status = std::system(cmd.c_str());
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = read_text(base + ".out");
  r.err = read_text(base + ".err");
  return r;
}

std::string tool(const std::string& name) { return "'" + std::string(GF_TOOLS_DIR) + "/" + name + "'"; }

std::string source_path(const std::string& relative) { return std::string(GF_SOURCE_DIR) + "/" + relative; }

std::optional<std::string> shared_model(const std::string& name) {
  const char* env = std::getenv("GF_SHARED_MODELS");
  const std::string dir = env && *env ? env : GF_SHARED_MODELS;
  const std::string p = dir + "/" + name;
  if (fs::exists(p)) return p;
  return std::nullopt;
}

}  // namespace gf::test
