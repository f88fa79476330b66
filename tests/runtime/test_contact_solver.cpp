// The contact solver alone: the surface geometry it builds, gaps and normals to a sphere and a
// plane, the active set driven by a stand-in elastic body (one that puts every contact vertex
// exactly where its constraint says and pushes back in proportion), and the point probe's proxy
// (pick, slide, release).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <set>
#include <vector>

#include "formats/greens_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/error.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/runtime/contact_solver.h"
#include "gf/runtime/greens_operator.h"
#include "sphere_models.h"

using namespace gf;

namespace {

// The icosphere at level 2 (162 vertices on the unit sphere), its lowest fifth fixed.
std::shared_ptr<const DenseGreensOperator> small_model() {
  static const auto op = [] {
    return std::make_shared<const DenseGreensOperator>(test::sphere_model(2, {3.0, 0.28}).greens);
  }();
  return op;
}

// A stand-in for the elastic body: a contact vertex moves by its prescribed normal displacement
// along its normal, every other vertex stays; the contact traction is that displacement along the
// normal (a pull, value < 0, is tensile).
struct StandInBody {
  const ContactSolver& contact;
  Eigen::MatrixXd displacement, traction;
  int solves = 0;
  StandInBody(const ContactSolver& c, std::int64_t n)
      : contact(c), displacement(Eigen::MatrixXd::Zero(n, 3)), traction(Eigen::MatrixXd::Zero(n, 3)) {}
  void solve() {
    ++solves;
    displacement.setZero();
    traction.setZero();
    for (std::size_t i = 0; i < contact.constraints().size(); ++i) {
      const Constraint& c = contact.constraints()[i];
      displacement.row(c.vertex) = contact.values()[i] * c.normal.transpose();
      traction.row(c.vertex) = contact.values()[i] * c.normal.transpose();
    }
  }
};

std::set<std::int32_t> contact_set(const ContactSolver& contact) {
  std::set<std::int32_t> out;
  for (const Constraint& c : contact.constraints()) out.insert(c.vertex);
  return out;
}

// The free vertices (with a GF column, not user-constrained) that `inside` selects.
template <class Inside>
std::set<std::int32_t> free_vertices_where(const GreensOperator& op, const std::vector<std::int32_t>& user_index,
                                           Inside inside) {
  std::set<std::int32_t> out;
  for (std::int64_t v = 0; v < op.num_vertices(); ++v) {
    const std::int32_t vi = static_cast<std::int32_t>(v);
    const bool usable = !op.is_fixed(vi) && op.has_column(vi) && user_index[static_cast<std::size_t>(v)] < 0;
    if (usable && inside(op.mesh().V.row(v).transpose())) out.insert(vi);
  }
  return out;
}

double top_height(const GreensOperator& op) { return op.mesh().V.col(2).maxCoeff(); }  // about 0.7 (Loop shrinks)

Obstacle plane_at(double z) {  // the half-space above z, its normal pointing down into the body
  Obstacle o;
  o.kind = Obstacle::Kind::plane;
  o.center = Eigen::Vector3d(0, 0, z);
  o.normal = Eigen::Vector3d(0, 0, -2);  // normalised by set_obstacle
  return o;
}

}  // namespace

