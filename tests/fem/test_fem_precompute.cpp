// gf-precompute --method fem as users run it: the same gf-greens file (method, discretisation
// record, domain order), determinism, the later tools unchanged on it, and refusals (TetGen's
// message for a self-intersecting surface, bad flags and materials: exit codes, no output).
#include <gtest/gtest.h>

#include <fmt/core.h>

#include "formats/greens_file.h"
#include "formats/mesh_file.h"
#include "gf/fem/fem_greens_functions.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/precompute/discretisation.h"
#include "precompute_fixtures.h"

using namespace gf;
using namespace gf::test_precompute;  // run, scratch, tool; mesh_file, expect_failure

namespace {
const std::string& pre = precompute_tool();
}  // namespace

TEST(GfPrecomputeFem, WritesTheSameKindOfFileAsTheBem) {
  const std::string out = scratch("fem.greens.h5"), again = scratch("fem_again.greens.h5");
  // The earlier default's linear tetrahedra, asked for explicitly (the default is quadratic).
  const auto r = run(pre + " " + mesh_file() + " --method fem --tet-order 1 --tet-max-volume 0.02 --youngs 5 -o " +
                     out + " --timings-json " + scratch("fem.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::printf("%s", r.err.c_str());
  const formats::GreensFile g = formats::read_greens_file(out);
  EXPECT_EQ(g.method, "fem-linear-tet");
  EXPECT_EQ(g.columns, "free");
  EXPECT_EQ(g.material.youngs_modulus, 5.0);
  const std::int64_t n = g.mesh.mesh.num_vertices();
  EXPECT_EQ(g.xi.rows(), 3 * n);
  EXPECT_EQ(g.xi.cols(), 3 * g.num_free);
  EXPECT_EQ(g.body_force.cols(), 3);
  for (const char* key :
       {"\"tetrahedra\":", "\"max_radius_edge_ratio\":", "\"volume\":", "\"materials\":", "pYzQq1.5a0.02"})
    EXPECT_NE(g.discretisation.find(key), std::string::npos) << key << " in " << g.discretisation;
  EXPECT_NE(test::read_text(scratch("fem.json")).find("\"factor_nonzeros\":"), std::string::npos);
  // The file holds what the library computes, rows in domain order (the free-free block first).
  const TriMesh mesh = g.mesh.mesh.finest_mesh();
  FemGreensOptions opt;
  opt.tets = TetMeshOptions{1.5, 0.02, 1};
  const FemGreensFunctions lib = compute_fem_greens_functions(mesh, g.mesh.support->fixed, Material{5, 0.3}, {}, opt);
  Eigen::MatrixXd xi = lib.gfs.xi;
  formats::permute_rows_to(g.row_vertices, xi);
  EXPECT_EQ((xi - g.xi).cwiseAbs().maxCoeff(), 0.0);
  // Byte-identical for the same command line (the file records it), run twice.
  const std::string cmd = pre + " " + mesh_file() + " --method fem --tet-order 2 -q -o " + scratch("p.h5");
  ASSERT_EQ(run(cmd + " && mv " + scratch("p.h5") + " " + out).exit_code, 0);
  ASSERT_EQ(run(cmd + " && mv " + scratch("p.h5") + " " + again).exit_code, 0);
  EXPECT_TRUE(test::read_text(out) == test::read_text(again)) << "same input, same bytes";
  // The BEM stays the default.
  const std::string bem = scratch("bem.greens.h5");
  ASSERT_EQ(run(pre + " " + mesh_file() + " -q -o " + bem).exit_code, 0);
  EXPECT_EQ(formats::read_greens_file(bem, false).method, "bem-linear-collocation");
}

// No --tet-* flag: quadratic tetrahedra with the volume bound from the surface spacing (8 regular
// tetrahedra of the mean edge length; docs/validation.md "FEM accuracy"), and the file says so.
// --tet-order 1 --tet-max-volume 0 still gives the earlier default's mesh.
TEST(GfPrecomputeFem, DefaultIsQuadraticWithTheSpacingVolumeBoundAndIsRecorded) {
  const std::string out = scratch("default_fem.greens.h5"), old = scratch("old_fem.greens.h5");
  const auto r = run(pre + " " + mesh_file() + " --method fem -q -o " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const formats::GreensFile g = formats::read_greens_file(out, false);
  EXPECT_EQ(g.method, "fem-quadratic-tet");
  const FemDiscretisation d = read_fem_discretisation(g.discretisation, out);
  const double bound = *resolve_tet_options(TetMeshOptions{}, g.mesh.mesh.finest_mesh()).max_volume;
  EXPECT_EQ(d.tets.order, 2);
  EXPECT_EQ(d.tets.radius_edge_ratio, 1.5);
  ASSERT_TRUE(d.tets.max_volume.has_value());
  EXPECT_EQ(*d.tets.max_volume, bound);
  EXPECT_EQ(d.tetgen_switches, fmt::format("pYzQq1.5a{:.6g}", bound));
  EXPECT_NE(g.discretisation.find("\"max_volume_from\": \"automatic: 8 regular tetrahedra"), std::string::npos)
      << g.discretisation;
  const auto o = run(pre + " " + mesh_file() + " --method fem --tet-order 1 --tet-max-volume 0 -q -o " + old);
  ASSERT_EQ(o.exit_code, 0) << o.err;
  const formats::GreensFile l = formats::read_greens_file(old, false);
  EXPECT_EQ(l.method, "fem-linear-tet");
  const FemDiscretisation dl = read_fem_discretisation(l.discretisation, old);
  EXPECT_EQ(dl.tetgen_switches, "pYzQq1.5");
  EXPECT_GT(d.tetrahedra, dl.tetrahedra) << "the bound refines the interior";
}

TEST(GfPrecomputeFem, LaterToolsRunUnchanged) {
  const std::string g = scratch("q.greens.h5"), w = scratch("q.wavelet.h5"), s = scratch("q.sparse.h5");
  ASSERT_EQ(
      run(pre + " " + mesh_file() + " --method fem --tet-order 2 --material-rule 'sphere:0,0,0,0.4=20,0.3' -q -o " + g)
          .exit_code,
      0);
  const formats::GreensFile gf = formats::read_greens_file(g, false);
  EXPECT_EQ(gf.method, "fem-quadratic-tet");
  EXPECT_NE(gf.discretisation.find("sphere:0,0,0,0.4: isotropic E=20 nu=0.3"), std::string::npos) << gf.discretisation;
  const auto a = run(tool("gf-wavelet") + " " + g + " -q -o " + w);
  ASSERT_EQ(a.exit_code, 0) << a.err;
  const auto b = run(tool("gf-threshold") + " " + w + " --epsilon 0.05 -q -o " + s);
  ASSERT_EQ(b.exit_code, 0) << b.err;
  const auto c = run(tool("gf-stats") + " " + s + " --against " + g);
  EXPECT_EQ(c.exit_code, 0) << c.err;
}

TEST(GfPrecomputeFem, BadInputGetsAClearErrorAndNoOutput) {
  const std::string out = scratch("bad_fem.greens.h5");
  expect_failure(mesh_file() + " --tet-order 2 -o " + out, 2, "--tet-order needs --method fem", out);
  expect_failure(mesh_file() + " --method fem --tet-quality 0.8 -o " + out, 2, "radius-edge ratio bound must be", out);
  expect_failure(mesh_file() + " --method fem --tet-order 3 -o " + out, 2, "1 (linear) or 2 (quadratic)", out);
  expect_failure(mesh_file() + " --method fem --material-rule 'z>0=10,0.7' -o " + out, 2, "Poisson", out);
  expect_failure(mesh_file() + " --method fem --material-rule 'z>0=-10,0.3' -o " + out, 2, "Young", out);
  expect_failure(mesh_file() + " --method fem --material-rule 'cylinder:1=1,0.3' -o " + out, 2, "unknown region", out);
  expect_failure(mesh_file() + " --method fem --orthotropic 1,1,1,0.9,0.9,0.9,1,1,1 -o " + out, 2,
                 "not positive definite", out);
  expect_failure(mesh_file() + " --method fem --max-memory 1M -o " + out, 1, "allowed", out);
  // A self-intersecting surface (a torus whose tube crosses its axis; written through the library,
  // gf-subdivide checks topology, not embedding).
  const std::string crossed = scratch("crossed.mesh.h5");
  {
    formats::MeshFile m;
    const TriMesh torus = make_torus(0.5, 0.7, 24, 12);
    m.topology = check_closed_manifold(torus, "crossed");
    m.mesh = loop_subdivide(torus, 0);
    m.support = select_support(m.mesh, {"z<-0.3"}, "crossed");
    formats::write_mesh_file(crossed, m, {});
  }
  expect_failure(crossed + " --method fem -o " + out, 1,
                 "TetGen cannot tetrahedralise the surface: a self-intersection", out);
}
