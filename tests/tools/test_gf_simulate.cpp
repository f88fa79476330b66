// gf-simulate as users run it: a stream through a pipe, scenarios to frames files, bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "formats/frames_file.h"
#include "formats/mesh_file.h"
#include "gf/core/error.h"
#include "gf/core/sha256.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/scenario.h"
#include "gf/runtime/simulator.h"
#include "test_support.h"

using namespace gf;
using gf::test::run;
using gf::test::scratch;
using gf::test::tool;

namespace {

struct Built {
  std::string mesh, greens, wavelet, sparse;
  std::int32_t top = -1, fixed = -1;         // a free vertex at the top, a fixed one
  std::vector<std::int32_t> free_by_height;  // free vertices, highest first
};

const Built& built() {
  static const Built b = [] {
    Built out;
    out.mesh = scratch("sim.mesh.h5");
    out.greens = scratch("sim.greens.h5");
    out.wavelet = scratch("sim.wavelet.h5");
    out.sparse = scratch("sim.sparse.h5");
    const std::string ico = gf::test::source_path("examples/icosahedron.obj");
    for (const std::string& cmd :
         {tool("gf-subdivide") + " " + ico + " --levels 2 --fix lowest:0.2 -q -o " + out.mesh,
          tool("gf-precompute") + " " + out.mesh + " --youngs 2 --poisson 0.3 -q -o " + out.greens,
          tool("gf-wavelet") + " " + out.greens + " -q -o " + out.wavelet,
          tool("gf-threshold") + " " + out.wavelet + " -e 0.05 -q -o " + out.sparse}) {
      const auto r = run(cmd);
      if (r.exit_code != 0) throw std::runtime_error(cmd + ": " + r.err);
    }
    const formats::MeshFile m = formats::read_mesh_file(out.mesh);
    for (std::int64_t v = 0; v < m.mesh.num_vertices(); ++v)
      if (!m.support->fixed[v]) out.free_by_height.push_back(static_cast<std::int32_t>(v));
    std::sort(out.free_by_height.begin(), out.free_by_height.end(),
              [&](int a, int c) { return m.mesh.V(a, 2) > m.mesh.V(c, 2); });
    double best = -1e300;
    for (std::int64_t v = 0; v < m.mesh.num_vertices(); ++v) {
      if (m.support->fixed[v]) {
        if (out.fixed < 0) out.fixed = static_cast<std::int32_t>(v);
      } else if (m.mesh.V(v, 2) > best) {
        best = m.mesh.V(v, 2);
        out.top = static_cast<std::int32_t>(v);
      }
    }
    return out;
  }();
  return b;
}

std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

std::string stream(const std::string& model, const std::string& input, int* exit_code = nullptr) {
  const std::string in = scratch("stream_input.txt");
  gf::test::write_text(in, input);
  const auto r = run(tool("gf-simulate") + " " + model + " --stream < " + in);
  if (exit_code) *exit_code = r.exit_code;
  return r.out;
}

}  // namespace

TEST(GfSimulate, StreamRepliesOneLinePerCommandAndSurvivesErrors) {
  const Built& b = built();
  const std::string t = std::to_string(b.top), f = std::to_string(b.fixed);
  int code = -1;
  const std::string out = stream(b.greens,
                                 "# a comment\n"
                                 "displace " +
                                     t +
                                     " 0 0 -0.05\n"
                                     "\n"
                                     "solve\n"
                                     "displacement " +
                                     t +
                                     "\n"
                                     "displace " +
                                     f +
                                     " 0 0 1\n"
                                     "bogus\n"
                                     "traction 5 1 x 3\n"
                                     "displacements\n"
                                     "release " +
                                     t +
                                     "\n"
                                     "solve\n"
                                     "quit\n"
                                     "solve\n",
                                 &code);
  EXPECT_EQ(code, 0);
  const std::vector<std::string> l = lines_of(out);
  ASSERT_EQ(l.size(), 1u + 1 + 1 + 1 + 1 + 1 + (1 + 162) + 1 + 1 + 1) << out;
  EXPECT_EQ(l[0], "ok");
  EXPECT_EQ(l[1].rfind("ok force ", 0), 0u) << l[1];
  EXPECT_NE(l[1].find(" constraints 1 us "), std::string::npos) << l[1];
  EXPECT_EQ(l[2], "ok 0 0 -0.050000000000000003");
  EXPECT_EQ(l[3].rfind("error 6: ", 0), 0u) << l[3];
  EXPECT_NE(l[3].find("fixed by the support"), std::string::npos) << l[3];
  EXPECT_EQ(l[4].rfind("error 7: unknown command 'bogus'", 0), 0u) << l[4];
  EXPECT_EQ(l[5].rfind("error 8: traction 'x' is not a number", 0), 0u) << l[5];
  EXPECT_EQ(l[6], "ok 162");
  EXPECT_EQ(l[7 + b.top], "0 0 -0.050000000000000003");
  EXPECT_EQ(l[7 + 162], "ok");  // release
  EXPECT_NE(l[8 + 162].find(" constraints 0 us "), std::string::npos);
  EXPECT_EQ(l[9 + 162], "ok");  // quit; the last solve is never read
}

