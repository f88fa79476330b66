// The FEM default (issue 20 item 4): quadratic tetrahedra with an interior volume bound tied to the
// surface spacing, resolved from the mesh, recorded in the file, and more accurate than the
// earlier default (linear, no volume bound). The full measurement on L = 2, 3, 4 is
// scripts/fem_accuracy.py (docs/validation.md, "FEM accuracy"); this is its two coarse levels.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <fmt/core.h>

#include "error_message.h"
#include "formats/greens_file.h"
#include "formats/mesh_file.h"
#include "gf/core/error.h"
#include "gf/fem/tet_mesh.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/precompute/discretisation.h"
#include "gf/precompute/precompute.h"

using namespace gf;

namespace {

// The icosahedron's Loop sphere at `levels`, clamped below z = -0.75 R (lowest:0.125), as
// scripts/fem_accuracy.py builds it with --clamp cut.
formats::MeshFile loop_sphere(int levels) {
  formats::MeshFile m;
  const TriMesh base = make_icosahedron();
  m.topology = check_closed_manifold(base, "ico");
  m.mesh = loop_subdivide(base, levels);
  m.support = select_support(m.mesh, {"lowest:0.125"}, "ico");
  return m;
}

// The load-weighted mean u_z (weights: load x one third of the adjacent triangles' area) under the
// script's traction patch t = -e_z (1 - (r/0.35)^2)^2 on top, by `method` with `tets`.
double patch_mean_uz(int levels, PrecomputeMethod method, const TetMeshOptions& tets = {}) {
  formats::MeshFile m = loop_sphere(levels);
  const TriMesh s = m.mesh.finest_mesh();
  const int n = s.num_vertices();
  Eigen::VectorXd load = Eigen::VectorXd::Zero(n), area = Eigen::VectorXd::Zero(n);
  for (int f = 0; f < s.num_faces(); ++f) {
    const Eigen::RowVector3d a = s.V.row(s.F(f, 0)), b = s.V.row(s.F(f, 1)), c = s.V.row(s.F(f, 2));
    for (int k = 0; k < 3; ++k) area[s.F(f, k)] += (b - a).cross(c - a).norm() / 6;
  }
  PrecomputeOptions o;
  o.method = method;
  o.tets = tets;
  o.columns = GreensColumns::none;
  o.body_force = false;
  o.specified = Eigen::MatrixXd::Zero(3 * n, 1);
  for (int i = 0; i < n; ++i) {
    const double r2 = (s.V(i, 0) * s.V(i, 0) + s.V(i, 1) * s.V(i, 1)) / (0.35 * 0.35);
    if (s.V(i, 2) > 0 && r2 < 1 && !m.support->fixed[static_cast<std::size_t>(i)]) load[i] = (1 - r2) * (1 - r2);
    o.specified(3 * i + 2, 0) = -load[i];
  }
  const PrecomputeResult r = precompute(std::move(m), std::move(o));
  double num = 0, den = 0;
  for (std::size_t row = 0; row < r.greens.row_vertices.size(); ++row) {
    const int v = r.greens.row_vertices[row];
    num += load[v] * area[v] * r.greens.responses(3 * static_cast<Eigen::Index>(row) + 2, 0);
    den += load[v] * area[v];
  }
  return num / den;
}

}  // namespace

