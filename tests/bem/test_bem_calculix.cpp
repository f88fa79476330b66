// Independent-solver validation of the BEM (docs/algorithms.md §4, implementation notes): the clamped
// polyhedral sphere with a traction patch, solved by this BEM and by CalculiX (C3D10 on tetgen
// meshes of the same polyhedron), each refined three times and Richardson-extrapolated; the
// extrapolated limits must agree within 1%. The problem is defined in calculix_support.h; results
// and how to regenerate the CalculiX reference: docs/validation.md "BEM vs CalculiX".
//
// The CalculiX numbers live in tests/golden/calculix_sphere_reference.csv, so the comparison runs
// without ccx. CalculiX itself is rerun
//   - at refinements 0 and 1 (162, 642 surface vertices; seconds) whenever ccx and tetgen exist,
//   - at refinements 0-2 with GF_RUN_CALCULIX=1 (2562 vertices: about a minute), and also at 3
//     (10242 vertices, 1.19M tets: about half an hour) with GF_CALCULIX_MAX_REFINEMENT=3,
//   - and the golden file is rewritten with GF_RUN_CALCULIX=1 GF_WRITE_CALCULIX_GOLDEN=1
//     (refinements 0 .. GF_CALCULIX_MAX_REFINEMENT, default 2).
// The comparison extrapolates each sequence from its finest three levels.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "calculix_support.h"
#include "test_support.h"

using namespace gf;
using namespace gf::test_ccx;

namespace {

constexpr double agreement = 0.01;  // the acceptance criterion on the extrapolated limits

// BEM refinements 0 .. 2 (162, 642, 2562 vertices, about 10 s); GF_BEM_MAX_REFINEMENT=3 adds
// 10242 vertices (a 7.5 GB dense matrix, about 10 min on 2 cores) and extrapolates from 1, 2, 3.
int bem_levels() {
  const char* m = std::getenv("GF_BEM_MAX_REFINEMENT");
  return 1 + (m && *m ? std::max(2, std::atoi(m)) : 2);
}

bool env_flag(const char* name) {
  const char* v = std::getenv(name);
  return v && *v && std::string(v) != "0";
}

const std::vector<Observables>& bem_sequence() {
  static const std::vector<Observables> seq = [] {
    std::vector<Observables> s;
    for (int r = 0; r < bem_levels(); ++r) {
      const CapMesh c = cap_mesh(r);
      s.push_back(solve_bem(c));
      std::printf("BEM, %d vertices (%d fixed): top u_z %.6f, mean u_z %.6f, %.1f s\n", c.mesh.num_vertices(),
                  count_fixed(c), s.back().top_uz, s.back().mean_uz, s.back().seconds);
    }
    return s;
  }();
  return seq;
}

double rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

double area_of(const TriMesh& m, const std::vector<std::uint8_t>& faces) {
  double a = 0;
  for (int f = 0; f < m.num_faces(); ++f)
    if (faces[static_cast<std::size_t>(f)]) {
      const Eigen::Vector3d p0 = m.V.row(m.F(f, 0)), p1 = m.V.row(m.F(f, 1)), p2 = m.V.row(m.F(f, 2));
      a += 0.5 * (p1 - p0).cross(p2 - p0).norm();
    }
  return a;
}

}  // namespace