TEST(GfSimulate, ScenarioWritesFramesXdmfAndObj) {
  const Built& b = built();
  const std::string t = std::to_string(b.top);
  const std::string scen = scratch("poke.txt");
  gf::test::write_text(scen, "gravity 0 0 -0.1\nsolve\ndisplace " + t + " 0 0 -0.02\nsolve\ndisplace " + t +
                                 " 0 0 -0.04\nsolve\nrelease " + t + "\nprobe sphere 0 0 1.0 0.5\nsolve\n");
  const std::string out1 = scratch("poke1.frames.h5"), out2 = scratch("poke2.frames.h5"), objs = scratch("poke_obj");
  auto r = run(tool("gf-simulate") + " " + b.greens + " --scenario " + scen + " -o " + out1 +
               " --no-timings --obj-frames " + objs);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Same input, same bytes.
  const std::string again =
      tool("gf-simulate") + " " + b.greens + " --scenario " + scen + " -o " + out2 + " --no-timings -q";
  r = run(again);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  const std::string first = sha256_file_hex(out2);
  ASSERT_EQ(run(again).exit_code, 0);
  EXPECT_EQ(sha256_file_hex(out2), first);
  const formats::FramesFile f = formats::read_frames_file(out1);
  ASSERT_EQ(f.frames.size(), 4u);
  EXPECT_EQ(f.frames[0].constraints, 0);
  EXPECT_EQ(f.frames[1].constraints, 1);
  EXPECT_NEAR(f.frames[2].displacement(b.top, 2), -0.04, 1e-15);
  EXPECT_LT(f.frames[2].force.z(), f.frames[1].force.z());  // pushing further down takes more downward force
  EXPECT_EQ(f.frames[3].line, 9);
  EXPECT_GE(f.frames[3].contact.size(), 1u);
  EXPECT_LE(f.frames[3].max_penetration, 1e-9);
  const std::string xdmf = gf::test::read_text(formats::xdmf_sidecar_path(out1));
  EXPECT_NE(xdmf.find("poke1.frames.h5:/frames/000003/position"), std::string::npos);
  EXPECT_NE(xdmf.find("CollectionType=\"Temporal\""), std::string::npos);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(gf::test::file_exists(objs + "/frame_00000" + std::to_string(i) + ".obj"));
}

// Fast summation on every block (unthresholded wavelet file) and direct solves give the dense frames.
TEST(GfSimulate, WaveletAndReferenceFramesEqualTheDenseFrames) {
  const Built& b = built();
  const std::string t = std::to_string(b.top);
  const std::string scen = scratch("mixed.txt");
  gf::test::write_text(scen, "displace " + t + " 0.01 0 -0.03\nnormal " + std::to_string(b.free_by_height[5]) +
                                 " -0.01\ntraction " + std::to_string(b.free_by_height[20]) + " 0 0.1 0\nsolve\n");
  const std::string dense = scratch("mixed_dense.h5"), wave = scratch("mixed_wave.h5"), ref = scratch("mixed_ref.h5");
  const auto rd = run(tool("gf-simulate") + " " + b.greens + " --scenario " + scen + " -o " + dense + " -q");
  ASSERT_EQ(rd.exit_code, 0) << rd.err;
  ASSERT_EQ(run(tool("gf-simulate") + " " + b.wavelet + " --scenario " + scen + " -o " + wave + " -q").exit_code, 0);
  ASSERT_EQ(
      run(tool("gf-simulate") + " " + b.greens + " --reference --scenario " + scen + " -o " + ref + " -q").exit_code,
      0);
  const auto d = formats::read_frames_file(dense), w = formats::read_frames_file(wave),
             x = formats::read_frames_file(ref);
  const Eigen::MatrixXd& u = x.frames[0].displacement;
  EXPECT_LT((d.frames[0].displacement - u).norm() / u.norm(), 1e-9);
  EXPECT_LT((w.frames[0].displacement - u).norm() / u.norm(), 1e-9);
  EXPECT_LT((d.frames[0].traction - x.frames[0].traction).norm() / x.frames[0].traction.norm(), 1e-9);
  EXPECT_EQ(x.model_kind, "reference bem-linear-collocation");
  // The thresholded model runs too, with a small error.
  const std::string sparse = scratch("mixed_sparse.h5");
  ASSERT_EQ(run(tool("gf-simulate") + " " + b.sparse + " --scenario " + scen + " -o " + sparse + " -q").exit_code, 0);
  const auto s = formats::read_frames_file(sparse);
  EXPECT_LT((s.frames[0].displacement - u).norm() / u.norm(), 0.2);
}

