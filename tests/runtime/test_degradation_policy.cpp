// The degradation policy alone (paper §8.2, docs/algorithms.md §10): its cost model's flop counts, and
// at a fixed flop rate which constraints it coarsens and in what order (uniform: all a level at a
// time; graded: the fewest of the finest level, the middle first; graded_outskirts: the rim
// first), how merged constraints take their values, and what it throws.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <vector>

#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/error.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/models/hierarchical_model.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/degradation_policy.h"
#include "gf/runtime/greens_operator.h"
#include "gf/wavelets/hierarchical_greens.h"
#include "sphere_models.h"

using namespace gf;

namespace {

// Every level (0..2) of the icosphere at level 2 (162 vertices, its lowest fifth fixed), dense.
std::shared_ptr<const DenseGreensOperator> hierarchy() {
  static const auto op = [] {
    return std::make_shared<const DenseGreensOperator>(build_hierarchical_model(
        *test::sphere_model(2, {2.5, 0.3}).greens, "ico", {.filter = HierarchicalFilter::linear, .dense = true}));
  }();
  return op;
}

// The simulator's side of the policy's inputs, built by hand: the user's constraints with their
// index, no contact, an empty capacitance matrix, and outward normals (the unit sphere's).
struct State {
  std::vector<UserConstraint> user;
  std::vector<std::int32_t> user_index;
  std::vector<Constraint> contact;
  CapacitanceMatrix capacitance;
  Eigen::MatrixXd normals;
  explicit State(const GreensOperator& op)
      : user_index(static_cast<std::size_t>(op.num_vertices()), -1), capacitance(op) {
    normals = op.mesh().V.rowwise().normalized();
  }
  void displace(std::int32_t v, const Eigen::Vector3d& u, int level) {
    UserConstraint uc;
    uc.c.vertex = v;
    uc.c.level = level;
    uc.displacement = u;
    user_index[static_cast<std::size_t>(v)] = static_cast<std::int32_t>(user.size());
    user.push_back(uc);
  }
  DegradationInputs inputs() const { return DegradationInputs{user, user_index, contact, capacitance, normals}; }
};

// The free vertices above z = 0.45 (a cap on top of the sphere), displaced at the finest level.
void top_patch(State& s, const GreensOperator& op) {
  const auto& V = op.mesh().V;
  for (std::int64_t v = 0; v < V.rows(); ++v)
    if (!op.is_fixed(static_cast<std::int32_t>(v)) && V(v, 2) > 0.45)
      s.displace(static_cast<std::int32_t>(v), Eigen::Vector3d(0, 0, -0.01 * V(v, 2)), op.top_level());
}

DegradationPolicy fixed_rate_policy(Degradation mode, double budget_us, double rate = 1000) {
  DegradationOptions o;
  o.budget_us = budget_us;
  o.mode = mode;
  o.flops_per_us = rate;
  return DegradationPolicy(hierarchy(), o);
}

std::vector<std::pair<std::int32_t, int>> vertices_and_levels(const std::vector<UserConstraint>& users) {
  std::vector<std::pair<std::int32_t, int>> out;
  for (const UserConstraint& uc : users) out.emplace_back(uc.c.vertex, uc.c.level);
  return out;
}

}  // namespace

// The flops of the capacitance change (the cheaper of updates and a refactorisation, with the
// 3x3 blocks read) plus the solve, at the uncalibrated block-read cost of 18 flops.
TEST(DegradationPolicy, PredictsTheCapacitanceChangeAndTheSolve) {
  const auto op = hierarchy();
  State s(*op);
  top_patch(s, *op);
  const DegradationPolicy policy = fixed_rate_policy(Degradation::uniform, 1e9);
  EXPECT_EQ(policy.flops_per_us(), 1000);
  EXPECT_EQ(policy.block_read_flops(), 18);
  const double n = static_cast<double>(s.user.size()), m = 3 * n;
  const double from_nothing = std::min(n * (CapacitanceMatrix::update_flops(m, 3) + 2 * n * 18),
                                       CapacitanceMatrix::factor_flops(m) + n * n * 18);
  EXPECT_DOUBLE_EQ(policy.predict_flops(s.user, s.inputs()), from_nothing + 2 * m * m + 18 * n);
  // The set factorised: only the solve is left.
  std::vector<Constraint> set;
  for (const UserConstraint& uc : s.user) set.push_back(uc.c);
  s.capacitance.set(set);
  EXPECT_DOUBLE_EQ(policy.predict_flops(s.user, s.inputs()), 2 * m * m + 18 * n);
  // One user constraint more: one change, the cheaper of an update (reading a column of blocks)
  // and a refactorisation of the m + 3 scalars.
  std::vector<UserConstraint> more = s.user;
  UserConstraint extra;
  extra.c.vertex = op->support().free_domain().front();
  extra.c.level = op->top_level();
  ASSERT_LT(s.user_index[static_cast<std::size_t>(extra.c.vertex)], 0);
  more.push_back(extra);
  const double m1 = m + 3, n1 = n + 1;
  const double one_more = std::min(CapacitanceMatrix::update_flops(m1, 3) + 2 * n1 * 18,
                                   CapacitanceMatrix::factor_flops(m1) + n1 * n1 * 18);
  EXPECT_DOUBLE_EQ(policy.predict_flops(more, s.inputs()), one_more + 2 * m1 * m1 + 18 * n1);
  // Contact constraints add to the solve's size (here one normal-only: one scalar more).
  Constraint contact;
  contact.vertex = extra.c.vertex;
  contact.normal_only = true;
  contact.normal = Eigen::Vector3d::UnitZ();
  s.contact.push_back(contact);
  EXPECT_DOUBLE_EQ(policy.predict_flops(s.user, s.inputs()), 2 * (m + 1) * (m + 1) + 18 * (n + 1));
}

