// Independent-solver validation of the BEM against CalculiX (C3D10) on a clamped polyhedral
// sphere with a traction patch (docs/validation.md "BEM vs CalculiX"). Header-only test code:
// the problem, its meshes at each refinement, the BEM solve, the tetgen + ccx pipeline, the
// Richardson extrapolation and the golden CSV.
//
// The problem, identical in both methods at every refinement r:
//   geometry  the 162-vertex icosphere (make_icosphere(2), unit radius) as a fixed polyhedron,
//             refined r times by flat 1->4 splits (refine_flat, no projection);
//   support   Γu = the union of the 162-vertex base triangles whose three corners have z < -0.7,
//             clamped (u = 0). A level-r triangle is clamped when its base parent is, a vertex is
//             fixed when it belongs to a clamped triangle (the closed region). Defining Γu by base
//             triangles keeps the Dirichlet region the same set at every level, so refinement
//             converges to one continuous problem (a vertex test z < -0.7 at each level would move
//             the Dirichlet/Neumann junction by O(h) irregularly from level to level);
//   load      the traction p = -P s e_z, P = 1, where s is the piecewise-linear field on the
//             162-vertex base triangles interpolating s(z) = ((z - 0.7) / 0.3)² (z > 0.7, else 0)
//             at the base vertices. Flat refinement represents it exactly at every level (the
//             level-r nodal values are its values at the level-r vertices), so the load is the
//             same field at every refinement and in both methods: no load discretisation error
//             enters the convergence study. (Interpolating s(z) afresh at each level changed the
//             total load by 8% from 162 to 642 vertices and polluted the extrapolation.) The BEM
//             takes the nodal values p_j (hat functions); CalculiX takes the consistent nodal
//             forces of the same piecewise-linear p on the 6-node faces of the C3D10 mesh,
//             F_a = ∫ N_a p dA (exact, below);
//   material  E = 1, ν = 0.3 (the BEM in E-scaled units is the same numbers).
// Quantities: the z-displacement of the top vertex (0, 0, 1), and the load-weighted mean
// z-displacement  ū = ∫ s_h u_z dA / ∫ s_h dA  (BEM: exact for piecewise-linear s_h and u_h;
// FEM: Σ_a f_a u_a / Σ_a f_a with f_a = ∫ N_a s_h, exact for the quadratic u_h on the face).
#pragma once
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "gf/bem/bem_greens_functions.h"
#include "gf/core/material.h"
#include "gf/core/tri_mesh.h"
#include "gf/mesh/shapes.h"
#include "test_support.h"

