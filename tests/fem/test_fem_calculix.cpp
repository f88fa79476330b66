// The FEM backend against CalculiX on the same tetrahedral mesh with the same loads
// (agreement to 1e-6 relative, including an inhomogeneous case), and FEM vs BEM on
// the clamped-sphere problem of tests/support/calculix_support.h (the difference falls with refinement;
// the quadratic FEM on TetGen's mesh reproduces the CalculiX reference numbers of
// tests/golden/calculix_sphere_reference.csv). The ccx runs skip without ccx.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <fmt/core.h>

#include "calculix_support.h"
#include "fem_calculix.h"
#include "fem_fixtures.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/fem/fem_assembly.h"
#include "gf/fem/fem_greens_functions.h"

using namespace gf;
using namespace gf::test_fem;

namespace {

// Consistent nodal forces of the hat traction field Σ_j φ_j p_j (N x 3), computed here from the
// face formulas (independently of libgf's surface_load_matrix): linear faces A/12 (Σ p + p_a),
// quadratic faces test_ccx::six_node_face_loads.
Eigen::MatrixXd face_loads(const TetMesh& m, const Eigen::MatrixXd& p) {
  Eigen::MatrixXd f = Eigen::MatrixXd::Zero(m.num_nodes(), 3);
  for (int t = 0; t < m.surface_faces.rows(); ++t) {
    const int v[3] = {m.surface_faces(t, 0), m.surface_faces(t, 1), m.surface_faces(t, 2)};
    const Eigen::Vector3d p0 = m.nodes.row(v[0]), p1 = m.nodes.row(v[1]), p2 = m.nodes.row(v[2]);
    const double A = 0.5 * (p1 - p0).cross(p2 - p0).norm();
    for (int c = 0; c < 3; ++c) {
      if (m.order == 1) {
        const double sum = p(v[0], c) + p(v[1], c) + p(v[2], c);
        for (int k = 0; k < 3; ++k) f(v[k], c) += A / 12 * (sum + p(v[k], c));
      } else {
        const test_ccx::FaceLoads l = test_ccx::six_node_face_loads(A, p(v[0], c), p(v[1], c), p(v[2], c));
        for (int k = 0; k < 3; ++k) {
          f(v[k], c) += l.corner[static_cast<std::size_t>(k)];
          f(m.surface_face_mid[static_cast<std::size_t>(t)][static_cast<std::size_t>(k)], c) +=
              l.mid[static_cast<std::size_t>(k)];
        }
      }
    }
  }
  return f;
}

struct Case {
  const char* name;
  int order;
  std::vector<std::string> rules;  // material rules over the base material
};

void compare_with_calculix(const Case& cs) {
  const Sphere s = sphere(2);
  const int n = s.surface.num_vertices();
  const Material reference{2.0, 0.3};  // E-scaled units are checked too
  const TetMesh linear = tetrahedralise(s.surface, TetMeshOptions{1.5, 0.01, 1});
  const TetMesh m = cs.order == 2 ? make_quadratic(linear) : linear;
  FemGreensOptions opt;
  for (const std::string& r : cs.rules) opt.materials.regions.push_back(parse_material_rule(r, "test"));
  // Traction p at the free vertices (a smooth field) and gravity.
  Eigen::MatrixXd p = Eigen::MatrixXd::Zero(n, 3);
  for (int i = 0; i < n; ++i)
    if (!s.fixed[static_cast<std::size_t>(i)]) {
      const Eigen::Vector3d x = s.surface.V.row(i);
      p.row(i) << 0.3 * std::sin(2 * x[0]), 0.2 * x[1] * x[2], -0.5 * (x[2] + 1) * (x[2] + 1);
    }
  const Eigen::Vector3d gravity(0.05, 0.1, -0.4);
  GreensRequest request;
  request.columns = GreensColumns::none;
  request.specified = Eigen::MatrixXd::Zero(3 * n, 1);
  for (int i = 0; i < n; ++i) request.specified.block<3, 1>(3 * i, 0) = p.row(i).transpose() / reference.youngs_modulus;
  const FemGreensFunctions g = compute_fem_greens_functions(m, s.fixed, reference, request, opt);
  const Eigen::VectorXd v = g.gfs.responses.col(0) + g.gfs.body_force * (gravity / reference.youngs_modulus);

  // The same problem in CalculiX.
  MaterialLayout layout;
  layout.base = isotropic_material(reference.youngs_modulus, reference.poisson_ratio);
  layout.regions = opt.materials.regions;
  std::vector<FemMaterial> materials;
  for (int k = 0; k < layout.num_materials(); ++k) materials.push_back(layout.material(k));
  const std::vector<int> em = element_materials(m, layout);
  const std::vector<std::uint8_t> constrained = fem_constrained_nodes(m, s.fixed);
  const Eigen::MatrixXd loads = face_loads(m, p);
  const CcxResult cx =
      run_ccx(m, materials, em, constrained, loads, gravity, test::scratch(std::string("ccx_") + cs.name));

  // Displacements at the free vertices.
  double du = 0, umax = 0;
  for (int i = 0; i < n; ++i)
    if (!s.fixed[static_cast<std::size_t>(i)]) {
      du = std::max(du, (v.segment<3>(3 * i) - cx.u.row(i).transpose()).cwiseAbs().maxCoeff());
      umax = std::max(umax, cx.u.row(i).cwiseAbs().maxCoeff());
    }
  // Support tractions: the vertex reactions Tᵀ r, r = K u - f, against M_ff p_f. ccx's RF is the
  // internal force K u at the clamped nodes, so the loads there (the traction hats' shares, which
  // the deck leaves out, and gravity, which it applies) are subtracted.
  const Eigen::SparseMatrix<double> T = surface_vertex_transfer(m);
  const Eigen::VectorXd body = body_load_vector(m);
  Eigen::MatrixXd r = cx.rf;
  for (int a = 0; a < m.num_nodes(); ++a)
    if (constrained[static_cast<std::size_t>(a)]) r.row(a) -= loads.row(a) + body[a] * gravity.transpose();
  const Eigen::MatrixXd rt = Eigen::MatrixXd(T.transpose() * r);
  const Eigen::MatrixXd M = Eigen::MatrixXd(boundary_mass_matrix(s.surface));
  Eigen::MatrixXd pf = Eigen::MatrixXd::Zero(n, 3);
  for (int i = 0; i < n; ++i)
    if (s.fixed[static_cast<std::size_t>(i)]) pf.row(i) = reference.youngs_modulus * v.segment<3>(3 * i).transpose();
  const Eigen::MatrixXd mp = M * pf;
  double dr = 0, rmax = 0;
  Eigen::Vector3d total_rf = Eigen::Vector3d::Zero(), total_mp = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i)
    if (s.fixed[static_cast<std::size_t>(i)]) {
      dr = std::max(dr, (mp.row(i) - rt.row(i)).cwiseAbs().maxCoeff());
      rmax = std::max(rmax, rt.row(i).cwiseAbs().maxCoeff());
      total_rf += rt.row(i).transpose();
      total_mp += mp.row(i).transpose();
    }
  std::printf("%s: %d tets, %d nodes, materials:", cs.name, m.num_tets(), m.num_nodes());
  for (std::size_t k = 0; k < g.stats.tets_per_material.size(); ++k)
    std::printf(" %lld", static_cast<long long>(g.stats.tets_per_material[k]));
  std::printf("; vs ccx (%.1f s): displacement %.2e, support reaction %.2e (relative to max)\n", cx.seconds, du / umax,
              dr / rmax);
  std::printf("  total support force: ccx (%.6f %.6f %.6f), gf (%.6f %.6f %.6f)\n", total_rf[0], total_rf[1],
              total_rf[2], total_mp[0], total_mp[1], total_mp[2]);
  EXPECT_LT(du, 1e-6 * umax) << cs.name;
  EXPECT_LT(dr, 1e-6 * rmax) << cs.name;
}

}  // namespace