// The equivalent nodal loads of a linear density on a 6-node face equal ∫ N_a s dA, checked against
// a collapsed Gauss rule (exact for the cubic integrand).
TEST(CalculixValidation, SixNodeFaceLoadsAreConsistent) {
  const double t[4] = {-0.8611363115940526, -0.3399810435848563, 0.3399810435848563, 0.8611363115940526};
  const double w[4] = {0.3478548451374538, 0.6521451548625461, 0.6521451548625461, 0.3478548451374538};
  const double area = 0.37, s[3] = {0.2, 1.3, -0.45};
  std::array<double, 6> exact{};  // corners a, b, c; midside ab, bc, ca
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const double u = 0.5 * (1 + t[i]), v = 0.5 * (1 + t[j]);
      const double l1 = u, l2 = (1 - u) * v, l0 = 1 - l1 - l2;
      const double weight = 0.25 * w[i] * w[j] * (1 - u) * 2 * area;  // reference triangle area 1/2
      const double sh = s[0] * l0 + s[1] * l1 + s[2] * l2;
      const double N[6] = {l0 * (2 * l0 - 1), l1 * (2 * l1 - 1), l2 * (2 * l2 - 1),
                           4 * l0 * l1,       4 * l1 * l2,       4 * l2 * l0};
      for (int k = 0; k < 6; ++k) exact[static_cast<std::size_t>(k)] += weight * N[k] * sh;
    }
  const FaceLoads l = six_node_face_loads(area, s[0], s[1], s[2]);
  double total = 0;
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(l.corner[static_cast<std::size_t>(k)], exact[static_cast<std::size_t>(k)], 1e-14);
    EXPECT_NEAR(l.mid[static_cast<std::size_t>(k)], exact[static_cast<std::size_t>(k) + 3], 1e-14);
    total += l.corner[static_cast<std::size_t>(k)] + l.mid[static_cast<std::size_t>(k)];
  }
  EXPECT_NEAR(total, area * (s[0] + s[1] + s[2]) / 3, 1e-14);
}

// Flat refinement keeps the problem: the same clamped region (area), the same load field (total),
// the top vertex; and the CalculiX decks of the golden file carried the same total load.
TEST(CalculixValidation, ProblemIsTheSameAtEveryRefinement) {
  const std::vector<GoldenRow> golden = read_golden(golden_path());
  double area0 = 0, load0 = 0;
  const int expected_fixed[] = {23, 75, 269};
  for (int r = 0; r < 3; ++r) {
    const CapMesh c = cap_mesh(r);
    EXPECT_EQ(c.mesh.num_vertices(), 10 * (16 << (2 * r)) + 2);
    EXPECT_EQ(count_fixed(c), expected_fixed[r]);
    EXPECT_NEAR(c.mesh.V(c.top, 2), 1.0, 1e-15);
    const double area = area_of(c.mesh, c.clamped_face);
    const double load = surface_inner(c.mesh, c.density, Eigen::VectorXd::Ones(c.mesh.num_vertices()));
    if (r == 0) {
      area0 = area;
      load0 = load;
    }
    EXPECT_NEAR(area, area0, 1e-13);
    EXPECT_NEAR(load, load0, 1e-13);
    for (const GoldenRow& g : golden)
      if (g.refinements == r) {
        EXPECT_EQ(g.surface_vertices, c.mesh.num_vertices());
        EXPECT_NEAR(g.load, load, 1e-8 * load) << "refinement " << r;  // consistent loads sum to ∫ s
      }
  }
  std::printf("clamped area %.6f, total load / P %.6f\n", area0, load0);
}

