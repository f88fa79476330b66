// The precomputation library in process: precompute() against the solvers it dispatches to, its
// memory plan and refusals, and the discretisation record's writer and reader (the text of files
// written before the record had a reader, read back and written again byte for byte).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "error_message.h"
#include "formats/greens_file.h"
#include "formats/mesh_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/error.h"
#include "gf/fem/fem_greens_functions.h"
#include "gf/mesh/closed_manifold.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/mesh/support.h"
#include "gf/precompute/discretisation.h"
#include "gf/precompute/precompute.h"
#include "test_support.h"

using namespace gf;

namespace {

// A 42-vertex Loop sphere standing on its lower half.
formats::MeshFile sphere_mesh_file(bool with_support = true) {
  formats::MeshFile m;
  const TriMesh base = make_icosahedron();
  m.topology = check_closed_manifold(base, "ico");
  m.mesh = loop_subdivide(base, 1);
  if (with_support) m.support = select_support(m.mesh, {"z<0"}, "ico");
  return m;
}

// Records as gf-precompute wrote them into gf-greens files (h5dump of /greens/discretisation).
const std::string bem_record =
    R"j({"elements": "flat linear triangles (hat functions for u and p)", "collocation": "vertices", "duffy_points": 8, )j"
    R"j("skinny_ratio": 1.5, "near_factor": 2, "max_near_depth": 6, "far_rule": "7-point", "solver": "LAPACK dgetrf/dgetrs (OpenBLAS)"})j";
const std::string fem_record_tail =
    R"j("reference_youngs_modulus": 1, "loads": "consistent nodal forces of hat tractions (free columns), of the body force (B)", )j"
    R"j("support_tractions": "M_ff p = reactions (hat-projected), M the boundary mass matrix", "solver": "CHOLMOD supernodal Cholesky )j"
    R"j(of the reduced stiffness (multi-RHS solves)", "ordering": "AMD", "factor_nonzeros": 19740, "rcond": "1 / (||K||_1 est )j"
    R"j(||K^-1||_1), Hager-Higham estimator (LAPACK dlacn2) with solves"})j";
const std::string fem_record_head =
    R"j({"elements": "4-node linear tetrahedra", "mesher": "TetGen 1.5 (surface kept: no Steiner points on the boundary)", )j"
    R"j("tetgen_switches": "pYzQq1.5a0.05", "radius_edge_ratio_bound": 1.5, "max_volume_bound": 0.05, "tetrahedra": 470, )j"
    R"j("nodes": 177, "dofs": 531, "constrained_dofs": 93, "max_radius_edge_ratio": 1.4766865269636285, )j"
    R"j("min_dihedral_degrees": 9.999134567727594, "volume": 1.5009575791169385, )j";
const std::string fem_record =
    fem_record_head + R"j("materials": ["base: isotropic E=1 nu=0.3 (470 tetrahedra)"], )j" + fem_record_tail;
const std::string fem_layered_record = fem_record_head +
                                       R"j("materials": ["base: isotropic E=1 nu=0.3 (439 tetrahedra)", )j"
                                       R"j("sphere:0,0,0,0.4: isotropic E=20 nu=0.3 (31 tetrahedra)"], )j" +
                                       fem_record_tail;
const std::string fem_orthotropic_record =
    fem_record_head +
    R"j("materials": ["base: orthotropic Ex=1 Ey=2 Ez=3 nu_xy=0.2 nu_xz=0.25 nu_yz=0.3 G_xy=0.5 G_xz=0.6 G_yz=0.7 (470 tetrahedra)"], )j" +
    fem_record_tail;

}  // namespace