TEST(GfSimulate, BadInputGivesAClearErrorAndNoOutput) {
  const Built& b = built();
  const std::string out = scratch("bad.frames.h5");
  auto expect_failure = [&](const std::string& args, const std::string& needle, int code = 1) {
    const auto r = run(tool("gf-simulate") + " " + args);
    EXPECT_EQ(r.exit_code, code) << args << "\n" << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << args << "\n" << r.err;
    EXPECT_FALSE(gf::test::file_exists(out)) << args;
    EXPECT_FALSE(gf::test::file_exists(formats::xdmf_sidecar_path(out))) << args;
  };
  const std::string syntax = scratch("syntax.txt");
  gf::test::write_text(syntax, "solve\n\ndisplace 3 0 0\nsolve\n");
  expect_failure(b.greens + " --scenario " + syntax + " -o " + out, "syntax.txt:3: 'displace' takes 4 arguments");
  const std::string fixed = scratch("fixed.txt");
  gf::test::write_text(fixed, "solve\ndisplace " + std::to_string(b.fixed) + " 0 0 0.1\nsolve\n");
  expect_failure(b.greens + " --scenario " + fixed + " -o " + out,
                 "fixed.txt:2: displace: vertex " + std::to_string(b.fixed) + " is fixed");
  const std::string range = scratch("range.txt");
  gf::test::write_text(range, "force 99999 0 0 1\n");
  expect_failure(b.greens + " --scenario " + range + " -o " + out,
                 "range.txt:1: force: vertex 99999 is not in the mesh");
  const std::string ok = scratch("ok.txt");
  gf::test::write_text(ok, "solve\n");
  expect_failure(b.mesh + " --scenario " + ok + " -o " + out, "is not a model");
  expect_failure(scratch("missing.h5") + " --scenario " + ok + " -o " + out, "missing.h5");
  expect_failure(b.greens + " --scenario " + scratch("none.txt") + " -o " + out, "none.txt");
  expect_failure(b.greens + " --scenario " + ok, "needs -o", 2);
  expect_failure(b.greens, "--scenario", 2);
}

