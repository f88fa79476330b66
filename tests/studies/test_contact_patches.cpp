// The contact-patch conditioning study (gf/studies/contact_patches.h) on the 642-vertex Loop sphere
// (tests/support/sphere_models.h): patch selection, cond_1 against an independent computation, the
// errors of a model against itself and of thresholded GFs against the dense ones, the sphere run,
// and the refusals.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <set>
#include <string>

#include <fmt/core.h>
#include <Eigen/LU>
#include <Eigen/SVD>

#include "error_message.h"
#include "formats/sparse_greens_file.h"
#include "gf/core/error.h"
#include "gf/models/compressed_models.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/greens_operator.h"
#include "gf/studies/contact_patches.h"
#include "sphere_models.h"

using namespace gf;

namespace {

std::shared_ptr<const formats::GreensFile> greens(int levels = 3) { return test::sphere_model(levels).greens; }

std::shared_ptr<const GreensOperator> dense(int levels = 3) {
  return std::make_shared<DenseGreensOperator>(greens(levels));
}

// The sphere's GFs thresholded at ε (lifted Linear wavelets, float32 blocks).
std::shared_ptr<const GreensOperator> thresholded(double epsilon, int near_field_rings = 4) {
  const formats::WaveletGreensFile w = wavelet_transform_model(*greens(), {});
  return std::make_shared<WaveletGreensOperator>(
      threshold_wavelet_model(w, {.epsilon = epsilon, .near_field_rings = near_field_rings}));
}

// Finest-mesh edges as (low, high) pairs.
std::set<std::pair<std::int32_t, std::int32_t>> edges(const MultiresMesh& mesh) {
  std::set<std::pair<std::int32_t, std::int32_t>> e;
  const MatrixX3i& F = mesh.faces.back();
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) e.insert(std::minmax(F(f, k), F(f, (k + 1) % 3)));
  return e;
}

// Area-weighted outward vertex normals of the finest mesh, computed here from the faces.
Eigen::MatrixXd normals_of(const MultiresMesh& mesh) {
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(mesh.num_vertices(), 3);
  const MatrixX3i& F = mesh.faces.back();
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = mesh.V.row(F(f, 0)), b = mesh.V.row(F(f, 1)), c = mesh.V.row(F(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    for (int k = 0; k < 3; ++k) N.row(F(f, k)) += n.transpose();
  }
  N.rowwise().normalize();
  return N;
}

// cond_1 = ||C||_1 ||C^-1||_1 by Eigen's full-pivot LU (not the study's LAPACK LU).
double cond_1_full_pivot(const Eigen::MatrixXd& C) {
  const Eigen::MatrixXd inv = Eigen::FullPivLU<Eigen::MatrixXd>(C).inverse();
  return C.cwiseAbs().colwise().sum().maxCoeff() * inv.cwiseAbs().colwise().sum().maxCoeff();
}

}  // namespace

TEST(ContactPatches, PatchIsEdgeConnectedFreeNestedAndDeterministic) {
  const auto op = dense();
  const std::int32_t seed = farthest_free_along(*op, Eigen::Vector3d::UnitZ());
  // The top of the sphere: nothing free lies higher.
  for (std::int64_t v = 0; v < op->num_vertices(); ++v)
    if (!op->is_fixed(static_cast<std::int32_t>(v))) {
      EXPECT_LE(op->mesh().V(v, 2), op->mesh().V(seed, 2));
    }
  const std::vector<std::int32_t> patch = adjacent_patch(*op, seed, 60);
  ASSERT_EQ(patch.size(), 60u);
  EXPECT_EQ(patch.front(), seed);
  EXPECT_EQ(std::set<std::int32_t>(patch.begin(), patch.end()).size(), patch.size()) << "a vertex twice";
  const auto e = edges(op->mesh());
  for (std::size_t i = 0; i < patch.size(); ++i) {
    EXPECT_FALSE(op->is_fixed(patch[i]));
    if (i == 0) continue;
    bool joined = false;  // every vertex touches one found before it: the patch is edge-connected
    for (std::size_t j = 0; j < i && !joined; ++j) joined = e.count(std::minmax(patch[i], patch[j])) > 0;
    EXPECT_TRUE(joined) << "vertex " << patch[i] << " is not adjacent to the patch before it";
  }
  // Breadth first: the seed's whole 1-ring comes right after it.
  std::size_t ring = 0;
  for (const auto& [a, b] : e) ring += (a == seed || b == seed) ? 1 : 0;
  for (std::size_t i = 1; i <= ring; ++i) EXPECT_TRUE(e.count(std::minmax(patch[i], seed))) << i;
  EXPECT_EQ(adjacent_patch(*op, seed, 60), patch);
  const std::vector<std::int32_t> ten = adjacent_patch(*op, seed, 10);
  EXPECT_TRUE(std::equal(ten.begin(), ten.end(), patch.begin())) << "smaller patches are prefixes";
  EXPECT_EQ(adjacent_patch(*dense(), seed, 60), patch) << "another operator of the same model";
}