namespace gf::test_ccx {

inline constexpr int base_icosphere_level = 2;  // 162 vertices
inline constexpr double clamp_z = -0.7;
inline constexpr double patch_z = 0.7;
inline constexpr double peak_traction = 1.0;  // P, same pressure unit as E
inline const Material material{1.0, 0.3};

// Traction density s(z) (dimensionless, 1 at the pole); the traction is -P s e_z.
inline double traction_density(double z) {
  if (z <= patch_z) return 0.0;
  const double t = (z - patch_z) / (1.0 - patch_z);
  return t * t;
}

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The surface at refinement r with its support and load.
struct CapMesh {
  int refinements = 0;
  TriMesh mesh;
  std::vector<std::uint8_t> clamped_face;  // per face: inside Γu
  std::vector<std::uint8_t> fixed;         // per vertex: on the closed Γu
  Eigen::VectorXd density;                 // s at each vertex (the base field; 0 on the support)
  int top = -1;                            // the vertex (0, 0, 1)
};

inline CapMesh cap_mesh(int refinements) {
  CapMesh c;
  c.refinements = refinements;
  c.mesh = make_icosphere(base_icosphere_level);
  c.clamped_face.resize(static_cast<std::size_t>(c.mesh.num_faces()));
  for (int f = 0; f < c.mesh.num_faces(); ++f) {
    bool all = true;
    for (int k = 0; k < 3; ++k) all = all && c.mesh.V(c.mesh.F(f, k), 2) < clamp_z;
    c.clamped_face[static_cast<std::size_t>(f)] = all;
  }
  c.density.resize(c.mesh.num_vertices());
  for (int j = 0; j < c.mesh.num_vertices(); ++j) c.density[j] = traction_density(c.mesh.V(j, 2));
  for (int r = 0; r < refinements; ++r) {
    TriMesh fine = refine_flat(c.mesh);
    Eigen::VectorXd density = Eigen::VectorXd::Constant(fine.num_vertices(), NAN);
    // refine_flat writes the four children of face f as faces 4 f .. 4 f + 3 (loop_subdivide.cpp);
    // checked here geometrically (each child's centroid lies inside its parent) so the test does
    // not silently depend on it.
    if (fine.num_faces() != 4 * c.mesh.num_faces()) throw std::runtime_error("refine_flat: unexpected face count");
    std::vector<std::uint8_t> child(static_cast<std::size_t>(fine.num_faces()));
    for (int f = 0; f < fine.num_faces(); ++f) {
      const int parent = f / 4;
      const Eigen::Vector3d a = c.mesh.V.row(c.mesh.F(parent, 0)), b = c.mesh.V.row(c.mesh.F(parent, 1)),
                            d = c.mesh.V.row(c.mesh.F(parent, 2));
      const Eigen::Vector3d g =
          (fine.V.row(fine.F(f, 0)) + fine.V.row(fine.F(f, 1)) + fine.V.row(fine.F(f, 2))).transpose() / 3.0;
      Eigen::Matrix3d T;
      T << b - a, d - a, (b - a).cross(d - a);
      const Eigen::Vector3d lam = T.inverse() * (g - a);
      if (lam[0] < -1e-12 || lam[1] < -1e-12 || lam[0] + lam[1] > 1 + 1e-12 || std::abs(lam[2]) > 1e-10)
        throw std::runtime_error("refine_flat: face " + std::to_string(f) + " is not a child of face " +
                                 std::to_string(parent));
      child[static_cast<std::size_t>(f)] = c.clamped_face[static_cast<std::size_t>(parent)];
      // The density stays the base mesh's piecewise-linear field: interpolate within the parent.
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d l = T.inverse() * (fine.V.row(fine.F(f, k)).transpose() - a);
        density[fine.F(f, k)] = (1 - l[0] - l[1]) * c.density[c.mesh.F(parent, 0)] +
                                l[0] * c.density[c.mesh.F(parent, 1)] + l[1] * c.density[c.mesh.F(parent, 2)];
      }
    }
    c.mesh = std::move(fine);
    c.clamped_face = std::move(child);
    c.density = std::move(density);
  }
  const int n = c.mesh.num_vertices();
  c.fixed.assign(static_cast<std::size_t>(n), 0);
  for (int f = 0; f < c.mesh.num_faces(); ++f)
    if (c.clamped_face[static_cast<std::size_t>(f)])
      for (int k = 0; k < 3; ++k) c.fixed[static_cast<std::size_t>(c.mesh.F(f, k))] = 1;
  for (int j = 0; j < n; ++j) {
    if (c.fixed[static_cast<std::size_t>(j)] && c.density[j] != 0) throw std::runtime_error("load on the support");
    if ((c.mesh.V.row(j) - Eigen::RowVector3d(0, 0, 1)).norm() < 1e-12) c.top = j;
  }
  if (c.top < 0) throw std::runtime_error("no vertex at (0, 0, 1)");
  return c;
}

inline int count_fixed(const CapMesh& c) {
  return static_cast<int>(std::count(c.fixed.begin(), c.fixed.end(), std::uint8_t{1}));
}

