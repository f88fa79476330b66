// The direct BEM solver of switched boundary value problems (bem_reference_solver.h): it equals
// the Green's functions of compute_greens_functions on the same discretisation (docs/algorithms.md §5
// "Exactness test"), satisfies frictionless-contact conditions exactly, is consistent with the
// pure-type problems its solution defines, and rotates with the problem.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "bem_fixtures.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/bem/bem_reference_solver.h"
#include "gf/core/error.h"
#include "gf/mesh/shapes.h"

using namespace gf;

namespace {

const Material kMaterial{3.0, 0.28};

// Icosphere level 2 (162 vertices on the unit sphere), support z < -0.6 (22 vertices).
struct Model {
  TriMesh mesh;
  std::vector<std::uint8_t> fixed;
  std::vector<std::int32_t> free_by_height;  // free vertices, highest first
  GreensFunctions gfs;                       // free columns and B
  std::unique_ptr<BemReferenceSolver> solver;
};

const Model& model() {
  static const Model m = [] {
    Model out;
    out.mesh = make_icosphere(2);
    out.fixed = test_bem::fix_below(out.mesh, -0.6);
    for (int j = 0; j < out.mesh.num_vertices(); ++j)
      if (!out.fixed[j]) out.free_by_height.push_back(j);
    std::stable_sort(out.free_by_height.begin(), out.free_by_height.end(),
                     [&](int a, int b) { return out.mesh.V(a, 2) > out.mesh.V(b, 2); });
    out.gfs = compute_greens_functions(out.mesh, out.fixed, kMaterial);
    out.solver = std::make_unique<BemReferenceSolver>(out.mesh, kMaterial);
    return out;
  }();
  return m;
}

// The reference problem's conditions: the support at u = 0, every other vertex traction-free.
BoundaryConditions support_conditions(const std::vector<std::uint8_t>& fixed) {
  BoundaryConditions bc = BoundaryConditions::traction_free(static_cast<std::int64_t>(fixed.size()));
  for (std::size_t j = 0; j < fixed.size(); ++j)
    if (fixed[j]) bc.type[j] = NodeCondition::displacement;
  return bc;
}

// max_i |a_i - b_i| / max_i |b_i| over the rows where `use` holds (rows are 3-vectors).
double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const std::function<bool(int)>& use) {
  double err = 0, norm = 0;
  for (Eigen::Index i = 0; i < b.rows(); ++i) {
    if (!use(static_cast<int>(i))) continue;
    err = std::max(err, (a.row(i) - b.row(i)).norm());
    norm = std::max(norm, b.row(i).norm());
  }
  return err / norm;
}

// A 3n vector as n x 3 rows.
Eigen::MatrixXd as_rows(const Eigen::VectorXd& v) {
  Eigen::MatrixXd out(v.size() / 3, 3);
  for (Eigen::Index i = 0; i < out.rows(); ++i) out.row(i) = v.segment<3>(3 * i).transpose();
  return out;
}

std::string sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

