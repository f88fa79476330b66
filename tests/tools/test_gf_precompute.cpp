// gf-precompute as users run it: the GF file's content and layout, pipes, determinism, refusals.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "formats/mesh_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/support_sensitivity.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/shapes.h"
#include "precompute_fixtures.h"

using namespace gf;
using namespace gf::test_precompute;  // run, scratch, tool; mesh_file, expect_failure

namespace {
const std::string& pre = precompute_tool();
const std::string sub = tool("gf-subdivide");
}  // namespace

TEST(GfPrecompute, WritesTheGreensFunctionsInDomainOrder) {
  const std::string out = scratch("g.h5");
  const auto r = run(pre + " " + mesh_file() + " --youngs 2.5 --poisson 0.35 -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto g = formats::read_greens_file(out);
  const auto m = formats::read_mesh_file(mesh_file());
  const std::int64_t n = m.mesh.num_vertices();
  EXPECT_EQ(g.material.youngs_modulus, 2.5);
  EXPECT_EQ(g.material.poisson_ratio, 0.35);
  EXPECT_EQ(g.num_free, m.support->num_free());
  EXPECT_EQ(g.column_vertices, m.support->free_domain());
  EXPECT_EQ(g.xi.rows(), 3 * n);
  EXPECT_EQ(g.xi.cols(), 3 * m.support->num_free());
  EXPECT_EQ(g.body_force.cols(), 3);
  // The same numbers as the library, rows reordered to domain order.
  const GreensFunctions direct =
      compute_greens_functions(m.mesh.finest_mesh(), m.support->fixed, Material{2.5, 0.35}, GreensRequest{});
  Eigen::MatrixXd expect = direct.xi;
  formats::permute_rows_to(g.row_vertices, expect);
  EXPECT_LT((g.xi - expect).norm(), 1e-12 * expect.norm());
  // Row block 0 is the first free vertex; the fixed rows come after all free rows.
  EXPECT_EQ(g.row_vertices[0], m.support->free_domain()[0]);
  EXPECT_EQ(g.row_vertices[g.num_free], m.support->fixed_domain()[0]);
  // Reciprocity (docs/algorithms.md §3): Ξ_ΛpΛp diag(a)^-1 is symmetric up to discretisation error
  // (0.84% at 642 vertices on the icosphere, falling like h; this 162-vertex Loop sphere has
  // twice the mesh size and less uniform triangles: allow 5%).
  Eigen::MatrixXd ff = g.xi.topRows(3 * g.num_free);
  for (Eigen::Index c = 0; c < ff.cols(); ++c) ff.col(c) /= g.nodal_area[g.column_vertices[c / 3]];
  const double asym = (ff - ff.transpose()).norm() / ff.norm();
  RecordProperty("asymmetry", std::to_string(asym));
  EXPECT_LT(asym, 0.05);
}

TEST(GfPrecompute, Float32HalvesTheFileAndKeepsSevenDigits) {
  const std::string a = scratch("g64.h5"), b = scratch("g32.h5");
  ASSERT_EQ(run(pre + " " + mesh_file() + " -q -o " + a).exit_code, 0);
  ASSERT_EQ(run(pre + " " + mesh_file() + " -q --float32 -o " + b).exit_code, 0);
  const auto g64 = formats::read_greens_file(a), g32 = formats::read_greens_file(b);
  EXPECT_TRUE(g32.float32);
  EXPECT_LT((g64.xi - g32.xi).norm(), 1e-7 * g64.xi.norm()) << "float32 rounding: 2^-24 relative per entry";
  EXPECT_LT(static_cast<double>(test::read_text(b).size()), 0.6 * static_cast<double>(test::read_text(a).size()));
}

TEST(GfPrecompute, PipeAndDeterminism) {
  // Same command line (the file records it), run twice: same bytes.
  const std::string a = scratch("pipe1.h5"), b = scratch("pipe2.h5"), p = scratch("pipe.h5");
  const std::string obj = scratch("ico_p.obj");
  write_mesh(obj, make_icosahedron());
  const std::string cmd = sub + " " + obj + " -l 1 --fix 'z<0' -q -o - | " + pre + " - -q -o " + p;
  ASSERT_EQ(run(cmd + " && mv " + p + " " + a).exit_code, 0);
  ASSERT_EQ(run(cmd + " && mv " + p + " " + b).exit_code, 0);
  EXPECT_TRUE(test::read_text(a) == test::read_text(b)) << "same input, same bytes";
  const auto g = formats::read_greens_file(a);
  EXPECT_EQ(g.mesh.mesh.num_vertices(), 42);
}

TEST(GfPrecompute, AllColumnsAndGivenRightHandSides) {
  const std::string out = scratch("gall.h5"), rhs = scratch("rhs.h5");
  const auto m = formats::read_mesh_file(mesh_file());
  const std::int64_t n = m.mesh.num_vertices();
  // Two right-hand sides: unit x traction at the first free vertex, and its double.
  Eigen::MatrixXd spec = Eigen::MatrixXd::Zero(3 * n, 2);
  const int v = m.support->free_domain()[0];
  spec(3 * v, 0) = 1;
  spec(3 * v, 1) = 2;
  {
    h5::Writer w(rhs);
    w.write("/specified", spec.data(), h5::Dims{2, static_cast<std::uint64_t>(3 * n)});
    w.commit();
  }
  ASSERT_EQ(run(pre + " " + mesh_file() + " --columns all --rhs " + rhs + " -q -o " + out).exit_code, 0);
  const auto g = formats::read_greens_file(out);
  EXPECT_EQ(g.xi.cols(), 3 * n);
  ASSERT_EQ(g.responses.cols(), 2);
  // Response to a unit x traction at v = the GF column (v, x).
  EXPECT_LT((g.responses.col(0) - g.xi.col(3 * v)).norm(), 1e-10 * g.xi.col(3 * v).norm());
  EXPECT_LT((g.responses.col(1) - 2 * g.responses.col(0)).norm(), 1e-12 * g.responses.col(1).norm());
}

TEST(GfPrecompute, BadInputGetsAClearErrorAndNoOutput) {
  const std::string out = scratch("bad.greens.h5");
  expect_failure(mesh_file() + " --youngs 0 -o " + out, 2, "Young", out);
  expect_failure(mesh_file() + " --youngs -3 -o " + out, 2, "Young", out);
  expect_failure(mesh_file() + " --poisson 0.5 -o " + out, 2, "Poisson", out);
  expect_failure(mesh_file() + " --poisson -1.2 -o " + out, 2, "Poisson", out);
  expect_failure(mesh_file() + " --max-memory 1M -o " + out, 1, "only 1.05 MB is allowed by --max-memory", out);
  expect_failure(mesh_file() + " --max-memory lots -o " + out, 2, "not a size", out);
  // Wrong kind of file: a gf-greens file where a gf-mesh is expected; an OBJ; a missing file.
  const std::string greens = scratch("ok.greens.h5");
  ASSERT_EQ(run(pre + " " + mesh_file() + " -q -o " + greens).exit_code, 0);
  expect_failure(greens + " -o " + out, 1, "is a 'gf-greens' file, but a 'gf-mesh' file is needed", out);
  const std::string obj = scratch("plain.obj");
  write_mesh(obj, make_icosahedron());
  expect_failure(obj + " -o " + out, 1, "not an HDF5 file", out);
  expect_failure(scratch("nothing.h5") + " -o " + out, 1, "cannot open", out);
  // A mesh without support.
  const std::string nosup = scratch("nosup.mesh.h5");
  ASSERT_EQ(run(sub + " " + obj + " -l 1 -q -o " + nosup).exit_code, 0);
  expect_failure(nosup + " -o " + out, 1, "no support", out);
  // A mesh file whose finest level has a degenerate triangle (written through the library: the
  // tools would refuse to make it).
  {
    formats::MeshFile m;
    TriMesh base = make_icosahedron();
    m.topology = check_closed_manifold(base, "ico");
    m.mesh = loop_subdivide(base, 1);
    // Put one corner of a finest triangle onto the midpoint of its opposite edge: zero area.
    const auto f = m.mesh.faces[1].row(7);
    m.mesh.V.row(f(2)) = 0.5 * (m.mesh.V.row(f(0)) + m.mesh.V.row(f(1)));
    m.support = select_support(m.mesh, {"z<0"}, "ico");
    formats::write_mesh_file(scratch("degenerate.mesh.h5"), m, {});
  }
  expect_failure(scratch("degenerate.mesh.h5") + " -o " + out, 1, "degenerate", out);
}

// The conditioning check (formats/gf-greens.md "Conditioning"): quiet on the usual support, a
// warning naming the figure and what to do on a single fixed vertex; the figures read back.
TEST(GfPrecompute, WarnsWhenTheSupportIsTooSmallAndStoresTheFigures) {
  const std::string obj = test::source_path("examples/icosahedron.obj");
  const std::string stats = tool("gf-stats");
  for (const std::string fraction : {"0.15", "0.02"}) {
    const std::string mesh = scratch("cond_" + fraction + ".mesh.h5"), out = scratch("cond_" + fraction + ".h5");
    ASSERT_EQ(run(sub + " " + obj + " -l 2 --fix lowest:" + fraction + " -q -o " + mesh).exit_code, 0);
    const auto r = run(pre + " " + mesh + " -o " + out);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto g = formats::read_greens_file(out, false);
    EXPECT_GT(g.rcond_1, 0);
    EXPECT_GT(g.rim_vertices, 0);
    EXPECT_NE(r.err.find("freeing the support's rim"), std::string::npos) << r.err;
    const auto s = run(stats + " " + out);
    EXPECT_NE(s.out.find("conditioning: cond_1 ~ "), std::string::npos) << s.out;
    if (fraction == "0.15") {  // 23 fixed vertices, 14 of them on the rim
      EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
      EXPECT_LT(g.rim_change, SupportConditioning::max_rim_change);
      EXPECT_GT(g.rim_change, 0.1);
    } else {  // one fixed vertex: all rim
      EXPECT_EQ(g.rim_vertices, 1);
      EXPECT_TRUE(std::isinf(g.rim_change));
      EXPECT_NE(r.err.find(mesh + ": warning: the support is too small for the GFs to mean much"), std::string::npos)
          << r.err;
      EXPECT_NE(r.err.find("fix more vertices"), std::string::npos);
      EXPECT_NE(r.err.find("changes the free-free GFs by inf"), std::string::npos) << s.out;
    }
  }
}

// --epsilon / --rms-target: the compressed model written directly, the same data as the pipeline
// gf-precompute | gf-wavelet | gf-threshold (only the provenance differs).
TEST(GfPrecompute, WritesTheCompressedModelDirectlyAsThePipelineDoes) {
  const std::string dense = scratch("stream_dense.greens.h5"), wavelet = scratch("stream.wavelet.h5");
  ASSERT_EQ(run(pre + " " + mesh_file() + " -q -o " + dense).exit_code, 0);
  ASSERT_EQ(run(tool("gf-wavelet") + " " + dense + " -q -o " + wavelet).exit_code, 0);
  for (const std::string rule : {"--epsilon 0.05", "--rms-target 0.05 --quantize 16"}) {
    const std::string piped = scratch("stream_piped.sparse.h5"), direct = scratch("stream_direct.sparse.h5");
    ASSERT_EQ(run(tool("gf-threshold") + " " + wavelet + " " + rule + " -q -o " + piped).exit_code, 0);
    const auto r = run(pre + " " + mesh_file() + " " + rule + " --batch 10 -o " + direct);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("in batches of 10"), std::string::npos) << r.err;
    const auto d = run(tool("gf-diff") + " --exclude / " + piped + " " + direct);
    EXPECT_EQ(d.exit_code, 0) << rule << "\n" << d.out << d.err;
    EXPECT_EQ(formats::read_sparse_greens_file(direct).sparse.free.nnz(),
              formats::read_sparse_greens_file(piped).sparse.free.nnz());
  }
}