TEST(FemVsCalculix, LinearTetrahedraHomogeneous) {
  if (!have_ccx()) GTEST_SKIP() << "ccx not installed";
  compare_with_calculix({"linear_homogeneous", 1, {}});
}

TEST(FemVsCalculix, QuadraticTetrahedraHomogeneous) {
  if (!have_ccx()) GTEST_SKIP() << "ccx not installed";
  compare_with_calculix({"quadratic_homogeneous", 2, {}});
}

// A stiff core, a soft layer and an orthotropic cap: three materials beside the base.
TEST(FemVsCalculix, QuadraticTetrahedraInhomogeneousAndOrthotropic) {
  if (!have_ccx()) GTEST_SKIP() << "ccx not installed";
  compare_with_calculix(
      {"quadratic_inhomogeneous",
       2,
       {"sphere:0,0,0.1,0.5=40,0.25", "z<-0.3=0.5,0.45", "z>0.6=ortho:6,2,1,0.2,0.3,0.25,1.2,0.8,0.6"}});
}

TEST(FemVsCalculix, LinearTetrahedraInhomogeneous) {
  if (!have_ccx()) GTEST_SKIP() << "ccx not installed";
  compare_with_calculix({"linear_inhomogeneous", 1, {"x>0.2=10,0.3", "sphere:0,0,0,0.4=100,0.2"}});
}