TEST(FemDefault, IsQuadraticWithAVolumeBoundFromTheMeanSurfaceEdge) {
  const TetMeshOptions d;
  EXPECT_EQ(d.order, 2);
  EXPECT_EQ(d.radius_edge_ratio, 1.5);
  EXPECT_FALSE(d.max_volume.has_value()) << "automatic";
  EXPECT_EQ(d.volume_factor, 8.0);
  // The regular icosahedron of circumradius 1 has every edge 4 / sqrt(10 + 2 sqrt 5).
  const TriMesh ico = make_icosahedron();
  EXPECT_NEAR(mean_edge_length(ico), 4 / std::sqrt(10 + 2 * std::sqrt(5.0)), 1e-12);
  EXPECT_NEAR(regular_tet_volume(2.0), 8 / (6 * std::sqrt(2.0)), 1e-15);
  const TetMeshOptions r = resolve_tet_options(d, ico);
  ASSERT_TRUE(r.max_volume.has_value());
  // Rounded to the 6 digits TetGen's -a switch is given (half a unit of the 6th digit).
  EXPECT_NEAR(*r.max_volume, 8 * regular_tet_volume(mean_edge_length(ico)), 5e-6 * *r.max_volume);
  EXPECT_EQ(tetgen_switches(r), fmt::format("pYzQq1.5a{:.6g}", *r.max_volume));
  // Given bounds are kept (0: none), and unresolved options have no switches.
  EXPECT_EQ(*resolve_tet_options(TetMeshOptions{1.5, 0, 1}, ico).max_volume, 0.0);
  EXPECT_EQ(*resolve_tet_options(TetMeshOptions{1.5, 0.25, 2}, ico).max_volume, 0.25);
  EXPECT_NE(test::error_message([&] { tetgen_switches(d); }).find("not resolved"), std::string::npos);
  TetMeshOptions bad;
  bad.volume_factor = 0;
  EXPECT_THROW(resolve_tet_options(bad, ico), UsageError);
}

TEST(FemDefault, ResolvedBoundIsRecordedInTheFile) {
  PrecomputeOptions o;
  o.method = PrecomputeMethod::fem;
  formats::MeshFile m = loop_sphere(2);
  const TriMesh surface = m.mesh.finest_mesh();
  const PrecomputeResult r = precompute(std::move(m), o);
  EXPECT_EQ(r.greens.method, "fem-quadratic-tet");
  const FemDiscretisation d = read_fem_discretisation(r.greens.discretisation, "default");
  const double bound = *resolve_tet_options(TetMeshOptions{}, surface).max_volume;
  ASSERT_TRUE(d.tets.max_volume.has_value());
  EXPECT_EQ(*d.tets.max_volume, bound);
  EXPECT_EQ(d.tets.order, 2);
  EXPECT_EQ(d.tetgen_switches, fmt::format("pYzQq1.5a{:.6g}", bound));
  EXPECT_NE(r.greens.discretisation.find(fmt::format(
                R"j("max_volume_from": "automatic: 8 regular tetrahedra of the mean surface edge length {:.6g}")j",
                mean_edge_length(surface))),
            std::string::npos)
      << r.greens.discretisation;
  // The bound refines the interior: more tetrahedra than with none.
  o.tets.max_volume = 0;
  const PrecomputeResult none = precompute(loop_sphere(2), o);
  EXPECT_NE(none.greens.discretisation.find(R"j("max_volume_from": "none (0 given)")j"), std::string::npos);
  EXPECT_GT(r.fem->tets, none.fem->tets);
}

// On L = 2, 3 (162, 642 vertices) the default FEM's patch displacement approaches the BEM's
// (scripts/fem_accuracy.py --clamp cut measures 3.3% and 1.8%), and is several times closer to it
// than the earlier default's (13% and 9.2%). Both methods' errors are O(h) at the clamp's edge,
// so the bounds are the measured figures with a margin, not an order.
TEST(FemDefault, ApproachesTheBemAndBeatsTheEarlierDefault) {
  const TetMeshOptions earlier{1.5, 0, 1};
  double previous = 1;
  for (int levels : {2, 3}) {
    const double bem = patch_mean_uz(levels, PrecomputeMethod::bem);
    const double fem = patch_mean_uz(levels, PrecomputeMethod::fem);
    const double old = patch_mean_uz(levels, PrecomputeMethod::fem, earlier);
    const double d_fem = std::abs(fem - bem) / std::abs(bem), d_old = std::abs(old - bem) / std::abs(bem);
    std::printf("L = %d: BEM %.6g, default FEM %.6g (%.2f%%), earlier default %.6g (%.2f%%)\n", levels, bem, fem,
                100 * d_fem, old, 100 * d_old);
    EXPECT_LT(d_fem, levels == 2 ? 0.05 : 0.025) << "L = " << levels;
    EXPECT_LT(d_fem, previous) << "L = " << levels << ": the difference falls with refinement";
    EXPECT_GT(d_old, 3 * d_fem) << "L = " << levels;
    previous = d_fem;
  }
}