// ∫ f_h g_h over the surface for piecewise-linear nodal fields (per triangle A/12 (Σf Σg + Σ f g)).
inline double surface_inner(const TriMesh& m, const Eigen::VectorXd& f, const Eigen::VectorXd& g) {
  double total = 0;
  for (int t = 0; t < m.num_faces(); ++t) {
    const int i = m.F(t, 0), j = m.F(t, 1), k = m.F(t, 2);
    const Eigen::Vector3d p0 = m.V.row(i), p1 = m.V.row(j), p2 = m.V.row(k);
    const double area = 0.5 * (p1 - p0).cross(p2 - p0).norm();
    total += area / 12.0 * ((f[i] + f[j] + f[k]) * (g[i] + g[j] + g[k]) + f[i] * g[i] + f[j] * g[j] + f[k] * g[k]);
  }
  return total;
}

struct Observables {
  double top_uz = 0;   // u_z at (0, 0, 1)
  double mean_uz = 0;  // ∫ s_h u_z / ∫ s_h
  double load = 0;     // ∫ s_h dA (total load / P)
  double seconds = 0;
};

// ---------------------------------------------------------------------------------------------
// BEM: one right-hand side of the reference problem (no Ξ columns, no body force).

inline Observables solve_bem(const CapMesh& c) {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = c.mesh.num_vertices();
  GreensRequest request;
  request.columns = GreensColumns::none;
  request.body_force = false;
  request.specified = Eigen::MatrixXd::Zero(3 * n, 1);  // u = 0 on fixed vertices
  for (int j = 0; j < n; ++j)
    if (!c.fixed[static_cast<std::size_t>(j)])
      request.specified(3 * j + 2, 0) = -peak_traction * c.density[j] / material.youngs_modulus;  // p / E
  const GreensFunctions g = compute_greens_functions(c.mesh, c.fixed, material, request);
  Eigen::VectorXd uz(n);
  for (int j = 0; j < n; ++j) uz[j] = c.fixed[static_cast<std::size_t>(j)] ? 0.0 : g.responses(3 * j + 2, 0);
  Observables o;
  o.top_uz = uz[c.top];
  o.load = surface_inner(c.mesh, c.density, Eigen::VectorXd::Ones(n));
  o.mean_uz = surface_inner(c.mesh, c.density, uz) / o.load;
  o.seconds = seconds_since(t0);
  return o;
}

// ---------------------------------------------------------------------------------------------
// CalculiX: tetgen (linear tets, surface kept), C3D10 midside nodes, consistent loads, ccx.

// Consistent nodal loads of a linear density on a flat 6-node triangle of area A, corners a, b, c
// with values s_a, s_b, s_c, midside nodes ab, bc, ca. Quadratic shape functions N_a = λ_a (2λ_a -
// 1), N_ab = 4 λ_a λ_b; with ∫ λ_a^i λ_b^j λ_c^k dA = 2A i! j! k! / (i + j + k + 2)!:
//   ∫ N_a λ_a = A/30,   ∫ N_a λ_b = -A/60,   ∫ N_ab λ_a = 2A/15,   ∫ N_ab λ_c = A/15.
// Corners: A (s_a/30 - (s_b + s_c)/60); midside ab: A (2 (s_a + s_b) + s_c) / 15. They sum to
// A (s_a + s_b + s_c) / 3 = ∫ s_h dA.
struct FaceLoads {
  std::array<double, 3> corner;  // a, b, c
  std::array<double, 3> mid;     // ab, bc, ca
};
inline FaceLoads six_node_face_loads(double area, double sa, double sb, double sc) {
  FaceLoads l;
  l.corner = {area * (sa / 30 - (sb + sc) / 60), area * (sb / 30 - (sc + sa) / 60), area * (sc / 30 - (sa + sb) / 60)};
  l.mid = {area * (2 * (sa + sb) + sc) / 15, area * (2 * (sb + sc) + sa) / 15, area * (2 * (sc + sa) + sb) / 15};
  return l;
}

inline bool have_program(const std::string& name) { return test::run("command -v " + name).exit_code == 0; }
inline bool have_calculix() { return have_program("ccx") && have_program("tetgen"); }