TEST(GfPrecompute, StreamedBadInputGetsAClearErrorAndNoOutput) {
  const std::string out = scratch("bad.sparse.h5");
  expect_failure(mesh_file() + " --epsilon 0.05 --batch 0 -o " + out, 1, "at least one GF block column", out);
  expect_failure(mesh_file() + " --rms-target 1.5 -o " + out, 2, "--rms-target must be in [0, 1)", out);
  expect_failure(mesh_file() + " --epsilon 0.05 --rms-target 0.05 -o " + out, 2, "do not go together", out);
  expect_failure(mesh_file() + " --quantize 8 -o " + out, 2, "--quantize needs --epsilon or --rms-target", out);
  expect_failure(mesh_file() + " --epsilon 0.05 --float32 -o " + out, 2, "--float32 is for dense GF files", out);
  expect_failure(mesh_file() + " --rms-target 0.05 --scratch " + scratch("missing_dir") + " -o " + out, 1,
                 "missing_dir", out);
  // A disk that fills during the write (a file size limit; SIGXFSZ ignored so that writes fail with
  // EFBIG as they would with ENOSPC): exit 1 and no file, nor any temporary beside it.
  const std::string dir = scratch("full_disk");
  ASSERT_EQ(run("mkdir -p " + dir).exit_code, 0);
  const auto r = run("bash -c \"trap '' XFSZ; ulimit -f 64; exec " + pre + " " + mesh_file() + " --epsilon 0.05 -o " +
                     dir + "/model.sparse.h5\"");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find(dir + "/model.sparse.h5"), std::string::npos) << r.err;
  EXPECT_EQ(run("test -z \"$(ls -A " + dir + ")\"").exit_code, 0) << run("ls -la " + dir).out;
}