TEST(ContactPatches, Cond1MatchesAnIndependentComputation) {
  const auto op = dense();
  ContactPatchOptions o;
  o.sizes = {10, 40};
  const ContactPatchStudy s = study_contact_patches(op, op, o);
  ASSERT_EQ(s.cases.size(), 4u);
  const formats::GreensFile& g = *greens();
  std::vector<std::int32_t> row(static_cast<std::size_t>(op->num_vertices()), -1),
      col(static_cast<std::size_t>(op->num_vertices()), -1);
  for (std::size_t i = 0; i < g.row_vertices.size(); ++i)
    row[static_cast<std::size_t>(g.row_vertices[i])] = static_cast<std::int32_t>(i);
  for (std::size_t j = 0; j < g.column_vertices.size(); ++j)
    col[static_cast<std::size_t>(g.column_vertices[j])] = static_cast<std::int32_t>(j);
  const Eigen::MatrixXd N = normals_of(op->mesh());
  for (const PatchCase& c : s.cases) {
    const auto sz = static_cast<Eigen::Index>(c.vertices);
    Eigen::MatrixXd X(3 * sz, 3 * sz);  // Ξ_SS straight from the file's columns
    for (Eigen::Index a = 0; a < sz; ++a)
      for (Eigen::Index b = 0; b < sz; ++b)
        X.block<3, 3>(3 * a, 3 * b) = g.xi.block<3, 3>(3 * row[static_cast<std::size_t>(s.order[a])],
                                                       3 * col[static_cast<std::size_t>(s.order[b])]);
    Eigen::MatrixXd C = -X;
    if (c.normal_only) {
      Eigen::MatrixXd D = Eigen::MatrixXd::Zero(3 * sz, sz);
      for (Eigen::Index a = 0; a < sz; ++a) D.block(3 * a, a, 3, 1) = N.row(s.order[a]).transpose();
      C = -(D.transpose() * X * D);
    }
    EXPECT_EQ(c.scalars, C.rows());
    // The sphere's C is well conditioned (cond_1 ~ 1e1-1e3): both inverses agree to ~cond x 1e-16;
    // the normals to round-off of the same area-weighted sums.
    const double independent = cond_1_full_pivot(C);
    EXPECT_NEAR(c.reference.cond_1, independent, 1e-9 * independent)
        << c.vertices << (c.normal_only ? " normal" : " full");
    EXPECT_GT(c.reference.cond_1, 1.0);
    const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(C).singularValues();
    EXPECT_NEAR(c.reference.sigma_min, sv(sv.size() - 1), 1e-10 * sv(0));
    EXPECT_NEAR(c.reference.sigma_max, sv(0), 1e-10 * sv(0));
    EXPECT_FALSE(c.reference.refused) << c.reference.refusal;
    // The runtime's own exact cond_1 of the same set.
    std::vector<Constraint> set;
    for (Eigen::Index a = 0; a < sz; ++a) {
      Constraint k;
      k.vertex = s.order[a];
      k.normal_only = c.normal_only;
      if (c.normal_only) k.normal = N.row(s.order[a]).transpose();
      set.push_back(k);
    }
    CapacitanceMatrix cap(*op);
    cap.refactor(set);
    EXPECT_NEAR(cap.condition_1(), independent, 1e-9 * independent);
  }
  EXPECT_EQ(condition_1(Eigen::MatrixXd::Zero(3, 3)), std::numeric_limits<double>::infinity());
  EXPECT_EQ(condition_1(Eigen::Vector2d(2, 0.5).asDiagonal().toDenseMatrix()), 4.0);
}