// Outward unit normals (on the unit sphere: nearly the position), symmetric 1-rings of 5 or 6,
// the bounding-box diagonal.
TEST(ContactSolver, BuildsTheSurfaceGeometry) {
  const auto op = small_model();
  const ContactSolver contact(op);
  const auto& V = op->mesh().V;
  for (std::int32_t v = 0; v < op->num_vertices(); ++v) {
    const Eigen::Vector3d n = contact.vertex_normals().row(v).transpose();
    EXPECT_NEAR(n.norm(), 1, 1e-12);
    EXPECT_GT(n.dot(V.row(v).transpose().normalized()), 0.99) << v;
    const auto& ring = contact.neighbours(v);
    EXPECT_TRUE(ring.size() == 5 || ring.size() == 6) << v;
    for (std::int32_t w : ring) {
      const auto& back = contact.neighbours(w);
      EXPECT_TRUE(std::binary_search(back.begin(), back.end(), v));
    }
  }
  EXPECT_DOUBLE_EQ(contact.model_size(), (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm());
}

// Signed distances, contact normals and the normal displacement onto the obstacle.
TEST(ContactSolver, GapsToASphereAndAPlane) {
  const auto op = small_model();
  ContactSolver contact(op);
  const std::int32_t v = 7;
  const Eigen::Vector3d X = op->mesh().V.row(v).transpose();
  contact.set_obstacle(plane_at(0.5));
  EXPECT_EQ(contact.obstacle().normal, Eigen::Vector3d(0, 0, -1));
  Eigen::Vector3d normal;
  double value = 0;
  const Eigen::Vector3d x(0.1, 0.2, 0.7);
  EXPECT_DOUBLE_EQ(contact.gap(v, x, &normal, &value), -0.2);
  EXPECT_EQ(normal, Eigen::Vector3d(0, 0, -1));
  EXPECT_NEAR((X + value * normal)(2), 0.5, 1e-15);  // onto the plane

  Obstacle sphere;
  sphere.kind = Obstacle::Kind::sphere;
  sphere.center = Eigen::Vector3d(0, 0, 1.5);
  sphere.radius = 0.75;
  contact.set_obstacle(sphere);
  EXPECT_NEAR(contact.gap(v, x, &normal, &value), (x - sphere.center).norm() - 0.75, 1e-15);
  EXPECT_LT(((x - sphere.center).normalized() - normal).norm(), 1e-15);
  // The node lands on the tangent plane at the point of the sphere under x.
  EXPECT_NEAR(normal.dot(X + value * normal - sphere.center), 0.75, 1e-14);
  // At the centre the direction is the vertex normal.
  contact.gap(v, sphere.center, &normal, &value);
  EXPECT_EQ(normal, Eigen::Vector3d(contact.vertex_normals().row(v).transpose()));
}

TEST(ContactSolver, SetObstacleChecksItsValues) {
  const auto op = small_model();
  ContactSolver contact(op);
  Obstacle bad;
  bad.kind = Obstacle::Kind::sphere;
  bad.center = Eigen::Vector3d(0, 0, std::numeric_limits<double>::quiet_NaN());
  bad.radius = 1;
  EXPECT_THROW(contact.set_obstacle(bad), Error);
  bad.center = Eigen::Vector3d::Zero();
  bad.radius = 0;
  EXPECT_THROW(contact.set_obstacle(bad), Error);
  bad.radius = 1e101;
  EXPECT_THROW(contact.set_obstacle(bad), Error);
  Obstacle flat = plane_at(0);
  flat.normal.setZero();
  EXPECT_THROW(contact.set_obstacle(flat), Error);
  flat.center = Eigen::Vector3d(0, 0, 2e100);
  flat.normal = Eigen::Vector3d::UnitZ();
  EXPECT_THROW(contact.set_obstacle(flat), Error);
  EXPECT_EQ(contact.obstacle().kind, Obstacle::Kind::none);  // unchanged by the refusals
}

// A plane pressed into the top: every free vertex above it is constrained onto it (the
// round after, nothing penetrates and nothing pulls: converged); user-constrained vertices stay
// out of the set. Raising the plane releases the vertices it would now pull.
TEST(ContactSolver, ActiveSetAgainstAPlane) {
  const auto op = small_model();
  const double low = top_height(*op) - 0.15, high = top_height(*op) - 0.05;
  ContactSolver contact(op);
  StandInBody body(contact, op->num_vertices());
  std::vector<std::int32_t> user_index(static_cast<std::size_t>(op->num_vertices()), -1);
  const std::set<std::int32_t> above_low =
      free_vertices_where(*op, user_index, [&](const Eigen::Vector3d& X) { return X(2) > low; });
  ASSERT_GE(above_low.size(), 3u);
  user_index[static_cast<std::size_t>(*above_low.begin())] = 0;  // the user holds one of them
  contact.set_obstacle(plane_at(low));
  const auto solve = [&] { body.solve(); };
  ContactSolver::ActiveSetReport r = contact.run_active_set(solve, body.displacement, body.traction, user_index);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.iterations, 2);
  EXPECT_EQ(body.solves, 2);
  const std::int32_t held = *above_low.begin();
  std::set<std::int32_t> expected = above_low;
  expected.erase(held);
  EXPECT_EQ(contact_set(contact), expected);
  // Only the vertex the user holds (not displaced here) is still inside.
  EXPECT_NEAR(contact.max_penetration(body.displacement), op->mesh().V(held, 2) - low, 1e-15);
  for (double value : contact.values()) EXPECT_GT(value, 0);

  const std::set<std::int32_t> above_high =
      free_vertices_where(*op, user_index, [&](const Eigen::Vector3d& X) { return X(2) > high; });
  ASSERT_LT(above_high.size(), expected.size());
  contact.set_obstacle(plane_at(high));  // the same kind: the set is kept as the warm start
  EXPECT_EQ(contact_set(contact), expected);
  r = contact.run_active_set(solve, body.displacement, body.traction, user_index);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.iterations, 2);
  EXPECT_EQ(contact_set(contact), above_high);

  // One round only: the first solve stands, not converged.
  ContactSolver once(op, ContactOptions{1, 1e-9});
  StandInBody other(once, op->num_vertices());
  once.set_obstacle(plane_at(low));
  r = once.run_active_set([&] { other.solve(); }, other.displacement, other.traction, user_index);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_NEAR(once.max_penetration(other.displacement), 0.15, 1e-12);
}