void expect_error(const std::function<void()>& f, const std::string& fragment) {
  try {
    f();
    ADD_FAILURE() << "no gf::Error; expected one mentioning \"" << fragment << "\"";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

// Frictionless contact on the top cap (z > 0.75): pressed in by 0.03 along the exact sphere
// normal, a tangential traction (with a normal part, which must be ignored), plus a traction at
// a side vertex and gravity.
BoundaryConditions contact_conditions(const Model& m) {
  BoundaryConditions bc = support_conditions(m.fixed);
  for (int j = 0; j < m.mesh.num_vertices(); ++j) {
    const Eigen::Vector3d x = m.mesh.V.row(j).transpose();
    if (x.z() <= 0.75) continue;
    bc.type[j] = NodeCondition::normal_displacement;
    bc.normal.row(j) = x.normalized().transpose();
    bc.normal_value[j] = -0.03 * (1.0 + x.x());
    bc.value.row(j) = Eigen::RowVector3d(0.05 * x.y(), -0.04, 0.3);  // normal part 0.3 z ignored
  }
  const int side = m.free_by_height[m.free_by_height.size() / 2];
  bc.value.row(side) = Eigen::RowVector3d(0.2, -0.1, 0.05);
  bc.body_force = Eigen::Vector3d(0, 0, -0.5);
  return bc;
}

}  // namespace

TEST(BemReferenceSolver, ReproducesTheGreensFunctionColumns) {
  const Model& m = model();
  const double E = kMaterial.youngs_modulus;
  auto is_fixed = [&](int i) { return m.fixed[i] != 0; };
  auto is_free = [&](int i) { return m.fixed[i] == 0; };
  double worst_u = 0, worst_p = 0;
  // Three free vertices (top, middle, next to the support), all three axes.
  const std::vector<std::int32_t>& f = m.free_by_height;
  for (std::int32_t j : {f.front(), f[f.size() / 2], f.back()}) {
    const auto col = std::find(m.gfs.column_nodes.begin(), m.gfs.column_nodes.end(), j) - m.gfs.column_nodes.begin();
    for (int axis = 0; axis < 3; ++axis) {
      BoundaryConditions bc = support_conditions(m.fixed);
      bc.value(j, axis) = 1.0;
      BemReferenceStats stats;
      const BoundarySolution sol = m.solver->solve(bc, stats);
      // Same A as compute_greens_functions (block columns H_:j free, -G_:j fixed): same rcond.
      EXPECT_NEAR(stats.rcond_1, m.gfs.rcond_1, 1e-12 * m.gfs.rcond_1);
      // Ξ column, physical: u = ξ / E at free rows (per unit traction), p = ξ at fixed rows.
      const Eigen::MatrixXd xi = as_rows(m.gfs.xi.col(3 * col + axis));
      worst_u = std::max(worst_u, relative_error(sol.displacement, xi / E, is_free));
      worst_p = std::max(worst_p, relative_error(sol.traction, xi, is_fixed));
      // Given values come back as given.
      EXPECT_EQ(sol.traction.row(j), bc.value.row(j));
      for (int i = 0; i < m.mesh.num_vertices(); ++i)
        if (m.fixed[i]) {
          EXPECT_EQ(sol.displacement.row(i).norm(), 0.0);
        }
    }
  }
  RecordProperty("rcond_1", sci(m.gfs.rcond_1));
  RecordProperty("xi_u_relative_error", sci(worst_u));
  RecordProperty("xi_p_relative_error", sci(worst_p));
  // The same LU of the same matrix, right-hand sides G e / E vs G e: round-off only.
  EXPECT_LT(worst_u, 1e-10);
  EXPECT_LT(worst_p, 1e-10);

  // Body force: B's free rows are u / (b / E), its fixed rows p / b.
  BoundaryConditions bc = support_conditions(m.fixed);
  bc.body_force = Eigen::Vector3d(0.2, -0.1, -0.7);
  const BoundarySolution sol = m.solver->solve(bc);
  const Eigen::MatrixXd Bb = as_rows(m.gfs.body_force * bc.body_force);
  const double err_u = relative_error(sol.displacement, Bb / E, is_free);
  const double err_p = relative_error(sol.traction, Bb, is_fixed);
  RecordProperty("body_force_relative_error", sci(std::max(err_u, err_p)));
  EXPECT_LT(err_u, 1e-10);
  EXPECT_LT(err_p, 1e-10);
  EXPECT_GT(sol.displacement.norm(), 0);
}

TEST(BemReferenceSolver, EqualsGreensFunctionsOfTheSwitchedSupport) {
  // As tests/runtime/test_simulator.cpp's direct solves: three top vertices pushed, two loaded, gravity.
  const Model& m = model();
  const double E = kMaterial.youngs_modulus;
  const std::int64_t n = m.mesh.num_vertices();
  const std::vector<std::int32_t>& f = m.free_by_height;
  const std::vector<std::int32_t> S = {f[0], f[1], f[2]};
  const std::vector<Eigen::Vector3d> prescribed = {Eigen::Vector3d(0, 0, -0.05), Eigen::Vector3d(0.01, 0, -0.04),
                                                   Eigen::Vector3d(0, 0.02, -0.045)};
  const std::vector<std::pair<std::int32_t, Eigen::Vector3d>> tractions = {{f[10], Eigen::Vector3d(0.3, -0.2, 0.1)},
                                                                           {f[40], Eigen::Vector3d(0, 0.5, 0)}};
  const Eigen::Vector3d body_force(0, 0, -0.7);

  BoundaryConditions bc = support_conditions(m.fixed);
  for (std::size_t a = 0; a < S.size(); ++a) {
    bc.type[S[a]] = NodeCondition::displacement;
    bc.value.row(S[a]) = prescribed[a].transpose();
  }
  for (const auto& [v, p] : tractions) bc.value.row(v) = p.transpose();
  bc.body_force = body_force;
  const BoundarySolution sol = m.solver->solve(bc);

  std::vector<std::uint8_t> fixed2 = m.fixed;
  for (auto v : S) fixed2[v] = 1;
  GreensRequest req;
  req.columns = GreensColumns::none;
  req.specified = Eigen::MatrixXd::Zero(3 * n, 1);
  for (std::size_t a = 0; a < S.size(); ++a) req.specified.col(0).segment<3>(3 * S[a]) = prescribed[a];
  for (const auto& [v, p] : tractions) req.specified.col(0).segment<3>(3 * v) = p / E;
  const GreensFunctions direct = compute_greens_functions(m.mesh, fixed2, kMaterial, req);
  const Eigen::MatrixXd v = as_rows(direct.responses.col(0) + direct.body_force * (body_force / E));
  const double err_u = relative_error(sol.displacement, v, [&](int i) { return fixed2[i] == 0; });
  const double err_p = relative_error(sol.traction, E * v, [&](int i) { return fixed2[i] != 0; });
  RecordProperty("relative_error", sci(std::max(err_u, err_p)));
  EXPECT_LT(err_u, 1e-10) << "displacements";
  EXPECT_LT(err_p, 1e-10) << "tractions at the support and at S";
  for (std::size_t a = 0; a < S.size(); ++a) EXPECT_EQ(sol.displacement.row(S[a]), prescribed[a].transpose());
}

TEST(BemReferenceSolver, NormalDisplacementConditionsHoldExactly) {
  const Model& m = model();
  const BoundaryConditions bc = contact_conditions(m);
  const BoundarySolution sol = m.solver->solve(bc);
  const double p_scale = sol.traction.rowwise().norm().maxCoeff();
  int contacts = 0;
  for (int j = 0; j < m.mesh.num_vertices(); ++j) {
    if (bc.type[j] != NodeCondition::normal_displacement) continue;
    ++contacts;
    const Eigen::Vector3d nj = bc.normal.row(j).transpose();
    const Eigen::Vector3d u = sol.displacement.row(j).transpose(), p = sol.traction.row(j).transpose();
    const Eigen::Vector3d given = bc.value.row(j).transpose();
    EXPECT_NEAR(nj.dot(u), bc.normal_value[j], 1e-12 * std::abs(bc.normal_value[j]));
    EXPECT_LT(((p - nj.dot(p) * nj) - (given - nj.dot(given) * nj)).norm(), 1e-12 * p_scale);
  }
  RecordProperty("contact_vertices", contacts);
  EXPECT_GE(contacts, 6);
  // A uniform indentation alone (no gravity, whose sag exceeds the indentation, no tangential or
  // side load) needs a compressive contact traction everywhere: the sign convention p = σ n.
  BoundaryConditions pressed = support_conditions(m.fixed);
  for (int j = 0; j < m.mesh.num_vertices(); ++j)
    if (bc.type[j] == NodeCondition::normal_displacement) {
      pressed.type[j] = bc.type[j];
      pressed.normal.row(j) = bc.normal.row(j);
      pressed.normal_value[j] = -0.03;
    }
  const BoundarySolution sol0 = m.solver->solve(pressed);
  for (int j = 0; j < m.mesh.num_vertices(); ++j)
    if (bc.type[j] == NodeCondition::normal_displacement) {
      EXPECT_LT(bc.normal.row(j).dot(sol0.traction.row(j)), 0) << "compressive contact traction at vertex " << j;
    }
  // The frame's orientation is immaterial: -n with the negated normal displacement is the same
  // condition (a different tangent frame, so equal to round-off).
  BoundaryConditions flipped = bc;
  for (int j = 0; j < m.mesh.num_vertices(); ++j)
    if (bc.type[j] == NodeCondition::normal_displacement) {
      flipped.normal.row(j) *= -1;
      flipped.normal_value[j] *= -1;
    }
  const BoundarySolution sol2 = m.solver->solve(flipped);
  auto all = [](int) { return true; };
  EXPECT_LT(relative_error(sol2.displacement, sol.displacement, all), 1e-12);
  EXPECT_LT(relative_error(sol2.traction, sol.traction, all), 1e-12);
}

TEST(BemReferenceSolver, NormalDisplacementSolutionSolvesThePureTypeProblems) {
  // The contact solution (u, p) satisfies H u = G p; prescribing its u (or its p) at the contact
  // vertices in full gives a uniquely solvable problem that (u, p) solves: the same solution.
  const Model& m = model();
  const BoundaryConditions bc = contact_conditions(m);
  const BoundarySolution sol = m.solver->solve(bc);
  BoundaryConditions as_disp = bc, as_trac = bc;
  for (int j = 0; j < m.mesh.num_vertices(); ++j) {
    if (bc.type[j] != NodeCondition::normal_displacement) continue;
    as_disp.type[j] = NodeCondition::displacement;
    as_disp.value.row(j) = sol.displacement.row(j);
    as_trac.type[j] = NodeCondition::traction;
    as_trac.value.row(j) = sol.traction.row(j);
  }
  auto all = [](int) { return true; };
  const BoundarySolution d = m.solver->solve(as_disp), t = m.solver->solve(as_trac);
  const double errs[] = {
      relative_error(d.displacement, sol.displacement, all), relative_error(d.traction, sol.traction, all),
      relative_error(t.displacement, sol.displacement, all), relative_error(t.traction, sol.traction, all)};
  RecordProperty("relative_error", sci(*std::max_element(std::begin(errs), std::end(errs))));
  for (double e : errs) EXPECT_LT(e, 1e-10);
}

TEST(BemReferenceSolver, RotatesWithTheProblem) {
  const Model& m = model();
  const Eigen::Matrix3d Q = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  TriMesh rotated = m.mesh;
  rotated.V = m.mesh.V * Q.transpose();
  const BemReferenceSolver solver(rotated, kMaterial);
  // Contact, a prescribed displacement, tractions and gravity, all rotated with the body.
  BoundaryConditions bc = contact_conditions(m);
  bc.type[m.free_by_height[20]] = NodeCondition::displacement;
  bc.value.row(m.free_by_height[20]) = Eigen::RowVector3d(0.01, -0.02, 0.005);
  BoundaryConditions bcr = bc;
  bcr.value = bc.value * Q.transpose();
  bcr.normal = bc.normal * Q.transpose();
  bcr.body_force = Q * bc.body_force;
  const BoundarySolution sol = m.solver->solve(bc), solr = solver.solve(bcr);
  auto all = [](int) { return true; };
  const double err_u = relative_error(solr.displacement, sol.displacement * Q.transpose(), all);
  const double err_p = relative_error(solr.traction, sol.traction * Q.transpose(), all);
  RecordProperty("relative_error", sci(std::max(err_u, err_p)));
  EXPECT_LT(err_u, 1e-10);
  EXPECT_LT(err_p, 1e-10);
}

TEST(BemReferenceSolver, RefusesBadConditions) {
  const TriMesh mesh = make_icosphere(1);  // 42 vertices
  const BemReferenceSolver solver(mesh, kMaterial);
  EXPECT_EQ(solver.num_nodes(), 42);
  const std::vector<std::uint8_t> fixed = test_bem::fix_below(mesh, -0.6);
  const BoundaryConditions good = support_conditions(fixed);
  EXPECT_NO_THROW(solver.solve(good));

  auto with = [&](const std::function<void(BoundaryConditions&)>& edit) {
    BoundaryConditions bc = good;
    edit(bc);
    return [&solver, bc] { solver.solve(bc); };
  };
  expect_error(with([](BoundaryConditions& bc) { bc.type.pop_back(); }), "41 node types for 42 vertices");
  expect_error(with([](BoundaryConditions& bc) { bc.value.conservativeResize(40, 3); }), "value is 40 x 3");
  expect_error(with([](BoundaryConditions& bc) { bc.normal.resize(0, 3); }), "normal is 0 x 3");
  expect_error(with([](BoundaryConditions& bc) { bc.normal_value.resize(43); }), "43 normal displacement values");
  expect_error(with([](BoundaryConditions& bc) { bc.value(5, 1) = std::nan(""); }), "vertex 5 is not finite");
  expect_error(with([](BoundaryConditions& bc) { bc.body_force.x() = INFINITY; }), "body force is not finite");
  expect_error(with([](BoundaryConditions& bc) { bc.type[3] = static_cast<NodeCondition>(7); }),
               "vertex 3 has an unknown condition type 7");
  // Normals: checked (unit length) only where used.
  const int top =
      static_cast<int>(std::max_element(mesh.V.col(2).data(), mesh.V.col(2).data() + 42) - mesh.V.col(2).data());
  expect_error(with([&](BoundaryConditions& bc) {
                 bc.type[top] = NodeCondition::normal_displacement;
                 bc.normal.row(top) = Eigen::RowVector3d(0, 0, 1.01);
               }),
               "expected a unit vector");
  EXPECT_NO_THROW(with([&](BoundaryConditions& bc) { bc.normal.row(top) = Eigen::RowVector3d(0, 0, 2); })());
  // Rigid motions left free.
  expect_error(with([](BoundaryConditions& bc) { std::fill(bc.type.begin(), bc.type.end(), NodeCondition::traction); }),
               "no vertex has a displacement or normal_displacement condition");
  auto only = [&](std::vector<int> vertices) {
    return with([vertices](BoundaryConditions& bc) {
      std::fill(bc.type.begin(), bc.type.end(), NodeCondition::traction);
      for (int v : vertices) bc.type[v] = NodeCondition::displacement;
    });
  };
  expect_error(only({0}), "leave 3 of the 6 rigid-body motions free");
  expect_error(only({0, 1}), "leave 1 of the 6 rigid-body motions free");
  EXPECT_NO_THROW(only({0, 1, 2})()) << "three vertices on a sphere are never collinear";
  // Normal conditions only, with the sphere's radial normals: the three rotations are free.
  expect_error(with([&](BoundaryConditions& bc) {
                 for (int j = 0; j < 42; ++j) {
                   bc.type[j] = NodeCondition::normal_displacement;
                   bc.normal.row(j) = mesh.V.row(j).normalized();
                 }
               }),
               "leave 3 of the 6 rigid-body motions free");
}

TEST(BemReferenceSolver, RefusesABadMeshOrMaterial) {
  TriMesh open = make_icosphere(1);
  open.F.conservativeResize(open.F.rows() - 1, 3);
  EXPECT_THROW(BemReferenceSolver(open, kMaterial), Error);
  EXPECT_THROW(BemReferenceSolver(make_icosphere(1), Material{3.0, 0.5}), UsageError);
  EXPECT_THROW(BemReferenceSolver(make_icosphere(1), Material{-1.0, 0.3}), UsageError);
}