TEST(ContactPatches, DenseAgainstDenseHasZeroErrorAndTheSphereSolvesAtTheFinestLevel) {
  ContactPatchOptions o;
  o.sizes = {1, 10, 50};
  o.sphere_contacts = 20;
  const ContactPatchStudy s = study_contact_patches(dense(), dense(), o);  // two operators, one model
  ASSERT_EQ(s.cases.size(), 6u);
  for (const PatchCase& c : s.cases) {
    EXPECT_TRUE(c.model.solved && c.reference.solved);
    // The same arithmetic on the same numbers: exactly equal.
    EXPECT_EQ(c.model.cond_1, c.reference.cond_1);
    for (double e : {c.capacitance_error_1, c.traction_error_fro, c.traction_error_max, c.displacement_error_fro,
                     c.displacement_error_max, c.force_error})
      EXPECT_EQ(e, 0.0) << c.vertices;
    // A push into the body needs a compressive force along the inward push: F·n̄ < 0 is not
    // assumed, only that the push does work (F non-zero).
    EXPECT_GT(c.reference.force.norm(), 0.0);
  }
  ASSERT_TRUE(s.has_sphere);
  EXPECT_TRUE(s.sphere.reached);
  EXPECT_TRUE(s.sphere.all_finest);
  ASSERT_FALSE(s.sphere.frames.empty());
  EXPECT_GE(s.sphere.frames.back().reference_contacts, 20);
  for (std::size_t i = 0; i < s.sphere.frames.size(); ++i) {
    const SphereFrame& f = s.sphere.frames[i];
    EXPECT_EQ(f.contacts, f.reference_contacts);
    EXPECT_EQ(f.rounds, f.reference_rounds);
    EXPECT_FALSE(f.refused) << f.refusal;
    if (i > 0) {
      EXPECT_GT(f.depth, s.sphere.frames[i - 1].depth);
    }
    if (f.reference_contacts > 0) {
      EXPECT_EQ(f.displacement_error_fro, 0.0);
      EXPECT_EQ(f.force_error, 0.0);
    }
  }
}

TEST(ContactPatches, ThresholdedErrorsVanishAtEpsilonZeroAndGrowWithEpsilon) {
  ContactPatchOptions o;
  o.sizes = {10, 50};
  const ContactPatchStudy exact = study_contact_patches(thresholded(0), dense(), o);
  const ContactPatchStudy coarse = study_contact_patches(thresholded(0.1), dense(), o);
  ASSERT_EQ(exact.cases.size(), coarse.cases.size());
  for (std::size_t i = 0; i < exact.cases.size(); ++i) {
    const PatchCase& a = exact.cases[i];
    const PatchCase& b = coarse.cases[i];
    // ε = 0 keeps every block; float32 storage (relative 6e-8) times cond_1 (< 1e3 here) bounds it.
    EXPECT_LT(a.capacitance_error_1, 1e-6);
    EXPECT_LT(a.traction_error_fro, 1e-4) << a.vertices;
    EXPECT_LT(a.displacement_error_fro, 1e-5) << a.vertices;
    EXPECT_NEAR(a.model.cond_1, a.reference.cond_1, 1e-4 * a.reference.cond_1);
    // ε = 0.1 drops blocks: the errors are real, and of C's own error amplified, not round-off.
    EXPECT_GT(b.capacitance_error_1, 1e-3);
    EXPECT_GT(b.traction_error_fro, 10 * a.traction_error_fro);
    EXPECT_GT(b.displacement_error_fro, 10 * a.displacement_error_fro);
    EXPECT_EQ(b.reference.cond_1, a.reference.cond_1) << "the reference does not depend on the model";
  }
  // The CSV and JSON carry every case.
  const std::string csv = contact_patches_csv(coarse);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + static_cast<long>(coarse.cases.size()));
  EXPECT_EQ(csv.rfind("seed_vertex,kind,vertices,scalars,cond1_reference,cond1_model", 0), 0u);
  const std::string json = contact_patches_json(coarse);
  EXPECT_NE(json.find("\"patches\": ["), std::string::npos) << json;
  EXPECT_NE(json.find("\"sphere\": null"), std::string::npos) << json;
}