// Uniform: every constraint one level coarser at a time, until the prediction meets the budget;
// when even level 0 does not, it is solved there and reported over the budget.
TEST(DegradationPolicy, UniformCoarsensEveryConstraintALevelAtATime) {
  const auto op = hierarchy();
  State s(*op);
  top_patch(s, *op);
  DegradationPolicy probe = fixed_rate_policy(Degradation::uniform, 1);
  const std::vector<UserConstraint> level1 = probe.coarsened(s.user, s.inputs());
  const std::vector<UserConstraint> level0 = probe.coarsened(level1, s.inputs());
  const double f2 = probe.predict_flops(s.user, s.inputs()), f1 = probe.predict_flops(level1, s.inputs()),
               f0 = probe.predict_flops(level0, s.inputs());
  ASSERT_LT(f1, f2);
  ASSERT_LT(f0, f1);
  for (const UserConstraint& uc : level1) EXPECT_EQ(uc.c.level, 1);

  DegradationPolicy within = fixed_rate_policy(Degradation::uniform, 0.5 * (f1 + f2) / 1000);
  const DegradationPolicy::Plan plan = within.plan(s.user, s.inputs());
  EXPECT_TRUE(plan.degraded);
  EXPECT_FALSE(plan.over_budget);
  EXPECT_EQ(vertices_and_levels(plan.users), vertices_and_levels(level1));
  EXPECT_DOUBLE_EQ(plan.predicted_us, f1 / 1000);
  EXPECT_DOUBLE_EQ(within.predicted_us(), f1 / 1000);

  DegradationPolicy tight = fixed_rate_policy(Degradation::uniform, 0.5 * f0 / 1000);
  const DegradationPolicy::Plan coarsest = tight.plan(s.user, s.inputs());
  EXPECT_TRUE(coarsest.degraded);
  EXPECT_TRUE(coarsest.over_budget);
  EXPECT_EQ(vertices_and_levels(coarsest.users), vertices_and_levels(level0));

  DegradationPolicy ample = fixed_rate_policy(Degradation::uniform, 2 * f2 / 1000);
  const DegradationPolicy::Plan as_asked = ample.plan(s.user, s.inputs());
  EXPECT_FALSE(as_asked.degraded);
  EXPECT_EQ(vertices_and_levels(as_asked.users), vertices_and_levels(s.user));
}