// --hierarchy: the gf-hier-greens file gf-hier makes of the dense GFs, its coarser levels solved
// directly (equal to float32 round-off: gf-diff --rtol 1e-6), and the runtime pokes it.
TEST(GfPrecompute, WritesTheHierarchyDirectlyAsGfHierDoes) {
  const std::string dense = scratch("hier_stream_dense.greens.h5"), piped = scratch("hier_piped.h5"),
                    direct = scratch("hier_direct.h5");
  ASSERT_EQ(run(pre + " " + mesh_file() + " -q -o " + dense).exit_code, 0);
  ASSERT_EQ(run(tool("gf-hier") + " " + dense + " --epsilon 0.05 -q -o " + piped).exit_code, 0);
  const auto r = run(pre + " " + mesh_file() + " --epsilon 0.05 --hierarchy --batch 16 -o " + direct);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("level 0:"), std::string::npos) << r.err;
  const auto d = run(tool("gf-diff") + " --rtol 1e-6 --exclude / " + piped + " " + direct);
  EXPECT_EQ(d.exit_code, 0) << d.out << d.err;
  const std::int32_t v = formats::read_hier_greens_file(direct).levels.back().column_vertices.back();
  const auto s = run("printf 'displace " + std::to_string(v) + " 0 0 -0.02\\nsolve\\n' | " + tool("gf-simulate") + " " +
                     direct + " --stream -q");
  EXPECT_EQ(s.exit_code, 0) << s.err;
  EXPECT_NE(s.out.find("ok force"), std::string::npos) << s.out;
  expect_failure(mesh_file() + " --hierarchy -o " + scratch("h.h5"), 2, "--hierarchy needs --epsilon or --rms-target",
                 scratch("h.h5"));
}