TEST(Discretisation, ReadsTheRecordsOfExistingFilesAndWritesTheSameText) {
  const BemDiscretisation b = read_bem_discretisation(bem_record, "bem");
  EXPECT_EQ(b.quadrature.duffy_points, 8);
  EXPECT_EQ(b.quadrature.skinny_ratio, 1.5);
  EXPECT_EQ(b.quadrature.near_factor, 2.0);
  EXPECT_EQ(b.quadrature.max_near_depth, 6);
  EXPECT_EQ(to_json(b), bem_record);
  EXPECT_EQ(to_json(BemDiscretisation{}), bem_record) << "the default quadrature is what every BEM file records";

  for (const std::string& text : {fem_record, fem_layered_record, fem_orthotropic_record}) {
    const FemDiscretisation f = read_fem_discretisation(text, "fem");
    EXPECT_EQ(f.tets.order, 1);
    EXPECT_EQ(f.tets.radius_edge_ratio, 1.5);
    EXPECT_EQ(f.tets.max_volume, 0.05);
    EXPECT_EQ(f.tetgen_switches, "pYzQq1.5a0.05");
    EXPECT_EQ(f.tetrahedra, 470);
    EXPECT_EQ(f.nodes, 177);
    EXPECT_EQ(f.dofs, 531);
    EXPECT_EQ(f.constrained_dofs, 93);
    EXPECT_EQ(f.max_radius_edge_ratio, 1.4766865269636285);
    EXPECT_EQ(f.min_dihedral_degrees, 9.999134567727594);
    EXPECT_EQ(f.volume, 1.5009575791169385);
    EXPECT_EQ(f.reference_youngs_modulus, 1.0);
    EXPECT_EQ(f.ordering, "AMD");
    EXPECT_EQ(f.factor_nonzeros, 19740);
    EXPECT_EQ(to_json(f), text) << "read and written again, byte for byte";
  }
  EXPECT_EQ(read_fem_discretisation(fem_layered_record, "fem").materials.size(), 2u);
}

TEST(Discretisation, TellsAHomogeneousIsotropicSolidFromOthers) {
  EXPECT_TRUE(is_homogeneous_isotropic(read_fem_discretisation(fem_record, "fem"), 1.0, 0.3));
  EXPECT_FALSE(is_homogeneous_isotropic(read_fem_discretisation(fem_record, "fem"), 2.0, 0.3)) << "another modulus";
  EXPECT_FALSE(is_homogeneous_isotropic(read_fem_discretisation(fem_layered_record, "fem"), 1.0, 0.3)) << "a region";
  EXPECT_FALSE(is_homogeneous_isotropic(read_fem_discretisation(fem_orthotropic_record, "fem"), 1.0, 0.3))
      << "orthotropic";
}

TEST(Discretisation, RefusesRecordsItCannotRead) {
  EXPECT_NE(test::error_message([] {
              read_fem_discretisation("{}", "model.h5");
            }).find("model.h5: the discretisation record has no 'elements'"),
            std::string::npos);
  EXPECT_NE(test::error_message([] { read_fem_discretisation("", "m"); }).find("is not JSON"), std::string::npos);
  EXPECT_NE(test::error_message([] { read_fem_discretisation("[1, 2]", "m"); }).find("not a JSON object"),
            std::string::npos);
  EXPECT_NE(test::error_message([] { read_fem_discretisation(bem_record, "m"); }).find("not tetrahedra"),
            std::string::npos);
  EXPECT_NE(test::error_message([] { read_bem_discretisation(fem_record, "m"); }).find("not the BEM's"),
            std::string::npos);
  std::string no_bound = fem_record;
  no_bound.replace(no_bound.find("\"max_volume_bound\""), 18, "\"other_key\"");
  EXPECT_NE(test::error_message([&] { read_fem_discretisation(no_bound, "m"); }).find("has no 'max_volume_bound'"),
            std::string::npos);
  std::string text_count = fem_record;
  text_count.replace(text_count.find("\"tetrahedra\": 470"), 17, "\"tetrahedra\": \"470\"");
  EXPECT_NE(
      test::error_message([&] { read_fem_discretisation(text_count, "m"); }).find("'tetrahedra' is not an integer"),
      std::string::npos);
  // Non-finite numbers are written as null and read back as NaN.
  std::string null_quality = fem_record;
  null_quality.replace(null_quality.find("1.4766865269636285"), 18, "null");
  EXPECT_TRUE(std::isnan(read_fem_discretisation(null_quality, "m").max_radius_edge_ratio));
}