// Graded: the fewest finest-level constraints that meet the budget move one level coarser, those
// nearest the set's centroid first (graded_outskirts: farthest first); one fewer would not do.
TEST(DegradationPolicy, GradedCoarsensTheFewestInDistanceOrder) {
  const auto op = hierarchy();
  const auto& V = op->mesh().V;
  State s(*op);
  top_patch(s, *op);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const UserConstraint& uc : s.user) centre += V.row(uc.c.vertex).transpose();
  centre /= static_cast<double>(s.user.size());
  auto r2 = [&](std::int32_t v) { return (V.row(v).transpose() - centre).squaredNorm(); };
  DegradationPolicy probe = fixed_rate_policy(Degradation::graded, 1);
  const double f2 = probe.predict_flops(s.user, s.inputs());
  const double f1 = probe.predict_flops(probe.coarsened(s.user, s.inputs()), s.inputs());
  const double budget_us = 0.5 * (f1 + f2) / 1000;
  for (Degradation mode : {Degradation::graded, Degradation::graded_outskirts}) {
    const bool outskirts = mode == Degradation::graded_outskirts;
    DegradationPolicy policy = fixed_rate_policy(mode, budget_us);
    const DegradationPolicy::Plan plan = policy.plan(s.user, s.inputs());
    EXPECT_TRUE(plan.degraded);
    EXPECT_FALSE(plan.over_budget);
    EXPECT_LE(plan.predicted_us, budget_us);
    std::vector<char> kept(s.user.size(), 0);
    for (const UserConstraint& uc : plan.users)
      if (uc.c.level == op->top_level())
        kept[static_cast<std::size_t>(s.user_index[static_cast<std::size_t>(uc.c.vertex)])] = 1;
    // Coarsened (the user constraints not kept fine) against kept, by distance to the centroid.
    double coarsened_extreme = outskirts ? INFINITY : -INFINITY, kept_extreme = outskirts ? -INFINITY : INFINITY;
    std::size_t last = s.user.size(), count = 0;
    for (std::size_t i = 0; i < s.user.size(); ++i) {
      const double d = r2(s.user[i].c.vertex);
      if (kept[i]) {
        kept_extreme = outskirts ? std::max(kept_extreme, d) : std::min(kept_extreme, d);
        continue;
      }
      ++count;
      if (outskirts ? d <= coarsened_extreme : d >= coarsened_extreme) {  // ties: the larger vertex coarsens later
        coarsened_extreme = d;
        last = i;
      }
    }
    ASSERT_GT(count, 0u) << static_cast<int>(mode);
    ASSERT_LT(count, s.user.size()) << static_cast<int>(mode);
    if (outskirts)
      EXPECT_GE(coarsened_extreme, kept_extreme);
    else
      EXPECT_LE(coarsened_extreme, kept_extreme);
    // Minimal: the same coarsening without the last one it took is over the budget.
    std::vector<char> mask(s.user.size(), 0);
    for (std::size_t i = 0; i < s.user.size(); ++i) mask[i] = !kept[i] && i != last;
    const std::vector<UserConstraint> one_fewer = policy.coarsened(s.user, s.inputs(), &mask);
    EXPECT_GT(policy.predict_flops(one_fewer, s.inputs()) / 1000, budget_us) << static_cast<int>(mode);
  }
}

// Constraints that land on one coarse vertex merge: the value the user prescribed at that vertex
// when there is one, else the mean of theirs; a normal-only one takes the coarse vertex's normal.
TEST(DegradationPolicy, MergingKeepsTheUsersOwnValue) {
  const auto op = hierarchy();
  const MultiresMesh& mesh = op->mesh();
  const int top = op->top_level();
  // Finest-level vertices by their free coarse parent (the ancestor coarsening moves them to).
  std::map<std::int32_t, std::vector<std::int32_t>> children;
  for (std::int64_t w = mesh.level_count[static_cast<std::size_t>(top - 1)]; w < mesh.num_vertices(); ++w) {
    const std::int32_t a = mesh.stencil(w).a;
    if (!op->is_fixed(static_cast<std::int32_t>(w)) && !op->is_fixed(a))
      children[a].push_back(static_cast<std::int32_t>(w));
  }
  std::int32_t parent = -1;
  for (const auto& [v, ws] : children)
    if (ws.size() >= 3) {
      parent = v;
      break;
    }
  ASSERT_GE(parent, 0);
  const std::vector<std::int32_t>& ws = children[parent];
  const DegradationPolicy policy = fixed_rate_policy(Degradation::uniform, 1);

  State own(*op);
  own.displace(parent, Eigen::Vector3d(1, 2, 3), top);
  own.displace(ws[0], Eigen::Vector3d(10, 0, 0), top);
  own.displace(ws[1], Eigen::Vector3d(0, 10, 0), top);
  const std::vector<UserConstraint> a = policy.coarsened(own.user, own.inputs());
  ASSERT_EQ(a.size(), 1u);
  EXPECT_EQ(a[0].c.vertex, parent);
  EXPECT_EQ(a[0].c.level, top - 1);
  EXPECT_EQ(a[0].displacement, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(a[0].sources, std::vector<std::int32_t>{parent});

  State mean(*op);
  mean.displace(ws[0], Eigen::Vector3d(10, 0, 0), top);
  mean.displace(ws[1], Eigen::Vector3d(0, 10, 0), top);
  const std::vector<UserConstraint> b = policy.coarsened(mean.user, mean.inputs());
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].c.vertex, parent);
  EXPECT_EQ(b[0].displacement, Eigen::Vector3d(5, 5, 0));
  EXPECT_EQ(b[0].sources, (std::vector<std::int32_t>{ws[0], ws[1]}));

  State normal(*op);
  UserConstraint uc;
  uc.c.vertex = ws[2];
  uc.c.level = top;
  uc.c.normal_only = true;
  uc.c.normal = Eigen::Vector3d(1, 0, 0);
  uc.normal_displacement = 0.25;
  normal.user_index[static_cast<std::size_t>(ws[2])] = 0;
  normal.user.push_back(uc);
  const std::vector<UserConstraint> c = policy.coarsened(normal.user, normal.inputs());
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].c.vertex, parent);
  EXPECT_TRUE(c[0].c.normal_only);
  EXPECT_EQ(c[0].c.normal, Eigen::Vector3d(normal.normals.row(parent).transpose()));
  EXPECT_EQ(c[0].normal_displacement, 0.25);

  // A partial mask moves only the constraints asked.
  const std::vector<char> only_first = {1, 0};
  const std::vector<UserConstraint> d = policy.coarsened(mean.user, mean.inputs(), &only_first);
  EXPECT_EQ(vertices_and_levels(d), (std::vector<std::pair<std::int32_t, int>>{{parent, top - 1}, {ws[1], top}}));
  EXPECT_TRUE(DegradationPolicy::same_levels(a, b));
  EXPECT_FALSE(DegradationPolicy::same_levels(mean.user, b));
}