// The acceptance criterion: the BEM sequence, computed now, against the CalculiX reference.
TEST(CalculixValidation, ExtrapolatedLimitsAgreeWithCalculix) {
  const std::vector<GoldenRow> golden = read_golden(golden_path());
  ASSERT_GE(golden.size(), 3u) << "the golden file needs three refinements";
  for (std::size_t k = 1; k < golden.size(); ++k) ASSERT_EQ(golden[k].refinements, golden[k - 1].refinements + 1);
  const std::vector<Observables>& bem = bem_sequence();

  std::printf("%-6s %-8s %-9s | %-11s %-11s %-7s | %-11s %-11s %-7s\n", "refine", "vertices", "tets", "BEM top",
              "ccx top", "diff", "BEM mean", "ccx mean", "diff");
  for (const GoldenRow& g : golden) {
    if (g.refinements >= static_cast<int>(bem.size())) {
      std::printf("%-6d %-8d %-9d | %-11s %-11.6f %-7s | %-11s %-11.6f %-7s\n", g.refinements, g.surface_vertices,
                  g.tets, "-", g.top_uz, "", "-", g.mean_uz, "");
      continue;
    }
    const Observables b = bem[static_cast<std::size_t>(g.refinements)];
    std::printf("%-6d %-8d %-9d | %-11.6f %-11.6f %6.2f%% | %-11.6f %-11.6f %6.2f%%\n", g.refinements,
                g.surface_vertices, g.tets, b.top_uz, g.top_uz, 100 * (b.top_uz - g.top_uz) / std::abs(g.top_uz),
                b.mean_uz, g.mean_uz, 100 * (b.mean_uz - g.mean_uz) / std::abs(g.mean_uz));
  }

  struct Quantity {
    const char* name;
    double Observables::*bem_field;
    double GoldenRow::*fem_field;
  };
  for (const Quantity q : {Quantity{"top u_z", &Observables::top_uz, &GoldenRow::top_uz},
                           Quantity{"mean u_z", &Observables::mean_uz, &GoldenRow::mean_uz}}) {
    // Each sequence's finest three levels.
    const std::size_t m = bem.size(), n = golden.size();
    const Richardson rb = richardson(bem[m - 3].*q.bem_field, bem[m - 2].*q.bem_field, bem[m - 1].*q.bem_field);
    const Richardson rf =
        richardson(golden[n - 3].*q.fem_field, golden[n - 2].*q.fem_field, golden[n - 1].*q.fem_field);
    // Earlier triples, when a sequence has more than three levels (stability of order and limit).
    for (std::size_t k = 0; k + 3 < m; ++k) {
      const Richardson e = richardson(bem[k].*q.bem_field, bem[k + 1].*q.bem_field, bem[k + 2].*q.bem_field);
      std::printf("%s: BEM refinements %zu-%zu: order %.3f limit %.6f\n", q.name, k, k + 2, e.order, e.limit);
    }
    for (std::size_t k = 0; k + 3 < n; ++k) {
      const Richardson e = richardson(golden[k].*q.fem_field, golden[k + 1].*q.fem_field, golden[k + 2].*q.fem_field);
      std::printf("%s: CalculiX refinements %d-%d: order %.3f limit %.6f\n", q.name, golden[k].refinements,
                  golden[k + 2].refinements, e.order, e.limit);
    }
    const double diff = rel(rb.limit, rf.limit);
    std::printf("%s: BEM order %.3f limit %.6f | CalculiX order %.3f limit %.6f | limits differ %.3f%%\n", q.name,
                rb.order, rb.limit, rf.order, rf.limit, 100 * diff);
    // Both in the asymptotic range: monotone, order near the clamped-junction value (~0.9-1.1).
    EXPECT_GT(rb.order, 0.7) << q.name;
    EXPECT_LT(rb.order, 1.5) << q.name;
    EXPECT_GT(rf.order, 0.7) << q.name;
    EXPECT_LT(rf.order, 1.5) << q.name;
    EXPECT_LT(diff, agreement) << q.name << ": BEM " << rb.limit << " vs CalculiX " << rf.limit;
    // And the raw difference falls with refinement (compare like with like).
    double previous = INFINITY;
    for (const GoldenRow& g : golden)
      if (g.refinements < static_cast<int>(m)) {
        const double d = rel(bem[static_cast<std::size_t>(g.refinements)].*q.bem_field, g.*q.fem_field);
        EXPECT_LT(d, previous) << q.name << " at refinement " << g.refinements;
        previous = d;
      }
  }
}