// --hierarchy --finest-output: the hierarchy and the finest model from one run, the finest model the
// same data as without --hierarchy; --sample-errors reports gf-stats --sample's figures against the
// dense GFs (stderr and --timings-json); and the flags that do not go together.
TEST(GfPrecompute, HierarchyAndFinestModelFromOneRunWithSampledErrors) {
  const std::string dense = scratch("finest_dense.greens.h5"), alone = scratch("finest_alone.sparse.h5"),
                    hier = scratch("finest.hier.h5"), finest = scratch("finest.sparse.h5"),
                    json = scratch("finest.json");
  ASSERT_EQ(run(pre + " " + mesh_file() + " -q -o " + dense).exit_code, 0);
  ASSERT_EQ(run(pre + " " + mesh_file() + " --epsilon 0.05 -q -o " + alone).exit_code, 0);
  const auto r = run(pre + " " + mesh_file() + " --epsilon 0.05 --hierarchy --finest-output " + finest +
                     " --sample-errors 20 --sample-seed 3 --timings-json " + json + " --batch 16 -o " + hier);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("level 0:"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("sampled errors on 20 of"), std::string::npos) << r.err;
  const auto d = run(tool("gf-diff") + " --exclude / " + alone + " " + finest);
  EXPECT_EQ(d.exit_code, 0) << d.out << d.err;
  EXPECT_EQ(formats::read_hier_greens_file(hier).levels.size(), 3u);
  const auto st = run(tool("gf-stats") + " " + finest + " --against " + dense + " --sample 20 --sample-seed 3 --json");
  ASSERT_EQ(st.exit_code, 0) << st.err;
  const std::string j = test::read_text(json);
  for (const char* key : {"\"sampled_columns\": 20", "\"sampled_seed\": 3", "\"sampled_rms_error\""})
    EXPECT_NE(j.find(key), std::string::npos) << key << "\n" << j;
  // The same figure, to the digits both print.
  const auto field = [](const std::string& text, const std::string& key) {
    const std::string::size_type at = text.find("\"" + key + "\": ");
    return at == std::string::npos ? std::nan("") : std::stod(text.substr(at + key.size() + 4));
  };
  const std::string sampled = st.out.substr(std::min(st.out.find("\"sampled\": {"), st.out.size()));
  EXPECT_DOUBLE_EQ(field(j, "sampled_rms_error"), field(sampled, "rms_error")) << st.out;
  EXPECT_DOUBLE_EQ(field(j, "sampled_rms_ci95_high"), field(sampled, "rms_ci95_high")) << st.out;
  const std::string out = scratch("finest_bad.h5");
  expect_failure(mesh_file() + " --epsilon 0.05 --finest-output " + finest + " -o " + out, 2,
                 "--finest-output needs --hierarchy", out);
  expect_failure(mesh_file() + " --epsilon 0.05 --hierarchy --sample-errors 5 -o " + out, 2,
                 "--sample-errors with --hierarchy needs --finest-output", out);
  expect_failure(mesh_file() + " --epsilon 0.05 --hierarchy --timings-json " + json + " -o " + out, 2,
                 "--timings-json with --hierarchy needs --finest-output", out);
  expect_failure(mesh_file() + " --epsilon 0.05 --hierarchy --finest-output " + out + " -o " + out, 2,
                 "are the same file", out);
  expect_failure(mesh_file() + " --epsilon 0.05 --sample-errors 0 -o " + out, 2, "--sample-errors", out);
  expect_failure(mesh_file() + " --epsilon 0.05 --sample-seed 4 -o " + out, 2, "--sample-seed needs --sample-errors",
                 out);
  expect_failure(mesh_file() + " --sample-errors 5 -o " + out, 2, "--sample-errors needs --epsilon or --rms-target",
                 out);
}