// ------------------------------------------------------------------------------------------------
// FEM vs BEM on the clamped sphere (tests/support/calculix_support.h), refinements 0 and 1 (162, 642
// vertices). The quadratic FEM on libtet's mesh with the CalculiX pipeline's switches reproduces
// the golden CalculiX numbers (the same mesh, the same C3D10 discretisation; the golden run used
// ccx's iterative solver, converged to about 5e-5), and the FEM-BEM difference falls.

namespace {
struct CapFem {
  double top_uz = 0, mean_uz = 0;
  int tets = 0, nodes = 0;
};
CapFem solve_cap_fem(const test_ccx::CapMesh& c, int order) {
  const TetMeshOptions opt{1.4, std::stod(fmt::format("{:.6g}", test_ccx::max_tet_volume(c.mesh))), order};
  const TetMesh m = tetrahedralise(c.mesh, opt, "cap");
  const int n = c.mesh.num_vertices();
  GreensRequest r;
  r.columns = GreensColumns::none;
  r.body_force = false;
  r.specified = Eigen::MatrixXd::Zero(3 * n, 1);
  for (int j = 0; j < n; ++j)
    if (!c.fixed[static_cast<std::size_t>(j)]) r.specified(3 * j + 2, 0) = -test_ccx::peak_traction * c.density[j];
  const FemGreensFunctions g = compute_fem_greens_functions(m, c.fixed, test_ccx::material, r);
  Eigen::VectorXd uz(n);
  for (int j = 0; j < n; ++j) uz[j] = c.fixed[static_cast<std::size_t>(j)] ? 0.0 : g.gfs.responses(3 * j + 2, 0);
  CapFem out;
  out.top_uz = uz[c.top];
  out.mean_uz = test_ccx::surface_inner(c.mesh, c.density, uz) /
                test_ccx::surface_inner(c.mesh, c.density, Eigen::VectorXd::Ones(n));
  out.tets = m.num_tets();
  out.nodes = m.num_nodes();
  return out;
}
}  // namespace

TEST(FemVsBem, QuadraticFemReproducesCalculixAndApproachesTheBem) {
  const std::vector<test_ccx::GoldenRow> golden = test_ccx::read_golden(test_ccx::golden_path());
  double previous_top = INFINITY, previous_mean = INFINITY;
  for (int r = 0; r <= 1; ++r) {
    const test_ccx::CapMesh c = test_ccx::cap_mesh(r);
    const CapFem q = solve_cap_fem(c, 2), l = solve_cap_fem(c, 1);
    const test_ccx::Observables b = test_ccx::solve_bem(c);
    const test_ccx::GoldenRow& gold = golden[static_cast<std::size_t>(r)];
    ASSERT_EQ(gold.refinements, r);
    std::printf(
        "%d vertices: quadratic FEM %d tets, top u_z %.6f (ccx %.6f), mean %.6f | linear FEM top %.6f mean %.6f | "
        "BEM top %.6f mean %.6f\n",
        c.mesh.num_vertices(), q.tets, q.top_uz, gold.top_uz, q.mean_uz, l.top_uz, l.mean_uz, b.top_uz, b.mean_uz);
    if (q.tets == gold.tets) {  // libtet and the tetgen program made the same mesh
      EXPECT_EQ(q.nodes, gold.nodes);
      EXPECT_NEAR(q.top_uz, gold.top_uz, 2e-4 * std::abs(gold.top_uz));
    } else {
      std::printf("  (libtet made %d tets, the golden tetgen run %d: not the same mesh)\n", q.tets, gold.tets);
    }
    const double dt = std::abs(q.top_uz - b.top_uz) / std::abs(b.top_uz),
                 dm = std::abs(q.mean_uz - b.mean_uz) / std::abs(b.mean_uz);
    std::printf("  FEM-BEM difference: top %.2f%%, mean %.2f%%\n", 100 * dt, 100 * dm);
    EXPECT_LT(dt, previous_top);
    EXPECT_LT(dm, previous_mean);
    EXPECT_LT(dt, 0.2);
    previous_top = dt;
    previous_mean = dm;
  }
}

