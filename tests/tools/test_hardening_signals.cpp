// Hardening (docs/hardening.md): SIGINT and SIGTERM during long-running tools leave no partial output and
// no temporary file: while computing (nothing written yet) and while writing (the signal lands
// when the temporary file has appeared), for gf-simulate --scenario (a frames file with its XDMF
// sidecar) and gf-precompute.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "gf/core/atomic_file.h"
#include "test_support.h"

using gf::test::run;
using gf::test::scratch;
using gf::test::tool;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

struct Model {
  std::string mesh2, greens2, mesh3, scenario;
};

const Model& model() {
  static const Model m = [] {
    Model out;
    out.mesh2 = scratch("s2.mesh.h5");
    out.greens2 = scratch("s2.greens.h5");
    out.mesh3 = scratch("s3.mesh.h5");
    out.scenario = scratch("long.txt");
    const std::string ico = gf::test::source_path("examples/icosahedron.obj");
    for (const std::string& cmd :
         {tool("gf-subdivide") + " " + ico + " --levels 2 --fix lowest:0.2 -q -o " + out.mesh2,
          tool("gf-precompute") + " " + out.mesh2 + " -q -o " + out.greens2,
          tool("gf-subdivide") + " " + ico + " --levels 3 --fix lowest:0.15 -q -o " + out.mesh3}) {
      const auto r = run(cmd);
      if (r.exit_code != 0) throw std::runtime_error(cmd + ": " + r.err);
    }
    // Many frames: the solves take a moment, writing the frames file takes longer.
    std::string s;
    for (int i = 0; i < 4000; ++i) s += "displace 5 0 0 " + std::to_string(-1e-5 * (i % 100)) + "\nsolve\n";
    gf::test::write_text(out.scenario, s);
    return out;
  }();
  return m;
}

std::vector<std::string> entries(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  return out;
}

bool has_temporary(const std::string& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp.") != std::string::npos) return true;
  return false;
}

enum class When { computing, writing };

struct Outcome {
  bool signalled = false;  // the tool died of the signal (it did not finish first)
  bool saw_temporary = false;
  double seconds = 0;
};

// Starts `argv` with stdout/stderr to /dev/null; sends `sig` after `delay` (computing) or as soon
// as a temporary file appears in `dir` (writing); waits for the process.
Outcome interrupt(const std::vector<std::string>& argv, const std::string& dir, int sig, When when,
                  double delay = 0.3) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  Outcome o;
  const auto t0 = Clock::now();
  int status = 0;
  bool sent = false;
  while (true) {
    const pid_t w = ::waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    const double t = std::chrono::duration<double>(Clock::now() - t0).count();
    if (!sent) {
      const bool temp = has_temporary(dir);
      o.saw_temporary |= temp;
      if ((when == When::computing && t >= delay) || (when == When::writing && temp)) {
        ::kill(pid, sig);
        sent = true;
      }
    }
    if (t > 120) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      break;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  o.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  o.signalled = WIFSIGNALED(status) && WTERMSIG(status) == sig;
  return o;
}

std::string bin(const std::string& name) { return std::string(GF_TOOLS_DIR) + "/" + name; }

std::string fresh_dir(const std::string& name) {
  const std::string d = scratch(name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

}  // namespace

TEST(Hardening, SigintAndSigtermDuringGfSimulateLeaveNoOutput) {
  const Model& m = model();
  int k = 0;
  for (int sig : {SIGINT, SIGTERM}) {
    for (When when : {When::computing, When::writing}) {
      SCOPED_TRACE(std::string(sig == SIGINT ? "SIGINT" : "SIGTERM") +
                   (when == When::computing ? " computing" : " writing"));
      const std::string dir = fresh_dir("sim" + std::to_string(k++));
      const Outcome o =
          interrupt({bin("gf-simulate"), m.greens2, "--scenario", m.scenario, "-q", "-o", dir + "/run.frames.h5"}, dir,
                    sig, when, 0.2);
      ASSERT_TRUE(o.signalled) << "the run finished before the signal (" << o.seconds
                               << " s): make the scenario longer";
      if (when == When::writing) {
        EXPECT_TRUE(o.saw_temporary);
      }
      EXPECT_TRUE(entries(dir).empty()) << entries(dir).size() << " files left, e.g. "
                                        << (entries(dir).empty() ? "" : entries(dir)[0]);
    }
  }
}

TEST(Hardening, SigintAndSigtermDuringGfPrecomputeLeaveNoOutput) {
  const Model& m = model();
  int k = 0;
  for (int sig : {SIGINT, SIGTERM}) {
    SCOPED_TRACE(sig == SIGINT ? "SIGINT" : "SIGTERM");
    const std::string dir = fresh_dir("pre" + std::to_string(k++));
    const Outcome o =
        interrupt({bin("gf-precompute"), m.mesh3, "-q", "-o", dir + "/m.greens.h5"}, dir, sig, When::computing, 0.3);
    ASSERT_TRUE(o.signalled) << "gf-precompute finished before the signal (" << o.seconds << " s)";
    EXPECT_TRUE(entries(dir).empty());
  }
  // While writing: the 642-vertex GF file takes a few tens of milliseconds; the signal lands as
  // soon as the temporary file shows.
  const std::string dir = fresh_dir("prew");
  const Outcome o =
      interrupt({bin("gf-precompute"), m.mesh3, "-q", "-o", dir + "/m.greens.h5"}, dir, SIGTERM, When::writing);
  if (o.signalled) {
    EXPECT_TRUE(o.saw_temporary);
    EXPECT_TRUE(entries(dir).empty());
  } else {
    // Too quick to catch: then the output must be whole.
    EXPECT_TRUE(fs::exists(dir + "/m.greens.h5"));
    EXPECT_FALSE(has_temporary(dir));
  }
}

// An output set (a frames file and its sidecar, a mesh file and its --export-mesh): a committed
// member stays removable until the whole set is written, so a signal between the two commits
// leaves neither (gf::PendingOutput in atomic_file.h).
TEST(Hardening, ASignalBetweenTheCommitsOfAnOutputSetLeavesNeither) {
  for (int sig : {SIGINT, SIGTERM}) {
    const std::string dir = fresh_dir(std::string("set") + (sig == SIGINT ? "i" : "t"));
    const std::string first = dir + "/first.h5";
    const pid_t pid = ::fork();
    if (pid == 0) {
      gf::write_file_atomic(first, "committed first member");
      gf::PendingOutput pending(first);
      ::raise(sig);  // dies here, before the second member is written
      ::_exit(0);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == sig);
    EXPECT_FALSE(fs::exists(first));
  }
  // Kept once the set is complete; removed when an error unwinds.
  const std::string dir = fresh_dir("setok");
  gf::write_file_atomic(dir + "/a", "a");
  gf::write_file_atomic(dir + "/b", "b");
  {
    gf::PendingOutput keep(dir + "/a");
    keep.keep();
  }
  { gf::PendingOutput drop(dir + "/b"); }
  EXPECT_TRUE(fs::exists(dir + "/a"));
  EXPECT_FALSE(fs::exists(dir + "/b"));
}