// Degradation from the command line: a hierarchy, a budget, graded coarsening and blending with a
// fixed cost model give the same bytes on every run; --detail-level draws the OBJ frames from a
// coarse level; bad levels are usage errors.
TEST(GfSimulate, DegradationFlagsAndLevelOfDetail) {
  const Built& b = built();
  const std::string hier = scratch("sim.hier.h5");
  auto r = run(tool("gf-hier") + " " + b.greens + " --dense -q -o " + hier);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string scen;
  for (int t = 1; t <= 6; ++t) {
    for (int k = 0; k < 4 * t && k < static_cast<int>(b.free_by_height.size()); ++k)
      scen += "displace " + std::to_string(b.free_by_height[k]) + " 0 0 " + std::to_string(-0.004 * t) + "\n";
    scen += "solve\n";
  }
  const std::string path = scratch("degrade.txt");
  gf::test::write_text(path, scen);
  const std::string out1 = scratch("degrade1.frames.h5");
  const std::string cmd = tool("gf-simulate") + " " + hier + " --scenario " + path +
                          " --budget-us 50 --flops-per-us 2000 --degrade graded --blend-frames 3 --no-timings -q -o " +
                          out1;
  r = run(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string first = sha256_file_hex(out1);
  ASSERT_EQ(run(cmd).exit_code, 0);
  EXPECT_EQ(sha256_file_hex(out1), first);
  const formats::FramesFile f = formats::read_frames_file(out1);
  ASSERT_EQ(f.frames.size(), 6u);
  EXPECT_FALSE(f.frames.front().degraded);
  EXPECT_TRUE(f.frames.back().degraded);  // 4 vertices more (m = 72) predict about 190 us at 2000 flops/us
  EXPECT_LT(f.frames.back().level, 2);
  // Level of detail: the OBJ frames drawn from level 0 differ from the full solution's.
  const std::string full = scratch("lod_full"), coarse = scratch("lod_l0");
  ASSERT_EQ(run(tool("gf-simulate") + " " + b.sparse + " --scenario " + path + " -q -o " + scratch("lod1.frames.h5") +
                " --obj-frames " + full)
                .exit_code,
            0);
  r = run(tool("gf-simulate") + " " + b.sparse + " --scenario " + path + " -q -o " + scratch("lod2.frames.h5") +
          " --obj-frames " + coarse + " --detail-level 0");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(gf::test::read_text(full + "/frame_000005.obj"), gf::test::read_text(coarse + "/frame_000005.obj"));
  r = run(tool("gf-simulate") + " " + b.sparse + " --scenario " + path + " -q -o " + scratch("lod3.frames.h5") +
          " --obj-frames " + coarse + " --detail-level 9");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--detail-level 9 is outside 0..2"), std::string::npos) << r.err;
  r = run(tool("gf-simulate") + " " + hier + " --scenario " + path + " -q -o " + scratch("lod4.frames.h5") +
          " --degrade sideways");
  EXPECT_EQ(r.exit_code, 2);
}

// The scenario runner in process (gf/runtime/scenario.h): the frames of the tool's file, line
// numbers in messages, and a stream through a pipe's stand-ins.
TEST(ScenarioRunner, RecordsTheFramesTheToolWrites) {
  const Built& b = built();
  const std::string t = std::to_string(b.top);
  const std::string text =
      "# poke\ndisplace " + t + " 0 0 -0.02\nsolve\n\ndisplace " + t + " 0 0 -0.04\nsolve\nquit\nsolve\n";
  const std::vector<ScenarioLine> lines = parse_scenario(text, "poke.txt");
  ASSERT_EQ(lines.size(), 6u);
  EXPECT_EQ(lines[0].number, 2);
  EXPECT_EQ(lines[3].number, 6);
  Simulator sim(load_greens_operator(b.greens));
  const ScenarioRun recorded =
      run_scenario(sim, lines, {.name = "poke.txt", .tractions = false, .blend_frames = 0, .detail_level = 1});
  ASSERT_EQ(recorded.frames.size(), 2u) << "quit ends the run";
  EXPECT_EQ(recorded.frames[1].line, 6);
  EXPECT_NEAR(recorded.frames[1].displacement(b.top, 2), -0.04, 1e-15);
  EXPECT_EQ(recorded.frames[0].traction.size(), 0);
  ASSERT_EQ(recorded.detail_positions.size(), 2u);
  EXPECT_EQ(recorded.detail_positions[0].rows(), 162);
  // The tool's frames file holds the same displacements.
  const std::string scen = scratch("runner.txt"), out = scratch("runner.frames.h5");
  gf::test::write_text(scen, text);
  const auto r = run(tool("gf-simulate") + " " + b.greens + " --scenario " + scen + " -q --no-timings -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const formats::FramesFile f = formats::read_frames_file(out);
  ASSERT_EQ(f.frames.size(), 2u);
  EXPECT_EQ((f.frames[1].displacement - recorded.frames[1].displacement).cwiseAbs().maxCoeff(), 0.0);
}

TEST(ScenarioRunner, NamesTheLineOfAnError) {
  const Built& b = built();
  try {
    parse_scenario("solve\n\ndisplace 3 0 0\n", "s.txt");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("s.txt:3: 'displace' takes 4 arguments", 0), 0u) << e.what();
  }
  Simulator sim(load_greens_operator(b.greens));
  const std::vector<ScenarioLine> lines =
      parse_scenario("solve\ndisplace " + std::to_string(b.fixed) + " 0 0 0.1\n", "f.txt");
  try {
    run_scenario(sim, lines, {.name = "f.txt"});
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("f.txt:2: displace: vertex " + std::to_string(b.fixed) + " is fixed", 0), 0u)
        << e.what();
  }
}

TEST(ScenarioRunner, StreamAnswersEveryLineUntilQuit) {
  const Built& b = built();
  Simulator sim(load_greens_operator(b.greens));
  std::istringstream in("displace " + std::to_string(b.top) + " 0 0 -0.05\nsolve\nbogus\ndisplacement " +
                        std::to_string(b.top) + "\nquit\nsolve\n");
  std::FILE* out = std::tmpfile();
  ASSERT_NE(out, nullptr);
  EXPECT_EQ(run_stream(sim, in, out), 5) << "the line after quit is not read";
  std::rewind(out);
  std::string text;
  for (int c; (c = std::fgetc(out)) != EOF;) text += static_cast<char>(c);
  std::fclose(out);
  const std::vector<std::string> l = lines_of(text);
  ASSERT_EQ(l.size(), 5u) << text;
  EXPECT_EQ(l[0], "ok");
  EXPECT_EQ(l[2].rfind("error 3: unknown command 'bogus'", 0), 0u) << l[2];
  EXPECT_EQ(l[3], "ok 0 0 -0.050000000000000003");
  // A reply that cannot be written is an error, not silence.
  std::FILE* full = std::fopen("/dev/full", "w");
  if (!full) GTEST_SKIP() << "no /dev/full";
  std::istringstream again("solve\n");
  EXPECT_THROW(run_stream(sim, again, full, "/dev/full"), Error);
  std::fclose(full);
}