// Maximum tetrahedron volume for tetgen (-a) at refinement r: that of a regular tetrahedron with
// the mean surface edge length h_r, so the interior is refined together with the surface (h_r
// halves per level, the volume bound falls by 8).
inline double max_tet_volume(const TriMesh& m) {
  double sum = 0;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) sum += (m.V.row(m.F(f, k)) - m.V.row(m.F(f, (k + 1) % 3))).norm();
  const double h = sum / (3.0 * m.num_faces());
  return h * h * h / (6.0 * std::sqrt(2.0));
}

struct FemResult {
  Observables obs;
  int nodes = 0, tets = 0, clamped_nodes = 0;
  double tetgen_seconds = 0, ccx_seconds = 0;
};

inline std::string read_or_throw(const std::string& path) {
  if (!test::file_exists(path)) throw std::runtime_error("missing " + path);
  return test::read_text(path);
}

// Lines of a tetgen .node/.ele file without comments.
inline std::vector<std::vector<double>> tetgen_rows(const std::string& text) {
  std::vector<std::vector<double>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::vector<double> row;
    double x;
    while (ls >> x) row.push_back(x);
    if (!row.empty()) rows.push_back(std::move(row));
  }
  return rows;
}

// Runs the whole FE pipeline for one refinement in `dir` (created). Throws std::runtime_error with
// the tool's output on failure.
// Equation solver: ccx's direct SPOOLES needs about 50 s and 0.7 GB at refinement 1 but more than
// 20 min and 9 GB at refinement 2 (145k tets), so the default is ccx's preconditioned conjugate
// gradient ("ITERATIVE CHOLESKY"); at refinements 0 and 1 it matches SPOOLES to 5e-5 or better in the
// compared quantities (docs/validation.md).
inline FemResult solve_calculix(const CapMesh& c, const std::string& dir,
                                const std::string& solver = "ITERATIVE CHOLESKY") {
  const std::string tetgen_quality = "1.4";
  FemResult res;
  test::run("mkdir -p '" + dir + "'");
  const TriMesh& m = c.mesh;
  const int n = m.num_vertices();
  // 1. The surface as a tetgen .smesh (1-based), the same triangles as the BEM.
  {
    std::ostringstream s;
    s.precision(17);
    s << n << " 3 0 0\n";
    for (int j = 0; j < n; ++j) s << j + 1 << ' ' << m.V(j, 0) << ' ' << m.V(j, 1) << ' ' << m.V(j, 2) << '\n';
    s << m.num_faces() << " 0\n";
    for (int f = 0; f < m.num_faces(); ++f)
      s << "3 " << m.F(f, 0) + 1 << ' ' << m.F(f, 1) + 1 << ' ' << m.F(f, 2) + 1 << '\n';
    s << "0\n0\n";
    test::write_text(dir + "/surface.smesh", s.str());
  }
  // 2. tetgen: -p PLC, -Y no Steiner points on the surface, -q quality, -a volume bound, -Q quiet.
  char volume[64];
  std::snprintf(volume, sizeof volume, "%.6g", max_tet_volume(m));
  auto t0 = std::chrono::steady_clock::now();
  const test::RunResult tg =
      test::run("cd '" + dir + "' && tetgen -pYq" + tetgen_quality + "a" + volume + "Q surface.smesh");
  res.tetgen_seconds = seconds_since(t0);
  if (tg.exit_code != 0) throw std::runtime_error("tetgen failed:\n" + tg.out + tg.err);
  const auto node_rows = tetgen_rows(read_or_throw(dir + "/surface.1.node"));
  const auto ele_rows = tetgen_rows(read_or_throw(dir + "/surface.1.ele"));
  if (node_rows.size() < 2 || ele_rows.size() < 2) throw std::runtime_error("tetgen output is empty");
  const int nv = static_cast<int>(node_rows[0][0]);
  const int nt = static_cast<int>(ele_rows[0][0]);
  const int first = static_cast<int>(node_rows[1][0]);  // index base of the output (1)
  std::vector<Eigen::Vector3d> X(static_cast<std::size_t>(nv));
  for (int i = 0; i < nv; ++i)
    X[static_cast<std::size_t>(i)] = {node_rows[i + 1][1], node_rows[i + 1][2], node_rows[i + 1][3]};
  // The input vertices must come back first, unchanged (tetgen keeps input points in order).
  for (int j = 0; j < n; ++j)
    if ((X[static_cast<std::size_t>(j)] - m.V.row(j).transpose()).norm() > 1e-12)
      throw std::runtime_error("tetgen moved or reordered surface vertex " + std::to_string(j));
  std::vector<std::array<int, 4>> tets(static_cast<std::size_t>(nt));
  for (int e = 0; e < nt; ++e)
    for (int k = 0; k < 4; ++k) tets[static_cast<std::size_t>(e)][k] = static_cast<int>(ele_rows[e + 1][k + 1]) - first;
  res.tets = nt;
  // 3. Quadratic tetrahedra: one midside node per edge at its midpoint (C3D10 order: corners 1-4,
  //    then edges 12, 23, 31, 14, 24, 34). Corners ordered for a positive volume.
  std::map<std::pair<int, int>, int> midside;
  auto mid = [&](int a, int b) {
    const auto key = std::minmax(a, b);
    auto it = midside.find(key);
    if (it != midside.end()) return it->second;
    const int id = static_cast<int>(X.size());
    X.push_back(0.5 * (X[static_cast<std::size_t>(a)] + X[static_cast<std::size_t>(b)]));
    midside.emplace(key, id);
    return id;
  };
  std::vector<std::array<int, 10>> c3d10(static_cast<std::size_t>(nt));
  for (int e = 0; e < nt; ++e) {
    auto t = tets[static_cast<std::size_t>(e)];
    const auto& p = X;
    const double vol6 = (p[t[1]] - p[t[0]]).cross(p[t[2]] - p[t[0]]).dot(p[t[3]] - p[t[0]]);
    if (vol6 < 0) std::swap(t[1], t[2]);
    c3d10[static_cast<std::size_t>(e)] = {t[0],
                                          t[1],
                                          t[2],
                                          t[3],
                                          mid(t[0], t[1]),
                                          mid(t[1], t[2]),
                                          mid(t[2], t[0]),
                                          mid(t[0], t[3]),
                                          mid(t[1], t[3]),
                                          mid(t[2], t[3])};
  }
  // Every surface triangle must be a tetrahedron face (the surface recovered without splits).
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k)
      if (!midside.count(std::minmax(m.F(f, k), m.F(f, (k + 1) % 3))))
        throw std::runtime_error("surface edge missing from the tetrahedral mesh (face " + std::to_string(f) + ")");
  // tetgen's boundary faces are exactly the input triangles (-Y: none split).
  if (static_cast<int>(tetgen_rows(read_or_throw(dir + "/surface.1.face"))[0][0]) != m.num_faces())
    throw std::runtime_error("tetgen changed the number of surface triangles");
  res.nodes = static_cast<int>(X.size());
  // 4. Support: corner and midside nodes of the clamped triangles.
  std::vector<std::uint8_t> clamp(X.size(), 0);
  for (int f = 0; f < m.num_faces(); ++f)
    if (c.clamped_face[static_cast<std::size_t>(f)])
      for (int k = 0; k < 3; ++k) {
        clamp[static_cast<std::size_t>(m.F(f, k))] = 1;
        clamp[static_cast<std::size_t>(midside.at(std::minmax(m.F(f, k), m.F(f, (k + 1) % 3))))] = 1;
      }
  // 5. Consistent loads of the linear density on each 6-node surface face (z component).
  std::vector<double> f_density(X.size(), 0.0);
  for (int f = 0; f < m.num_faces(); ++f) {
    const int a = m.F(f, 0), b = m.F(f, 1), cc = m.F(f, 2);
    const double sa = c.density[a], sb = c.density[b], sc = c.density[cc];
    if (sa == 0 && sb == 0 && sc == 0) continue;
    const Eigen::Vector3d p0 = m.V.row(a), p1 = m.V.row(b), p2 = m.V.row(cc);
    const FaceLoads l = six_node_face_loads(0.5 * (p1 - p0).cross(p2 - p0).norm(), sa, sb, sc);
    const int corner[3] = {a, b, cc};
    const int mids[3] = {midside.at(std::minmax(a, b)), midside.at(std::minmax(b, cc)), midside.at(std::minmax(cc, a))};
    for (int k = 0; k < 3; ++k) {
      f_density[static_cast<std::size_t>(corner[k])] += l.corner[static_cast<std::size_t>(k)];
      f_density[static_cast<std::size_t>(mids[k])] += l.mid[static_cast<std::size_t>(k)];
    }
  }
  // 6. The CalculiX deck (nodes 1-based).
  std::vector<int> out_nodes;  // loaded nodes and the top vertex
  {
    std::ostringstream s;
    s.precision(17);
    s << "** gf validation: clamped polyhedral sphere, traction patch (tests/support/calculix_support.h)\n*NODE, "
         "NSET=NALL\n";
    // ccx reads at most 20 characters per number: 13 significant digits in e-format.
    for (std::size_t i = 0; i < X.size(); ++i) {
      char line[128];
      std::snprintf(line, sizeof line, "%zu, %.12e, %.12e, %.12e\n", i + 1, X[i][0], X[i][1], X[i][2]);
      s << line;
    }
    s << "*ELEMENT, TYPE=C3D10, ELSET=EALL\n";
    for (int e = 0; e < nt; ++e) {
      const auto& el = c3d10[static_cast<std::size_t>(e)];
      s << e + 1;  // 8 entries on the first line, the last 3 nodes on a continuation line
      for (int k = 0; k < 7; ++k) s << ", " << el[k] + 1;
      s << ",\n" << el[7] + 1 << ", " << el[8] + 1 << ", " << el[9] + 1 << '\n';
    }
    s << "*NSET, NSET=NFIX\n";
    int count = 0;
    for (std::size_t i = 0; i < X.size(); ++i)
      if (clamp[i]) {
        s << i + 1 << (++count % 8 == 0 ? ",\n" : ", ");
        ++res.clamped_nodes;
      }
    s << "\n*NSET, NSET=NOUT\n";
    for (std::size_t i = 0; i < X.size(); ++i)
      if (f_density[i] != 0 || static_cast<int>(i) == c.top) out_nodes.push_back(static_cast<int>(i));
    for (std::size_t k = 0; k < out_nodes.size(); ++k) s << out_nodes[k] + 1 << ((k + 1) % 8 == 0 ? ",\n" : ", ");
    s << "\n*MATERIAL, NAME=M\n*ELASTIC\n" << material.youngs_modulus << ", " << material.poisson_ratio << '\n';
    s << "*SOLID SECTION, ELSET=EALL, MATERIAL=M\n*BOUNDARY\nNFIX, 1, 3, 0.\n*STEP\n*STATIC, SOLVER=" << solver
      << "\n*CLOAD\n";
    for (std::size_t i = 0; i < X.size(); ++i)
      if (f_density[i] != 0) {
        char line[64];
        std::snprintf(line, sizeof line, "%zu, 3, %.12e\n", i + 1, -peak_traction * f_density[i]);
        s << line;
      }
    s << "*NODE PRINT, NSET=NOUT\nU\n*END STEP\n";
    test::write_text(dir + "/cap.inp", s.str());
  }
  // 7. ccx and its .dat (displacements of NOUT).
  t0 = std::chrono::steady_clock::now();
  const char* threads = std::getenv("GF_CCX_THREADS");
  const std::string nproc = threads && *threads ? threads : "1";
  const test::RunResult cx =
      test::run("cd '" + dir + "' && OMP_NUM_THREADS=" + nproc + " CCX_NPROC_EQUATION_SOLVER=" + nproc + " ccx -i cap");
  res.ccx_seconds = seconds_since(t0);
  const std::string dat = test::file_exists(dir + "/cap.dat") ? test::read_text(dir + "/cap.dat") : "";
  if (cx.exit_code != 0 || dat.find("displacements") == std::string::npos)
    throw std::runtime_error("ccx failed (exit " + std::to_string(cx.exit_code) + "):\n" + cx.out.substr(0, 4000) +
                             cx.err);
  std::map<int, Eigen::Vector3d> u;
  {
    std::istringstream in(dat.substr(dat.find("displacements")));
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::istringstream ls(line);
      int id;
      double x, y, z;
      if (ls >> id >> x >> y >> z) u[id - 1] = {x, y, z};
    }
  }
  for (int i : out_nodes)
    if (!u.count(i)) throw std::runtime_error("ccx printed no displacement for node " + std::to_string(i + 1));
  double work = 0, load = 0;
  for (int i : out_nodes) {
    work += f_density[static_cast<std::size_t>(i)] * u.at(i)[2];
    load += f_density[static_cast<std::size_t>(i)];
  }
  res.obs.top_uz = u.at(c.top)[2];
  res.obs.mean_uz = work / load;
  res.obs.load = load;
  res.obs.seconds = res.tetgen_seconds + res.ccx_seconds;
  return res;
}