TEST(Precompute, BemIsTheLibrarySolveInDomainOrderWithItsRecord) {
  const formats::MeshFile m = sphere_mesh_file();
  PrecomputeOptions options;
  options.material = Material{2.0, 0.25};
  const PrecomputeResult r = precompute(m, options);
  const GreensFunctions direct =
      compute_greens_functions(m.mesh.finest_mesh(), m.support->fixed, Material{2.0, 0.25}, GreensRequest{});
  Eigen::MatrixXd expect = direct.xi;
  formats::permute_rows_to(r.greens.row_vertices, expect);
  EXPECT_EQ((r.greens.xi - expect).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(r.greens.method, "bem-linear-collocation");
  EXPECT_EQ(r.greens.columns, "free");
  EXPECT_EQ(r.greens.discretisation, bem_record);
  EXPECT_FALSE(r.fem);
  EXPECT_GT(r.planned_bytes, 3 * 42 * 8);
  const std::string t = precompute_timings_json(r);
  for (const char* key : {"\"vertices\": 42", "\"gf_columns\":", "\"predicted_bytes\":"})
    EXPECT_NE(t.find(key), std::string::npos) << t;
  EXPECT_EQ(t.find("\"method\""), std::string::npos) << "BEM timings name no method";
}

TEST(Precompute, HierarchicalColumnsOfOneLevel) {
  PrecomputeOptions options;
  options.level = 0;
  options.filter = HierarchicalFilter::butterfly;
  const PrecomputeResult r = precompute(sphere_mesh_file(), options);
  EXPECT_EQ(r.greens.columns, "hierarchical");
  EXPECT_EQ(r.greens.level, 0);
  EXPECT_EQ(r.greens.filter, HierarchicalFilter::butterfly);
  for (std::int32_t v : r.greens.column_vertices) EXPECT_LT(v, 12) << "level-0 vertices only";
  options.level = 1;  // L: the normal run
  EXPECT_EQ(precompute(sphere_mesh_file(), options).greens.columns, "free");
}

TEST(Precompute, FemRecordsItsMeshAndReadsBack) {
  PrecomputeOptions options;
  options.method = PrecomputeMethod::fem;
  options.tets = TetMeshOptions{1.5, 0.05, 1};  // linear (the default is quadratic)
  const PrecomputeResult r = precompute(sphere_mesh_file(), options);
  ASSERT_TRUE(r.fem);
  EXPECT_EQ(r.greens.method, "fem-linear-tet");
  const FemDiscretisation d = read_fem_discretisation(r.greens.discretisation, "fem");
  EXPECT_EQ(d.tetrahedra, r.fem->tets);
  EXPECT_EQ(d.tets.max_volume, 0.05);
  EXPECT_EQ(d.tetgen_switches, tetgen_switches(options.tets));
  EXPECT_TRUE(is_homogeneous_isotropic(d, 1.0, 0.3));
  EXPECT_EQ(to_json(d), r.greens.discretisation);
  EXPECT_NE(precompute_timings_json(r).find("\"method\": \"fem\""), std::string::npos);
  // An orthotropic base material is recorded as such.
  options.base_material = parse_orthotropic("1,2,3,0.2,0.25,0.3,0.5,0.6,0.7", "test");
  const PrecomputeResult o = precompute(sphere_mesh_file(), options);
  EXPECT_FALSE(is_homogeneous_isotropic(read_fem_discretisation(o.greens.discretisation, "fem"), 1.0, 0.3));
}

TEST(Precompute, RefusesBeforeComputing) {
  PrecomputeOptions options;
  options.name = "ico.mesh.h5";
  EXPECT_NE(test::error_message([&] {
              precompute(sphere_mesh_file(false), options);
            }).find("ico.mesh.h5: the mesh has no support"),
            std::string::npos);
  options.max_memory_bytes = 1 << 20;
  options.max_memory_name = "--max-memory";
  EXPECT_NE(test::error_message([&] {
              precompute(sphere_mesh_file(), options);
            }).find("but only 1.05 MB is allowed by --max-memory"),
            std::string::npos);
  options.max_memory_bytes.reset();
  options.level = 2;
  EXPECT_NE(test::error_message([&] {
              precompute(sphere_mesh_file(), options);
            }).find("level 2: ico.mesh.h5 has levels 0..1"),
            std::string::npos);
  options.level = 0;
  options.columns = GreensColumns::all_nodes;
  EXPECT_THROW(precompute(sphere_mesh_file(), options), UsageError);
  EXPECT_THROW(greens_columns_from_string("some"), UsageError);
  EXPECT_EQ(greens_columns_from_string(to_string(GreensColumns::none)), GreensColumns::none);
}

TEST(Precompute, ReadsSpecifiedFieldsOfTheRightShape) {
  const std::string path = test::scratch("specified.h5");
  const Eigen::MatrixXd spec = Eigen::MatrixXd::Random(3 * 42, 2);
  {
    h5::Writer w(path);
    w.write("/specified", spec.data(), h5::Dims{2, 3 * 42});
    w.commit();
  }
  const SpecifiedFields f = read_specified_fields(path, 42);
  EXPECT_EQ(f.fields, spec);
  EXPECT_EQ(f.sha256.size(), 64u);
  EXPECT_NE(test::error_message([&] { read_specified_fields(path, 12); }).find("/specified must have shape (k, 36)"),
            std::string::npos);
}
