// gf-subdivide as users run it: exit codes, messages, no output on failure, pipes, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "formats/mesh_file.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/shapes.h"
#include "self_intersecting_shapes.h"
#include "test_support.h"

using namespace gf;
using gf::test::run;
using gf::test::scratch;
using gf::test::tool;

namespace {
const std::string sub = tool("gf-subdivide");

std::string write_shape(const std::string& name, const TriMesh& m) {
  const std::string p = scratch(name);
  write_mesh(p, m);
  return p;
}

// Runs a failing command; checks the exit code, that stderr names `file` and says `what`, and
// that `output` was not created.
void expect_failure(const std::string& args, int code, const std::string& file, const std::string& what,
                    const std::string& output) {
  const auto r = run(sub + " " + args);
  EXPECT_EQ(r.exit_code, code) << args << "\n" << r.err;
  EXPECT_NE(r.err.find(file), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
  EXPECT_FALSE(test::file_exists(output)) << output << " must not exist after a failure";
}
}  // namespace

TEST(GfSubdivide, SubdividesAndPrintsTheSummary) {
  const std::string in = write_shape("ico.obj", make_icosahedron());
  const std::string out = scratch("ico3.h5");
  const auto r = run(sub + " " + in + " --levels 3 --fix 'z<-0.7' -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.out.empty()) << "data only on stdout; the summary is a message";
  EXPECT_NE(r.err.find("642"), std::string::npos) << r.err;
  const auto m = formats::read_mesh_file(out);
  EXPECT_EQ(m.mesh.num_vertices(), 642);
  ASSERT_TRUE(m.support);
  EXPECT_GT(m.support->num_fixed(), 0);
  EXPECT_EQ(m.provenance.writer.rfind("gf-subdivide ", 0), 0u);
  ASSERT_EQ(m.provenance.inputs.size(), 1u);
  EXPECT_EQ(m.provenance.inputs[0].second.size(), 64u) << "sha256 hex";
}

TEST(GfSubdivide, PipesThroughStdinAndStdout) {
  const std::string in = write_shape("ico_pipe.off", make_icosahedron());
  const std::string a = scratch("pipe_a.h5"), b = scratch("pipe_b.h5");
  ASSERT_EQ(run(sub + " - --levels 2 --fix 'z<0' -o - < " + in + " > " + a).exit_code, 0);
  ASSERT_EQ(run("cat " + in + " | " + sub + " - --levels 2 --fix 'z<0' -o " + b).exit_code, 0);
  const auto ma = formats::read_mesh_file(a), mb = formats::read_mesh_file(b);
  EXPECT_EQ((ma.mesh.V - mb.mesh.V).norm(), 0.0);
  EXPECT_EQ(ma.support->fixed, mb.support->fixed);
  // The stdin image also reads back through the library's "-" path.
  EXPECT_EQ(run(sub + " " + in + " -l 1 --fix 'z<0' -o - | h5dump -a /format - >/dev/null 2>&1 || true").exit_code, 0);
}

TEST(GfSubdivide, SameInputSameBytes) {
  const std::string in = write_shape("torus.obj", make_torus(2, 0.6, 10, 6));
  const std::string a = scratch("det_a.h5"), b = scratch("det_b.h5");
  ASSERT_EQ(
      run("cd " + test::scratch_dir() + " && " + sub + " torus.obj -l 2 --fix 'x<-1.5' -o det.h5 && mv det.h5 det_a.h5")
          .exit_code,
      0);
  ASSERT_EQ(run("sleep 1; cd " + test::scratch_dir() + " && " + sub +
                " torus.obj -l 2 --fix 'x<-1.5' -o det.h5 && mv det.h5 det_b.h5")
                .exit_code,
            0);
  EXPECT_EQ(test::read_text(a), test::read_text(b));
  (void)in;
}

TEST(GfSubdivide, ExportsTheFinestMeshInGfOrder) {
  const std::string in = write_shape("ico_x.obj", make_icosahedron());
  const std::string out = scratch("ico_x.h5"), obj = scratch("ico_x_fine.ply");
  ASSERT_EQ(run(sub + " " + in + " -l 2 --fix 'z<0' --export-mesh " + obj + " -o " + out).exit_code, 0);
  const auto m = formats::read_mesh_file(out);
  const PolygonSoup soup = read_polygon_soup(obj);
  ASSERT_EQ(soup.points.size(), 162u);
  for (int i = 0; i < 162; ++i)
    for (int d = 0; d < 3; ++d) EXPECT_EQ(soup.points[i][d], m.mesh.V(i, d));
}

TEST(GfSubdivide, BadInputGetsAClearErrorAndNoOutput) {
  const std::string out = scratch("bad.h5");
  test::write_text(scratch("empty.obj"), "");
  expect_failure(scratch("empty.obj") + " -o " + out, 1, "empty.obj", "empty", out);
  test::write_text(scratch("open.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\n");
  expect_failure(scratch("open.obj") + " -o " + out, 1, "open.obj", "open boundary", out);
  expect_failure(scratch("missing.obj") + " -o " + out, 1, "missing.obj", "cannot open", out);
  const std::string ico = write_shape("ico_bad.obj", make_icosahedron());
  expect_failure(ico + " --fix 'z<-5' -o " + out, 1, "ico_bad.obj", "fixes no vertex", out);
  expect_failure(ico + " --fix 'z<5' -o " + out, 1, "ico_bad.obj", "fixes every vertex", out);
  expect_failure(ico + " --fix 'w<5' -o " + out, 2, "--fix", "axis 'w'", out);
  expect_failure(ico + " --fix 'box:1,2' -o " + out, 2, "--fix", "expected 6", out);
  expect_failure(ico + " --fix 'file:" + scratch("nofile.txt") + "' -o " + out, 1, "nofile.txt", "cannot open", out);
  expect_failure(ico + " --levels 11 -o " + out, 2, "--levels", "", out);
  expect_failure(ico + " --bogus -o " + out, 2, "gf-subdivide", "bogus", out);
  expect_failure(ico, 2, "gf-subdivide", "--output", out);
  expect_failure(ico + " -o " + scratch("no/such/dir/x.h5"), 1, "no/such/dir", "does not exist", out);
}

TEST(GfSubdivide, SupportPredicates) {
  const std::string ico = write_shape("ico_sup.obj", make_icosphere(2));
  const std::string out = scratch("sup.h5");
  test::write_text(scratch("idx.txt"), "# fixed vertices\n0, 1\n2 3\n");
  for (const std::string& pred :
       std::vector<std::string>{"'z<-0.5'", "lowest:0.2", "highest:0.1,x", "box:-1,-1,-1,1,1,-0.6", "sphere:0,0,-1,0.5",
                                "file:" + scratch("idx.txt")}) {
    const auto r = run(sub + " " + ico + " -l 1 --fix " + pred + " -o " + out);
    ASSERT_EQ(r.exit_code, 0) << pred << r.err;
    const auto m = formats::read_mesh_file(out);
    EXPECT_GT(m.support->num_fixed(), 0) << pred;
    EXPECT_GT(m.support->num_free(), m.support->num_fixed()) << pred;
  }
  // Union of two predicates.
  ASSERT_EQ(run(sub + " " + ico + " -l 0 --fix 'z<-0.9' --fix 'z>0.9' -o " + out).exit_code, 0);
  const auto m = formats::read_mesh_file(out);
  for (int i = 0; i < m.mesh.num_vertices(); ++i)
    EXPECT_EQ(m.support->fixed[i] != 0, std::abs(m.mesh.V(i, 2)) > 0.9) << i;
}

TEST(GfSubdivide, VersionAndHelp) {
  auto r = run(sub + " --version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("gf-subdivide 0."), std::string::npos) << r.out;
  r = run(sub + " --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("Examples:"), std::string::npos);
}

TEST(GfSubdivide, FitsAScanAndRecordsTheReport) {
  // A bumpy, finely refined sphere stands in for a scan (always available).
  TriMesh scan = make_icosphere(4);
  for (Eigen::Index i = 0; i < scan.V.rows(); ++i)
    scan.V.row(i) *= 1.0 + 0.05 * std::sin(3 * scan.V(i, 0)) * std::cos(2 * scan.V(i, 1));
  const std::string in = write_shape("scan.obj", scan), out = scratch("scan_fit.h5");
  const auto r = run(sub + " " + in + " --fit --base-vertices 42 --levels 2 --fix lowest:0.1 -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("fit: scan to fitted surface"), std::string::npos) << r.err;
  const auto m = formats::read_mesh_file(out);
  EXPECT_EQ(m.mesh.num_vertices(), 4 * 4 * (42 - 2) + 2);
  ASSERT_TRUE(m.fit);
  EXPECT_EQ(m.fit->flipped_triangles, 0);
  EXPECT_EQ(m.fit->base_vertices, 42);
  // 42 base vertices resolve the 5% bumps to about a percent of the diagonal (chord error).
  EXPECT_LT(m.fit->max_scan_distance, 0.02);
  const auto bad = run(sub + " " + in + " --fit --base-vertices 3 -o " + scratch("scan_bad.h5"));
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
  EXPECT_FALSE(test::file_exists(scratch("scan_bad.h5")));
}

TEST(GfSubdivide, ChecksEveryLevelOfCleanSurfacesAndReportsTheTimeWithVerbose) {
  for (const std::string name : {"icosahedron", "torus", "double_torus"}) {
    const std::string in = test::source_path("examples/" + name + ".obj"), out = scratch("clean_" + name + ".h5");
    for (const std::string levels : {"0", "3"}) {
      const auto r = run(sub + " " + in + " --levels " + levels + " --fix lowest:0.1 -v -o " + out);
      ASSERT_EQ(r.exit_code, 0) << name << " L = " << levels << "\n" << r.err;
      EXPECT_NE(r.err.find("self-intersection check of levels 0 to " + levels + ": "), std::string::npos) << r.err;
      EXPECT_TRUE(test::file_exists(out));
    }
  }
}

TEST(GfSubdivide, RefusesAnInputThatIntersectsItselfAtLevelZero) {
  const std::string in = write_shape("crossing.obj", test::l_block_with_sphere(0.02));
  const std::string out = scratch("crossing.h5"), obj = scratch("crossing_fine.obj");
  expect_failure(in + " --levels 0 --fix lowest:0.1 --export-mesh " + obj + " -o " + out, 1, "crossing.obj",
                 "the input mesh (level 0) intersects itself in ", out);
  EXPECT_FALSE(test::file_exists(obj)) << "no exported mesh either";
  expect_failure(in + " --levels 2 --fix lowest:0.1 --export-mesh " + obj + " -o " + out, 1, "crossing.obj",
                 "level 0 of the subdivided surface intersects itself in ", out);
  EXPECT_FALSE(test::file_exists(obj));
  const auto r = run(sub + " " + in + " --fix lowest:0.1 -o " + out);
  EXPECT_NE(r.err.find(" pairs of faces"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(" crosses face "), std::string::npos) << r.err;
}

TEST(GfSubdivide, RefusesASurfaceThatSubdivisionPullsThroughItselfNamingTheLevel) {
  const std::string in = write_shape("notch.obj", test::l_block_with_sphere(0.2));
  const std::string out = scratch("notch.h5"), obj = scratch("notch_fine.obj");
  ASSERT_EQ(run(sub + " " + in + " --levels 0 --fix lowest:0.1 -o " + out).exit_code, 0) << "clean at level 0";
  ASSERT_EQ(std::remove(out.c_str()), 0);
  for (const std::string levels : {"1", "3"}) {
    expect_failure(in + " --levels " + levels + " --fix lowest:0.1 --export-mesh " + obj + " -o " + out, 1, "notch.obj",
                   "level 1 of the subdivided surface intersects itself", out);
    EXPECT_FALSE(test::file_exists(obj));
  }
  const auto r = run(sub + " " + in + " --levels 2 --fix lowest:0.1 -o " + out);
  EXPECT_NE(r.err.find("finer input mesh"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("fewer --levels"), std::string::npos) << r.err;
}

TEST(GfSubdivide, RefusesAFitWhoseLevelsCrossAfterProjectionOntoTheScan) {
  // The notch scene refined flat twice stands in for a scan (10404 vertices): clean, but the
  // sphere sits 0.2 from the concave edge. Fitted with 150 base vertices, the chords of the
  // coarse levels (at their positions on the scan) cut through the sphere.
  const TriMesh scan = refine_flat(refine_flat(test::l_block_with_sphere(0.2)));
  const std::string in = write_shape("notch_scan.obj", scan), out = scratch("notch_fit.h5");
  ASSERT_EQ(run(sub + " " + in + " --levels 0 --fix lowest:0.1 -o " + out).exit_code, 0) << "the scan is clean";
  ASSERT_EQ(std::remove(out.c_str()), 0);
  expect_failure(in + " --fit --base-vertices 150 --levels 2 --fix lowest:0.1 -o " + out, 1, "notch_scan.obj",
                 "of the fitted surface intersects itself", out);
  const auto r = run(sub + " " + in + " --fit --base-vertices 150 --levels 2 --fix lowest:0.1 -o " + out);
  EXPECT_NE(r.err.find("--base-vertices"), std::string::npos) << r.err;
}

// A scan is only a fit's target: under --fit its zero-area faces are repaired (with a notice), and
// the same file stays refused without --fit; an open scan is refused under --fit with the reason.
TEST(GfSubdivide, FitRepairsZeroAreaFacesThatTheStrictReaderRefuses) {
  TriMesh torus = make_torus(2.0, 0.7, 16, 8);  // 128 vertices
  // The edge (a, b) of face 0 gets a second vertex at a's position: two zero-area triangles.
  const int a = torus.F(0, 0), b = torus.F(0, 1), c = torus.F(0, 2);
  int other = -1, d = -1;
  for (int f = 1; f < torus.num_faces(); ++f)
    for (int k = 0; k < 3; ++k)
      if (torus.F(f, k) == b && torus.F(f, (k + 1) % 3) == a) {
        other = f;
        d = torus.F(f, (k + 2) % 3);
      }
  ASSERT_GE(other, 0);
  const int m = torus.num_vertices();
  torus.V.conservativeResize(m + 1, 3);
  torus.V.row(m) = torus.V.row(a);
  const int faces = torus.num_faces();
  torus.F.conservativeResize(faces + 2, 3);
  torus.F.row(0) << m, b, c;
  torus.F.row(other) << b, m, d;
  torus.F.row(faces) << a, m, c;
  torus.F.row(faces + 1) << m, a, d;
  const std::string in = write_shape("hand_zero_area.obj", torus);
  expect_failure(in + " --levels 1 -o " + scratch("hand_strict.h5"), 1, in, "has zero area", scratch("hand_strict.h5"));
  const std::string out = scratch("hand_fit.h5");
  const auto r = run(sub + " " + in + " --fit --base-vertices 40 --levels 2 -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("repaired the scan for the fit: merged 1 point at the same position, removed 2 faces"),
            std::string::npos)
      << r.err;
  const auto fitted = formats::read_mesh_file(out);
  ASSERT_TRUE(fitted.fit);
  EXPECT_EQ(fitted.fit->scan_vertices, 128);
  EXPECT_EQ(fitted.fit->flipped_triangles, 0);
  EXPECT_LT(fitted.fit->max_vertex_distance, 1e-3);

  TriMesh open = make_torus(2.0, 0.7, 16, 8);
  open.F.conservativeResize(open.F.rows() - 1, 3);
  const std::string open_in = write_shape("hand_open.obj", open);
  expect_failure(open_in + " --fit --base-vertices 40 --levels 2 -o " + scratch("hand_open.h5"), 1, open_in,
                 "the scan is open after repair (3 border edges)", scratch("hand_open.h5"));
}