// A sphere pressed into the top: the vertices inside are put on it, along the radius through each.
TEST(ContactSolver, ActiveSetAgainstASphere) {
  const auto op = small_model();
  ContactSolver contact(op);
  StandInBody body(contact, op->num_vertices());
  const std::vector<std::int32_t> user_index(static_cast<std::size_t>(op->num_vertices()), -1);
  Obstacle sphere;
  sphere.kind = Obstacle::Kind::sphere;
  sphere.center = Eigen::Vector3d(0.05, 0, top_height(*op) + 0.55);
  sphere.radius = 0.7;
  contact.set_obstacle(sphere);
  const ContactSolver::ActiveSetReport r =
      contact.run_active_set([&] { body.solve(); }, body.displacement, body.traction, user_index);
  EXPECT_TRUE(r.converged);
  const double tolerance = 1e-9 * contact.model_size();
  const std::set<std::int32_t> inside = free_vertices_where(*op, user_index, [&](const Eigen::Vector3d& X) {
    return (X - sphere.center).norm() < sphere.radius - tolerance;
  });
  ASSERT_FALSE(inside.empty());
  EXPECT_EQ(contact_set(contact), inside);
  EXPECT_LT(contact.max_penetration(body.displacement), 1e-12);
  for (const Constraint& c : contact.constraints()) {
    EXPECT_TRUE(c.normal_only);
    const Eigen::Vector3d X = op->mesh().V.row(c.vertex).transpose();
    EXPECT_LT((c.normal - (X - sphere.center).normalized()).norm(), 1e-12);
  }
  // Changing the obstacle's kind drops the set.
  contact.set_obstacle(plane_at(0));
  EXPECT_TRUE(contact.constraints().empty());
  contact.clear();
  EXPECT_EQ(contact.obstacle().kind, Obstacle::Kind::none);
}

// The probe's proxy: picked under the surface at the nearest usable vertex, slid to stay under
// the probe, released when the probe leaves; a user-constrained vertex is never the proxy.
TEST(ContactSolver, PointProbePicksSlidesAndReleasesTheProxy) {
  const auto op = small_model();
  ContactSolver contact(op);
  const auto& V = op->mesh().V;
  std::vector<std::int32_t> user_index(static_cast<std::size_t>(op->num_vertices()), -1);
  // The free vertex nearest the top and one of its neighbours.
  std::int32_t top = -1;
  for (std::int32_t v = 0; v < op->num_vertices(); ++v)
    if (!op->is_fixed(v) && (top < 0 || V(v, 2) > V(top, 2))) top = v;
  const Eigen::Vector3d n0 = contact.vertex_normals().row(top).transpose();
  Obstacle probe;
  probe.kind = Obstacle::Kind::point;
  probe.center = V.row(top).transpose() - 0.01 * n0;
  contact.set_obstacle(probe);
  contact.update_point_probe(user_index);
  EXPECT_EQ(contact.proxy_vertex(), top);
  ASSERT_EQ(contact.constraints().size(), 1u);
  EXPECT_EQ(contact.constraints()[0].vertex, top);
  EXPECT_FALSE(contact.constraints()[0].normal_only);
  EXPECT_EQ(contact.probe_displacement(), Eigen::Vector3d(probe.center - V.row(top).transpose()));

  // Slide: the probe moves under a neighbour (still below the proxy's tangent plane).
  const std::int32_t next = contact.neighbours(top).front();
  probe.center = V.row(next).transpose() - 0.05 * n0;
  ASSERT_LT((probe.center - V.row(top).transpose()).dot(n0), 0);
  contact.set_obstacle(probe);
  contact.update_point_probe(user_index);
  EXPECT_EQ(contact.proxy_vertex(), next);
  EXPECT_EQ(contact.constraints()[0].vertex, next);

  // Release: the probe above the surface.
  probe.center = V.row(next).transpose() + 0.05 * contact.vertex_normals().row(next).transpose();
  contact.set_obstacle(probe);
  contact.update_point_probe(user_index);
  EXPECT_EQ(contact.proxy_vertex(), -1);
  EXPECT_TRUE(contact.constraints().empty());

  // The user holds `top`: entering there picks another vertex.
  user_index[static_cast<std::size_t>(top)] = 0;
  probe.center = V.row(top).transpose() - 0.01 * n0;
  contact.set_obstacle(probe);
  contact.update_point_probe(user_index);
  EXPECT_NE(contact.proxy_vertex(), top);

  // Far outside the model's bounding sphere nothing is picked.
  contact.clear();
  probe.center = Eigen::Vector3d(0, 0, 10);
  contact.set_obstacle(probe);
  contact.update_point_probe(user_index);
  EXPECT_EQ(contact.proxy_vertex(), -1);
}