// The convergence study behind /work/notes/fem_report.md (opt-in: GF_RUN_FEM_CONVERGENCE=1, about
// 3 min and 1.5 GB): linear FEM at refinements 0-2 (162-2562 vertices, tets refined with the
// surface) against the BEM at 0-2, both Richardson-extrapolated; the quadratic FEM is CalculiX's
// golden sequence (the same mesh and discretisation, shown above at refinements 0 and 1).
TEST(FemVsBem, ExtrapolatedLimitsAgree) {
  const char* on = std::getenv("GF_RUN_FEM_CONVERGENCE");
  if (!on || !*on || std::string(on) == "0") GTEST_SKIP() << "set GF_RUN_FEM_CONVERGENCE=1 (about 3 minutes)";
  std::vector<CapFem> lin;
  std::vector<test_ccx::Observables> bem;
  for (int r = 0; r <= 2; ++r) {
    const test_ccx::CapMesh c = test_ccx::cap_mesh(r);
    lin.push_back(solve_cap_fem(c, 1));
    bem.push_back(test_ccx::solve_bem(c));
    std::printf("%d vertices: linear FEM %d tets top %.6f mean %.6f | BEM top %.6f mean %.6f\n", c.mesh.num_vertices(),
                lin.back().tets, lin.back().top_uz, lin.back().mean_uz, bem.back().top_uz, bem.back().mean_uz);
  }
  const std::vector<test_ccx::GoldenRow> golden = test_ccx::read_golden(test_ccx::golden_path());
  const std::size_t g = golden.size();
  for (int q = 0; q < 2; ++q) {
    const char* name = q == 0 ? "top u_z" : "mean u_z";
    auto L = [&](int r) {
      return q == 0 ? lin[static_cast<std::size_t>(r)].top_uz : lin[static_cast<std::size_t>(r)].mean_uz;
    };
    auto B = [&](int r) {
      return q == 0 ? bem[static_cast<std::size_t>(r)].top_uz : bem[static_cast<std::size_t>(r)].mean_uz;
    };
    auto Q = [&](std::size_t r) { return q == 0 ? golden[r].top_uz : golden[r].mean_uz; };
    const test_ccx::Richardson rl = test_ccx::richardson(L(0), L(1), L(2)), rb = test_ccx::richardson(B(0), B(1), B(2));
    const test_ccx::Richardson rq = test_ccx::richardson(Q(g - 3), Q(g - 2), Q(g - 1));
    std::printf(
        "%s: linear FEM order %.3f limit %.6f | BEM order %.3f limit %.6f | quadratic FEM (ccx) order %.3f "
        "limit %.6f | linear-BEM %.2f%%, quadratic-BEM %.2f%%\n",
        name, rl.order, rl.limit, rb.order, rb.limit, rq.order, rq.limit,
        100 * std::abs(rl.limit - rb.limit) / std::abs(rb.limit),
        100 * std::abs(rq.limit - rb.limit) / std::abs(rb.limit));
    EXPECT_LT(std::abs(rq.limit - rb.limit), 0.01 * std::abs(rb.limit)) << name;
    EXPECT_LT(std::abs(rl.limit - rb.limit), 0.01 * std::abs(rb.limit)) << name;
  }
}