// CalculiX itself, rerun and compared with the golden file (same tetgen and ccx: same mesh, same
// numbers). Skipped without ccx or tetgen.
TEST(CalculixValidation, CalculixReproducesTheGoldenFile) {
  if (!have_calculix()) GTEST_SKIP() << "ccx or tetgen not installed (the comparison above still ran)";
  const bool full = env_flag("GF_RUN_CALCULIX");
  const bool write = full && env_flag("GF_WRITE_CALCULIX_GOLDEN");
  std::vector<GoldenRow> golden;
  if (!write) golden = read_golden(golden_path());
  // Refinement 3 (1.19M tets) takes about half an hour and 6.5 GB: only when asked for by name.
  const char* m = std::getenv("GF_CALCULIX_MAX_REFINEMENT");
  const int asked = m && *m ? std::atoi(m) : 2;
  const int max_r = !full ? 1 : write ? asked : std::min(asked, golden.back().refinements);
  std::printf(
      "rerunning CalculiX at refinements 0-%d (GF_RUN_CALCULIX=1: up to 2, "
      "GF_CALCULIX_MAX_REFINEMENT=3: also 3)\n",
      max_r);
  std::vector<GoldenRow> rows;
  for (int r = 0; r <= max_r; ++r) {
    const CapMesh c = cap_mesh(r);
    const FemResult f = solve_calculix(c, test::scratch("calculix_r" + std::to_string(r)));
    GoldenRow row{r,          c.mesh.num_vertices(),           f.tets, f.nodes, f.obs.top_uz, f.obs.mean_uz,
                  f.obs.load, f.tetgen_seconds + f.ccx_seconds};
    std::printf(
        "CalculiX, %d surface vertices: %d tets, %d nodes (%d clamped): top u_z %.6f, mean u_z %.6f; "
        "tetgen %.1f s, ccx %.1f s\n",
        row.surface_vertices, f.tets, f.nodes, f.clamped_nodes, row.top_uz, row.mean_uz, f.tetgen_seconds,
        f.ccx_seconds);
    rows.push_back(row);
    if (write) continue;
    const GoldenRow* g = nullptr;
    for (const GoldenRow& x : golden)
      if (x.refinements == r) g = &x;
    ASSERT_NE(g, nullptr) << "refinement " << r << " missing from the golden file";
    const std::string hint =
        " (a different tetgen or ccx version changes the mesh or the solve: regenerate on "
        "purpose, docs/validation.md)";
    EXPECT_EQ(row.tets, g->tets) << hint;
    EXPECT_EQ(row.nodes, g->nodes) << hint;
    EXPECT_NEAR(row.top_uz, g->top_uz, 1e-6 * std::abs(g->top_uz)) << hint;
    EXPECT_NEAR(row.mean_uz, g->mean_uz, 1e-6 * std::abs(g->mean_uz)) << hint;
    EXPECT_NEAR(row.load, g->load, 1e-8 * g->load);
  }
  if (write) {
    std::string version = test::run("ccx -v 2>&1 | grep -o 'Version [0-9.]*' | head -1").out;
    while (!version.empty() && (version.back() == '\n' || version.back() == ' ')) version.pop_back();
    const std::string comment =
        std::string(
            "# CalculiX reference for tests/bem/test_bem_calculix.cpp (docs/validation.md \"BEM vs CalculiX\").\n"
            "# Problem: tests/support/calculix_support.h. Regenerate with GF_RUN_CALCULIX=1 "
            "GF_WRITE_CALCULIX_GOLDEN=1\n"
            "# build/bin/test_bem_calculix --gtest_filter='*Golden*'. tetgen 1.5.0 -pYq1.4a<V>Q, C3D10 (midside nodes\n"
            "# at edge midpoints), *STATIC SOLVER=ITERATIVE CHOLESKY, 1 thread; ") +
        "ccx " + (version.empty() ? std::string("version unknown") : version) + ".\n" +
        "# seconds = tetgen + ccx wall time on the machine that wrote the file.\n";
    test::write_text(golden_path(), golden_text(rows, comment));
    std::printf("wrote %s\n", golden_path().c_str());
  }
}