// ---------------------------------------------------------------------------------------------
// Richardson extrapolation of q(h) = q* + C h^p from three levels h, h/2, h/4.

struct Richardson {
  double order = NAN;  // observed p
  double limit = NAN;  // q*
};
inline Richardson richardson(double q1, double q2, double q3) {
  Richardson r;
  const double ratio = (q1 - q2) / (q2 - q3);
  r.order = std::log2(ratio);
  r.limit = q3 + (q3 - q2) / (ratio - 1.0);  // 2^p - 1 = ratio - 1
  return r;
}
inline double richardson_fixed_order(double q2, double q3, double order) {
  return q3 + (q3 - q2) / (std::pow(2.0, order) - 1.0);
}

// ---------------------------------------------------------------------------------------------
// Golden file: tests/golden/calculix_sphere_reference.csv, '#' comments, then
//   refinements,surface_vertices,tets,nodes,top_uz,mean_uz,load,seconds

struct GoldenRow {
  int refinements = 0, surface_vertices = 0, tets = 0, nodes = 0;
  double top_uz = 0, mean_uz = 0, load = 0, seconds = 0;
};
inline std::string golden_path() { return test::source_path("tests/golden/calculix_sphere_reference.csv"); }

inline std::vector<GoldenRow> read_golden(const std::string& path) {
  std::vector<GoldenRow> rows;
  std::istringstream in(read_or_throw(path));
  std::string line;
  bool header = false;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (!header) {
      header = true;  // column names
      continue;
    }
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ls(line);
    GoldenRow r;
    if (!(ls >> r.refinements >> r.surface_vertices >> r.tets >> r.nodes >> r.top_uz >> r.mean_uz >> r.load >>
          r.seconds))
      throw std::runtime_error("bad golden line: " + line);
    rows.push_back(r);
  }
  return rows;
}

inline std::string golden_text(const std::vector<GoldenRow>& rows, const std::string& comment) {
  std::ostringstream s;
  s << comment;
  s << "refinements,surface_vertices,tets,nodes,top_uz,mean_uz,load,seconds\n";
  for (const GoldenRow& r : rows) {
    char line[256];
    std::snprintf(line, sizeof line, "%d,%d,%d,%d,%.9e,%.9e,%.9e,%.1f\n", r.refinements, r.surface_vertices, r.tets,
                  r.nodes, r.top_uz, r.mean_uz, r.load, r.seconds);
    s << line;
  }
  return s.str();
}

}  // namespace gf::test_ccx
