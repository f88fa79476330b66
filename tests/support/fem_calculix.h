// CalculiX (ccx) on a given gf tetrahedral mesh, for the FEM backend's same-discretisation
// comparison (tests/fem/test_fem_calculix.cpp): the deck (C3D4 or C3D10 with the mesh's own node
// numbering, one element set per material, isotropic or orthotropic "engineering constants",
// clamped nodes, nodal loads, gravity), ccx's direct solver (SPOOLES), and its printed
// displacements and reaction forces.
#pragma once
#include <array>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gf/fem/fem_materials.h"
#include "gf/fem/tet_mesh.h"
#include "test_support.h"

namespace gf::test_fem {

inline bool have_ccx() { return test::run("command -v ccx").exit_code == 0; }

struct CcxResult {
  Eigen::MatrixXd u;   // N x 3, every node
  Eigen::MatrixXd rf;  // N x 3, reaction forces (constrained nodes; zero elsewhere)
  double seconds = 0;
};

// Reads a "<name> (...) for set NALL" block of a ccx .dat file: node id, three values.
inline Eigen::MatrixXd read_dat_block(const std::string& dat, const std::string& title, int nodes) {
  Eigen::MatrixXd v = Eigen::MatrixXd::Zero(nodes, 3);
  const std::size_t at = dat.find(title);
  if (at == std::string::npos) throw std::runtime_error("ccx .dat has no '" + title + "' block");
  std::istringstream in(dat.substr(at));
  std::string line;
  std::getline(in, line);
  int seen = 0;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    int id;
    double x, y, z;
    if (!(ls >> id >> x >> y >> z)) {
      if (seen > 0) break;
      continue;
    }
    if (id < 1 || id > nodes) throw std::runtime_error("ccx printed node " + std::to_string(id));
    v.row(id - 1) << x, y, z;
    ++seen;
  }
  return v;
}

// loads: N x 3 nodal forces; constrained: per node, clamped (u = 0); materials: per element set;
// element_material: per tetrahedron; gravity: body force per volume (density 1).
inline CcxResult run_ccx(const TetMesh& m, const std::vector<FemMaterial>& materials,
                         const std::vector<int>& element_material, const std::vector<std::uint8_t>& constrained,
                         const Eigen::MatrixXd& loads, const Eigen::Vector3d& gravity, const std::string& dir) {
  test::run("mkdir -p '" + dir + "'");
  std::ostringstream s;
  s << "** gf FEM backend comparison (tests/support/fem_calculix.h)\n*NODE, NSET=NALL\n";
  char line[256];
  for (int a = 0; a < m.num_nodes(); ++a) {
    // ccx reads at most 20 characters per number.
    std::snprintf(line, sizeof line, "%d, %.12e, %.12e, %.12e\n", a + 1, m.nodes(a, 0), m.nodes(a, 1), m.nodes(a, 2));
    s << line;
  }
  for (std::size_t k = 0; k < materials.size(); ++k) {
    bool any = false;
    for (int e = 0; e < m.num_tets(); ++e)
      any = any || element_material[static_cast<std::size_t>(e)] == static_cast<int>(k);
    if (!any) continue;
    s << "*ELEMENT, TYPE=" << (m.order == 2 ? "C3D10" : "C3D4") << ", ELSET=E" << k << "\n";
    for (int e = 0; e < m.num_tets(); ++e) {
      if (element_material[static_cast<std::size_t>(e)] != static_cast<int>(k)) continue;
      s << e + 1;
      for (int j = 0; j < m.nodes_per_tet(); ++j)  // at most 8 entries on the first line
        s << (j == 7 ? ",\n" : ", ") << m.tets(e, j) + 1;
      s << "\n";
    }
  }
  std::ostringstream t;
  t << s.str();
  t << "*ELSET, ELSET=EALL\n";
  for (std::size_t k = 0; k < materials.size(); ++k) {
    bool any = false;
    for (int e = 0; e < m.num_tets(); ++e)
      any = any || element_material[static_cast<std::size_t>(e)] == static_cast<int>(k);
    if (any) t << "E" << k << "\n";
  }
  t << "*NSET, NSET=NFIX\n";
  int count = 0;
  for (int a = 0; a < m.num_nodes(); ++a)
    if (constrained[static_cast<std::size_t>(a)]) t << a + 1 << (++count % 8 == 0 ? ",\n" : ", ");
  t << "\n";
  t.precision(17);
  for (std::size_t k = 0; k < materials.size(); ++k) {
    const FemMaterial& mat = materials[k];
    t << "*MATERIAL, NAME=M" << k << "\n";
    if (mat.orthotropic) {
      t << "*ELASTIC, TYPE=ENGINEERING CONSTANTS\n"
        << mat.ex << ", " << mat.ey << ", " << mat.ez << ", " << mat.nu_xy << ", " << mat.nu_xz << ", " << mat.nu_yz
        << ", " << mat.g_xy << ", " << mat.g_xz << "\n"
        << mat.g_yz << ", 0.\n";
    } else {
      t << "*ELASTIC\n" << mat.youngs << ", " << mat.poisson << "\n";
    }
    t << "*DENSITY\n1.\n";
  }
  for (std::size_t k = 0; k < materials.size(); ++k) {
    bool any = false;
    for (int e = 0; e < m.num_tets(); ++e)
      any = any || element_material[static_cast<std::size_t>(e)] == static_cast<int>(k);
    if (any) t << "*SOLID SECTION, ELSET=E" << k << ", MATERIAL=M" << k << "\n";
  }
  t << "*BOUNDARY\nNFIX, 1, 3, 0.\n*STEP\n*STATIC, SOLVER=SPOOLES\n*CLOAD\n";
  for (int a = 0; a < m.num_nodes(); ++a)
    for (int c = 0; c < 3; ++c)
      if (loads(a, c) != 0 && !constrained[static_cast<std::size_t>(a)]) {
        std::snprintf(line, sizeof line, "%d, %d, %.13e\n", a + 1, c + 1, loads(a, c));
        t << line;
      }
  if (gravity.norm() > 0) {
    const Eigen::Vector3d d = gravity.normalized();
    std::snprintf(line, sizeof line, "*DLOAD\nEALL, GRAV, %.13e, %.13e, %.13e, %.13e\n", gravity.norm(), d[0], d[1],
                  d[2]);
    t << line;
  }
  t << "*NODE PRINT, NSET=NALL\nU\n*NODE PRINT, NSET=NFIX\nRF\n*END STEP\n";
  test::write_text(dir + "/fem.inp", t.str());
  const auto t0 = std::chrono::steady_clock::now();
  const test::RunResult r = test::run("cd '" + dir + "' && OMP_NUM_THREADS=1 CCX_NPROC_EQUATION_SOLVER=1 ccx -i fem");
  CcxResult out;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string dat = test::file_exists(dir + "/fem.dat") ? test::read_text(dir + "/fem.dat") : "";
  if (r.exit_code != 0 || dat.find("displacements") == std::string::npos)
    throw std::runtime_error("ccx failed (exit " + std::to_string(r.exit_code) + "):\n" + r.out.substr(0, 4000) +
                             r.err);
  out.u = read_dat_block(dat, "displacements", m.num_nodes());
  out.rf = read_dat_block(dat, "forces", m.num_nodes());
  return out;
}

}  // namespace gf::test_fem
