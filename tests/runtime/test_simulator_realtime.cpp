// Simulator's real-time options (SimulatorOptions::max_constraints, max_contact_vertices,
// local_contact; what the C API uses): the same solutions as the default simulator, and
// capacities that are refused rather than grown.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "gf/core/error.h"
#include "gf/models/compressed_models.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"
#include "sphere_models.h"

using namespace gf;

namespace {

std::shared_ptr<const GreensOperator> dense_sphere() {
  static const auto op = std::make_shared<DenseGreensOperator>(test::sphere_model(3).greens);
  return op;
}

SimulatorOptions realtime() {
  SimulatorOptions o;
  o.max_constraints = 64;
  o.max_contact_vertices = 64;
  o.local_contact = true;
  o.capacitance.cache_bytes = 0;
  return o;
}

Obstacle sphere_at(const GreensOperator& op, double depth, double radius, double lateral) {
  std::int32_t top = 0;
  for (std::int32_t v = 1; v < op.num_vertices(); ++v)
    if (op.mesh().V(v, 2) > op.mesh().V(top, 2)) top = v;
  Obstacle o;
  o.kind = Obstacle::Kind::sphere;
  o.radius = radius;
  o.center = op.mesh().V.row(top).transpose() + Eigen::Vector3d(lateral, 0, radius - depth);
  return o;
}

TEST(SimulatorRealtime, ContactNearTheToolGivesTheForcesAndFieldOfTheWholeFieldCheck) {
  const auto op = dense_sphere();
  Simulator fast(op, realtime()), whole(op);
  for (int k = 0; k < 40; ++k) {  // a tool sliding over the top while pressing in and out
    const Obstacle o = sphere_at(*op, 0.02 + 0.03 * std::sin(0.3 * k), 0.3, 0.01 * k - 0.2);
    fast.set_obstacle(o);
    whole.set_obstacle(o);
    const SolveReport a = fast.solve(), b = whole.solve();
    ASSERT_EQ(a.contact_vertices, b.contact_vertices) << k;
    EXPECT_LE((a.force - b.force).norm(), 1e-9 * b.force.norm() + 1e-300) << k;
    // Out of contact both fields are round-off (the sums' residue of released columns, ~1e-18): the
    // scale has a floor far below any displacement of this unit-size model.
    const double scale = std::max(whole.displacements().cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LE((fast.displacements() - whole.displacements()).cwiseAbs().maxCoeff(), 1e-9 * scale) << k;
  }
}

TEST(SimulatorRealtime, UserConstraintsBeyondTheCapacityThrowAndThePreviousSolutionStays) {
  const auto op = dense_sphere();
  SimulatorOptions o = realtime();
  o.max_constraints = 2;
  o.max_contact_vertices = 1;
  Simulator sim(op, o);
  std::vector<std::int32_t> free;
  for (std::int32_t v = 0; v < op->num_vertices() && free.size() < 3; ++v)
    if (!op->is_fixed(v)) free.push_back(v);
  sim.displace(free[0], Eigen::Vector3d(0, 0, -0.01));
  sim.displace(free[1], Eigen::Vector3d(0, 0, -0.01));
  const SolveReport two = sim.solve();
  EXPECT_EQ(two.constraints, 2);
  sim.displace(free[2], Eigen::Vector3d(0, 0, -0.01));
  EXPECT_THROW(sim.solve(), CapacityError);
  EXPECT_EQ(sim.last_report().constraints, 2);
  EXPECT_EQ(sim.constraint_force(), two.force);
  sim.release(free[2]);
  EXPECT_LE((sim.solve().force - two.force).norm(), 1e-12 * two.force.norm());
}

// SolveReport's parts of the solve time (capacitance, constraint solve, field) are each measured
// inside it: none is negative, and together they are not more than the whole.
TEST(SimulatorRealtime, TheSolveTimePartsAddUpToAtMostTheWhole) {
  const auto op = dense_sphere();
  for (const bool local : {true, false}) {
    SimulatorOptions o;
    o.local_contact = local;
    Simulator sim(op, o);
    for (int k = 0; k < 10; ++k) {
      sim.set_obstacle(sphere_at(*op, 0.03, 0.3, 0.02 * k - 0.1));
      const SolveReport r = sim.solve();
      ASSERT_GT(r.contact_vertices, 0) << k;
      EXPECT_GT(r.capacitance_us, 0) << k;
      EXPECT_GT(r.field_us, 0) << k;
      EXPECT_GE(r.constraint_solve_us, 0) << k;
      EXPECT_LE(r.capacitance_us + r.constraint_solve_us + r.field_us, r.microseconds) << k;
    }
  }
}

TEST(SimulatorRealtime, NegativeCapacitiesAreUsageErrors) {
  SimulatorOptions o;
  o.max_constraints = -1;
  EXPECT_THROW(Simulator(dense_sphere(), o), UsageError);
}

}  // namespace
