// The dense capacitance matrix algorithm equals a direct solve of the switched boundary value
// problem (algorithms.md §5, "Exactness test").
#include <gtest/gtest.h>

#include <algorithm>
#include <memory>

#include "formats/greens_file.h"
#include "gf/capacitance_solver.h"
#include "gf/error.h"
#include "gf/green_functions.h"
#include "gf/loop_subdivide.h"
#include "gf/shapes.h"

using namespace gf;

namespace {
struct Model {
  formats::MeshFile mesh;
  std::shared_ptr<formats::GreensFile> greens;
};

const Model& model() {
  static const Model m = [] {
    Model out;
    const TriMesh base = make_icosahedron();
    out.mesh.topology = check_closed_manifold(base, "ico");
    out.mesh.mesh = loop_subdivide(base, 2);
    out.mesh.support = select_support(out.mesh.mesh, {"lowest:0.2"}, "ico");
    const Material material{3.0, 0.28};
    GreenFunctions gfs = compute_green_functions(out.mesh.mesh.finest_mesh(), out.mesh.support->fixed, material);
    out.greens = std::make_shared<formats::GreensFile>(formats::make_greens_file(out.mesh, std::move(gfs), "free", false, "{}"));
    return out;
  }();
  return m;
}
}  // namespace

TEST(DenseCapacitance, EqualsADirectSolveOfTheSwitchedProblem) {
  const Model& m = model();
  const TriMesh mesh = m.mesh.mesh.finest_mesh();
  const std::int64_t n = mesh.num_vertices();
  const double E = m.greens->material.youngs_modulus;
  DenseCapacitanceSolver cma(m.greens);
  // Constrain three free vertices near the top (a poke with a small tool), load two others.
  std::vector<std::int32_t> S;
  std::vector<std::int32_t> free = m.mesh.support->free_domain();
  std::sort(free.begin(), free.end(), [&](int a, int b) { return mesh.V(a, 2) > mesh.V(b, 2); });
  S = {free[0], free[1], free[2]};
  cma.set_constrained(S);
  CmaLoads loads;
  loads.prescribed = {Eigen::Vector3d(0, 0, -0.05), Eigen::Vector3d(0.01, 0, -0.04), Eigen::Vector3d(0, 0.02, -0.045)};
  loads.tractions = {{free[10], Eigen::Vector3d(0.3, -0.2, 0.1)}, {free[40], Eigen::Vector3d(0, 0.5, 0)}};
  loads.body_force = Eigen::Vector3d(0, 0, -0.7);
  const CmaSolution sol = cma.solve(loads);

  // Direct: the BEM system with S moved to the displacement-specified set.
  std::vector<std::uint8_t> fixed2 = m.mesh.support->fixed;
  for (auto v : S) fixed2[v] = 1;
  GreenRequest req;
  req.columns = GreenColumns::none;
  req.body_force = true;
  req.specified = Eigen::MatrixXd::Zero(3 * n, 1);
  for (std::size_t a = 0; a < S.size(); ++a) req.specified.col(0).segment<3>(3 * S[a]) = loads.prescribed[a];
  for (const auto& [v, p] : loads.tractions) req.specified.col(0).segment<3>(3 * v) = p / E;
  const GreenFunctions direct = compute_green_functions(mesh, fixed2, m.greens->material, req);
  const Eigen::VectorXd v = direct.responses.col(0) + direct.body_force * (loads.body_force / E);
  double err_u = 0, norm_u = 0, err_p = 0, norm_p = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    if (fixed2[i]) {
      const Eigen::Vector3d p = E * v.segment<3>(3 * i);
      err_p = std::max(err_p, (sol.traction.row(i).transpose() - p).norm());
      norm_p = std::max(norm_p, p.norm());
    } else {
      err_u = std::max(err_u, (sol.displacement.row(i).transpose() - v.segment<3>(3 * i)).norm());
      norm_u = std::max(norm_u, v.segment<3>(3 * i).norm());
    }
  }
  // Both are exact for the same discretisation; they differ by the round-off of two LU solves
  // (cond_1(A) ~ 1e3 here): 1e-9 relative leaves a wide margin above it.
  EXPECT_LT(err_u, 1e-9 * norm_u) << "displacements";
  EXPECT_LT(err_p, 1e-9 * norm_p) << "tractions at the support and at S";
  for (std::size_t a = 0; a < S.size(); ++a)
    EXPECT_EQ((sol.displacement.row(S[a]).transpose() - loads.prescribed[a]).norm(), 0.0);
  // Equilibrium of the whole body: surface forces (applied, support and constraint reactions)
  // balance the body force, up to the collocation BEM's equilibrium error (0.55% for a unit
  // traction at 642 vertices; at 162 vertices allow 3% of the largest force involved).
  Eigen::Vector3d surface = Eigen::Vector3d::Zero();
  for (std::int64_t i = 0; i < n; ++i) surface += m.greens->nodal_area[i] * sol.traction.row(i).transpose();
  const Eigen::Vector3d body = loads.body_force * signed_volume(mesh);
  const double scale = std::max(body.norm(), sol.constraint_force.norm());
  RecordProperty("equilibrium_error", std::to_string((surface + body).norm() / scale));
  EXPECT_LT((surface + body).norm(), 0.03 * scale);
  EXPECT_GT(sol.constraint_force.norm(), 0);
}

TEST(DenseCapacitance, NoConstraintsIsTheReferenceProblem) {
  const Model& m = model();
  DenseCapacitanceSolver cma(m.greens);
  CmaLoads loads;
  const int v = m.mesh.support->free_domain()[5];
  loads.tractions = {{v, Eigen::Vector3d(1, 0, 0)}};
  const CmaSolution sol = cma.solve(loads);
  // = E^-1 times the GF column of (v, x).
  const auto& g = *m.greens;
  int col = -1;
  for (std::size_t c = 0; c < g.column_vertices.size(); ++c)
    if (g.column_vertices[c] == v) col = static_cast<int>(c);
  ASSERT_GE(col, 0);
  for (std::size_t r = 0; r < g.row_vertices.size(); ++r) {
    const int vtx = g.row_vertices[r];
    if (g.mesh.support->fixed[vtx]) continue;
    EXPECT_NEAR((sol.displacement.row(vtx).transpose() - g.xi.col(3 * col).segment<3>(3 * r) / g.material.youngs_modulus).norm(), 0, 1e-15);
  }
}

TEST(DenseCapacitance, RefusesBadConstraints) {
  const Model& m = model();
  DenseCapacitanceSolver cma(m.greens);
  const int fixed = m.mesh.support->fixed_domain()[0];
  EXPECT_THROW(cma.set_constrained({fixed}), Error);
  const int v = m.mesh.support->free_domain()[0];
  EXPECT_THROW(cma.set_constrained({v, v}), Error);
  EXPECT_THROW(cma.set_constrained({-1}), Error);
  cma.set_constrained({v});
  EXPECT_THROW(cma.solve(CmaLoads{}), Error) << "one prescribed displacement per constrained vertex";
}