// --solver hmatrix: a bad tolerance, the FEM or a stray --hmatrix-epsilon fail before any solve.
TEST(GfPrecompute, HMatrixSolverBadInputGetsAClearErrorAndNoOutput) {
  const std::string out = scratch("bad_hmatrix.greens.h5");
  for (const char* eps : {"0", "0.1", "-1e-4", "0.5"})
    expect_failure(mesh_file() + " --solver hmatrix --hmatrix-epsilon " + eps + " -o " + out, 1, "outside (0, 0.1)",
                   out);
  expect_failure(mesh_file() + " --solver hmatrix --hmatrix-epsilon 0.2 --epsilon 0.05 -o " + out, 1,
                 "outside (0, 0.1)", out);
  expect_failure(mesh_file() + " --hmatrix-epsilon 1e-4 -o " + out, 2, "--hmatrix-epsilon needs --solver hmatrix", out);
  expect_failure(mesh_file() + " --solver lu -o " + out, 2, "--solver", out);
  expect_failure(mesh_file() + " --solver hmatrix --method fem -o " + out, 1, "the BEM's", out);
}

// With hmat-oss: the dense GFs and the streamed compressed model, the figures the issue asks for on
// stderr, the solver in the discretisation record, and gf-stats comparing it with the dense LU's.
// Without it: a message that says so, exit 1, no file.
TEST(GfPrecompute, HMatrixSolverWritesTheModelOrSaysThisBuildLacksIt) {
  const std::string dense = scratch("hm_dense_lu.greens.h5"), out = scratch("hm.greens.h5"),
                    sparse = scratch("hm.sparse.h5"), mesh = test::sphere_mesh_file(3);
  if (!hmatrix_available()) {
    expect_failure(mesh + " --solver hmatrix -o " + out, 1, "lacks the hierarchical-matrix solver", out);
    expect_failure(mesh + " --solver hmatrix --epsilon 0.05 -o " + sparse, 1, "lacks the hierarchical-matrix solver",
                   sparse);
    return;
  }
  ASSERT_EQ(run(pre + " " + mesh + " -q -o " + dense).exit_code, 0);
  const auto r = run(pre + " " + mesh + " --solver hmatrix --hmatrix-epsilon 1e-4 -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* said :
       {"H-matrix (hmat-oss", "of its dense entries", "H-LU factors", "ms each", "largest sampled relative residual"})
    EXPECT_NE(r.err.find(said), std::string::npos) << said << "\n" << r.err;
  const formats::GreensFile g = formats::read_greens_file(out);
  EXPECT_NE(g.discretisation.find("\"hmatrix_epsilon\": 0.0001"), std::string::npos) << g.discretisation;
  EXPECT_TRUE(std::isnan(g.rcond_1));
  const auto s = run(tool("gf-stats") + " " + out + " --against " + dense + " --json");
  ASSERT_EQ(s.exit_code, 0) << s.err;
  EXPECT_NE(s.out.find("\"difference\": {\"free_free\": "), std::string::npos) << s.out;
  // The streamed compressed model through the H-LU, poked by the runtime.
  const auto c = run(pre + " " + mesh + " --solver hmatrix --epsilon 0.05 --batch 64 -o " + sparse);
  ASSERT_EQ(c.exit_code, 0) << c.err;
  EXPECT_NE(c.err.find("H-matrix (hmat-oss"), std::string::npos) << c.err;
  const std::int32_t v = formats::read_sparse_greens_file(sparse).greens.column_vertices.back();
  const auto p = run("printf 'displace " + std::to_string(v) + " 0 0 -0.02\\nsolve\\n' | " + tool("gf-simulate") + " " +
                     sparse + " --stream -q");
  EXPECT_EQ(p.exit_code, 0) << p.err;
  EXPECT_NE(p.out.find("ok force"), std::string::npos) << p.out;
}