// A refused set moves a whole level coarser, its prediction recorded; at level 0 nothing is left.
TEST(DegradationPolicy, CoarserAfterRefusal) {
  const auto op = hierarchy();
  State s(*op);
  top_patch(s, *op);
  DegradationPolicy policy = fixed_rate_policy(Degradation::graded, 1e9);
  const auto level1 = policy.coarser_after_refusal(s.user, s.inputs());
  ASSERT_TRUE(level1.has_value());
  EXPECT_EQ(vertices_and_levels(*level1), vertices_and_levels(policy.coarsened(s.user, s.inputs())));
  EXPECT_DOUBLE_EQ(policy.predicted_us(), policy.predict_flops(*level1, s.inputs()) / 1000);
  const auto level0 = policy.coarser_after_refusal(*level1, s.inputs());
  ASSERT_TRUE(level0.has_value());
  EXPECT_FALSE(policy.coarser_after_refusal(*level0, s.inputs()).has_value());
}

// A fixed rate stays; a calibrated one moves 30 % toward what a measured solve implies.
TEST(DegradationPolicy, LearnsOnlyACalibratedRate) {
  const auto op = hierarchy();
  State s(*op);
  top_patch(s, *op);
  DegradationPolicy fixed = fixed_rate_policy(Degradation::uniform, 1e12);
  fixed.plan(s.user, s.inputs());
  fixed.learn(10);
  EXPECT_EQ(fixed.flops_per_us(), 1000);

  DegradationOptions o;
  o.budget_us = 1e12;
  DegradationPolicy calibrated(op, o);
  const double rate = calibrated.flops_per_us();
  ASSERT_GT(rate, 0);
  const DegradationPolicy::Plan plan = calibrated.plan(s.user, s.inputs());
  const double flops = calibrated.predict_flops(s.user, s.inputs());
  ASSERT_GT(flops, 1e5);
  EXPECT_FALSE(plan.degraded);
  calibrated.learn(0);  // no measurement
  EXPECT_EQ(calibrated.flops_per_us(), rate);
  calibrated.learn(10);
  EXPECT_NEAR(calibrated.flops_per_us(), 0.7 * rate + 0.3 * flops / 10, 1e-12 * rate);

  DegradationOptions off;  // no budget: no calibration, no learning
  DegradationPolicy none(op, off);
  EXPECT_EQ(none.flops_per_us(), 0);
  none.learn(10);
  EXPECT_EQ(none.flops_per_us(), 0);
  none.set_budget(5);
  EXPECT_GT(none.flops_per_us(), 0);
  EXPECT_TRUE(none.active());
  none.set_budget(0);
  EXPECT_FALSE(none.active());
}

TEST(DegradationPolicy, RejectsBadOptions) {
  const auto op = hierarchy();
  DegradationOptions o;
  o.budget_us = -1;
  EXPECT_THROW((void)DegradationPolicy(op, o), UsageError);
  o = {};
  o.flops_per_us = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW((void)DegradationPolicy(op, o), UsageError);
  o = {};
  o.max_condition = 0.5;
  EXPECT_THROW((void)DegradationPolicy(op, o), UsageError);
  DegradationPolicy policy(op, {});
  EXPECT_THROW(policy.set_budget(-1), Error);
  EXPECT_THROW(policy.set_budget(INFINITY), Error);
  EXPECT_FALSE(policy.active());
}