TEST(ContactPatches, ReportsTheRuntimesRefusalAndTheCond1BeyondIt) {
  // ε = 0.5 without the near field drops so much that neighbouring columns coincide: C of 10
  // adjacent full constraints is (nearly) singular, which CapacitanceMatrix refuses above
  // cond_1 = 1e12; the study still gives cond_1 from C itself, and an error where an LU can solve.
  // (With the near field, the default, the same patch is regular: the last lines.)
  ContactPatchOptions o;
  o.sizes = {10};
  const ContactPatchStudy s = study_contact_patches(thresholded(0.5, 0), dense(), o);
  ASSERT_EQ(s.cases.size(), 2u);
  const PatchCase& full = s.cases[0];
  EXPECT_FALSE(full.normal_only);
  EXPECT_FALSE(full.reference.refused) << full.reference.refusal;
  EXPECT_TRUE(full.model.refused);
  EXPECT_NE(full.model.refusal.find("singular"), std::string::npos) << full.model.refusal;
  EXPECT_GT(full.model.cond_1, 1e12);
  EXPECT_LT(full.reference.cond_1, 1e4);
  EXPECT_LT(full.model.sigma_min, 1e-12 * full.model.sigma_max);
  for (const PatchCase& c : s.cases) {
    // The verdict is the runtime's limit applied to the same cond_1 (both from a LAPACK LU of C).
    EXPECT_EQ(c.model.refused, !(c.model.cond_1 <= CapacitanceOptions{}.max_condition)) << c.model.cond_1;
    EXPECT_EQ(std::isfinite(c.traction_error_fro), c.model.solved) << "an error exactly where a solve exists";
  }
  const ContactPatchStudy near = study_contact_patches(thresholded(0.5), dense(), o);
  for (const PatchCase& c : near.cases) {
    EXPECT_FALSE(c.model.refused) << c.model.refusal;
    EXPECT_LT(c.model.cond_1, 10 * c.reference.cond_1) << "the near field keeps C as regular as the dense one";
  }
}

TEST(ContactPatches, RefusesAPatchLargerThanTheFreeVerticesAndAnotherMesh) {
  const auto op = dense();
  std::int64_t free = 0;
  for (std::int64_t v = 0; v < op->num_vertices(); ++v) free += op->is_fixed(static_cast<std::int32_t>(v)) ? 0 : 1;
  ContactPatchOptions o;
  o.model_name = "small.sparse.h5";
  o.reference_name = "other.greens.h5";
  o.sizes = {free + 1};
  EXPECT_NE(test::error_message([&] { study_contact_patches(op, op, o); })
                .find(fmt::format("small.sparse.h5: a patch of {} adjacent vertices asked, but only {} free vertices",
                                  free + 1, free)),
            std::string::npos);
  o.sizes = {10};
  EXPECT_NE(test::error_message([&] {
              study_contact_patches(dense(2), op, o);
            }).find("small.sparse.h5: not a model of the mesh and support of other.greens.h5"),
            std::string::npos);
  o.seed_vertex = static_cast<std::int32_t>(op->num_vertices());
  EXPECT_NE(test::error_message([&] { study_contact_patches(op, op, o); }).find("seed vertex 642 is not a free vertex"),
            std::string::npos);
  o.seed_vertex = -1;
  o.sizes = {0};
  EXPECT_THROW(study_contact_patches(op, op, o), UsageError);
  EXPECT_THROW(axis_direction("+w"), UsageError);
  EXPECT_EQ(axis_direction("-y"), Eigen::Vector3d(0, -1, 0));
}
