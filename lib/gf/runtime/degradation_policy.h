// Graceful degradation (paper §8.2, docs/algorithms.md §10): the choice of the constraint levels a
// solve runs at so that its predicted cost stays within a per-solve time budget, and the cost
// model behind it.
//
// Cost model: a solve's flops are those of the capacitance change (bordering/downdating updates or
// a refactorisation, whichever CapacitanceMatrix::set would take, with the 3x3 blocks of Ξ_SS it
// reads), plus the solve g_S = C^-1 (D^T v0); at a flop rate calibrated at start-up on a dense
// product of the capacitance work's size (or fixed by the caller, for decisions that do not depend
// on the machine), corrected by every measured solve (learn()).
//
// Coarsening: while the prediction exceeds the budget, user constraints move one level coarser, to
// the ancestor vertex of that level; constraints that land on one vertex merge (coarsened(): the
// value the user prescribed at that vertex if any, else the mean of theirs). Which ones move is the
// Degradation mode: all of them (uniform), or as few of those at the finest level present as the
// budget needs, nearest the set's centroid first (graded) or farthest first (graded_outskirts).
// A set the capacitance matrix refuses moves a whole level coarser (coarser_after_refusal()).
//
// Units: budgets and predictions in microseconds, costs in flops (a multiply-add counts 2),
// rates in flops per microsecond. Errors: the constructor throws gf::UsageError for a budget or a
// rate that is not a finite number >= 0, or a condition limit below 1; set_budget throws gf::Error
// for a budget that is not a finite number >= 0. Nothing else throws.
#pragma once
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/greens_operator.h"

namespace gf {

// How graceful degradation coarsens a constraint set that is over the budget (set_budget).
//   uniform: every user constraint one level coarser at a time (paper §8.2): the whole patch
//            switches level at once, and the field jumps ("pops") by the level's error.
//   graded:  beyond the paper (its §8 leaves smooth switching as future work): only as many of
//            the constraints at the finest level present as the budget requires move one level
//            coarser, those nearest the set's centroid first. The middle of a contact patch is
//            smooth and a coarse basis holds it well; its edge, where the contact traction is
//            singular, keeps the fine level. A growing patch then coarsens its inside gradually.
//            It halves the worst jump on some models and not on others (bench_hierarchy).
//   graded_outskirts: the same, the outskirts first (farthest from the centroid) and the middle
//            kept fine; measured against the other two by bench_hierarchy: it pops about as
//            much as uniform, since the edge it coarsens is where the levels differ most.
enum class Degradation { uniform, graded, graded_outskirts };

// A constraint as the user gave it (Simulator::displace, constrain_normal), or as degradation
// moved it to a coarser level.
struct UserConstraint {
  Constraint c;
  Eigen::Vector3d displacement = Eigen::Vector3d::Zero();  // full, length units
  double normal_displacement = 0;                          // normal only, length units
  std::vector<std::int32_t> sources;  // degraded: the user-constrained vertices its value comes from (empty: its own)
};

struct DegradationOptions {
  double budget_us = 0;  // per-solve time budget (0: no degradation)
  Degradation mode = Degradation::uniform;
  double flops_per_us = 0;     // the cost model's rate: 0 calibrates it, > 0 fixes it
  double max_condition = 1e6;  // degrading, a set with cond_1(C) above this moves coarser
};

// What degradation reads of the simulator's state (references, valid for the call).
struct DegradationInputs {
  const std::vector<UserConstraint>& user;      // the user's own constraints: their values
  const std::vector<std::int32_t>& user_index;  // vertex -> index into `user`, -1 (n entries)
  const std::vector<Constraint>& contact;       // contact constraints solved with the user's
  const CapacitanceMatrix& capacitance;         // the factorised set: what a change costs
  const Eigen::MatrixXd& normals;  // undeformed unit vertex normals (n x 3), for moved normal-only constraints
};

class DegradationPolicy {
 public:
  // Calibrates the flop rate when options.budget_us > 0. Throws gf::UsageError as above.
  DegradationPolicy(std::shared_ptr<const GreensOperator> model, const DegradationOptions& options);

  void set_budget(double us);  // 0 turns degradation off; a first budget calibrates. Throws gf::Error.
  double budget_us() const { return options_.budget_us; }
  bool active() const { return options_.budget_us > 0; }
  void set_mode(Degradation mode) { options_.mode = mode; }
  Degradation mode() const { return options_.mode; }
  double max_condition() const { return options_.max_condition; }
  double flops_per_us() const { return flop_rate_; }  // 0 until calibrated
  double block_read_flops() const { return block_read_flops_; }

  // The constraints to solve for `users` (the user's set) within the budget, with the cost model's
  // prediction for them; recorded for learn().
  struct Plan {
    std::vector<UserConstraint> users;
    double predicted_us = 0;
    bool degraded = false;     // moved coarser than asked
    bool over_budget = false;  // even the coarsest level is predicted over the budget
  };
  Plan plan(const std::vector<UserConstraint>& users, const DegradationInputs& in);
  // After the capacitance matrix refused `solved` (singular, or cond_1 above max_condition()):
  // the whole set one level coarser, its prediction recorded; nullopt when nothing is coarser.
  std::optional<std::vector<UserConstraint>> coarser_after_refusal(const std::vector<UserConstraint>& solved,
                                                                   const DegradationInputs& in);
  double predicted_us() const { return last_predicted_flops_ / flop_rate_; }  // of the last plan or refusal

  // Flops of solving `users` plus in.contact from the capacitance matrix's current set.
  double predict_flops(const std::vector<UserConstraint>& users, const DegradationInputs& in) const;
  // One level coarser: every constraint, or those with (*coarsen)[i] != 0, merged as above (at one
  // level; the finer level wins otherwise). Constraints at level 0, or without a coarser level or
  // an ancestor with a GF column there, stay.
  std::vector<UserConstraint> coarsened(const std::vector<UserConstraint>& users, const DegradationInputs& in,
                                        const std::vector<char>* coarsen = nullptr) const;
  // Whether coarsening changed nothing: the same number of constraints at the same levels.
  static bool same_levels(const std::vector<UserConstraint>& a, const std::vector<UserConstraint>& b);

  // A solve of the last plan took `microseconds`: corrects a calibrated rate (a fixed one stays).
  void learn(double microseconds);
  void calibrate();  // times a dense product and some capacitance block reads (a fixed rate: just sets it)

 private:
  std::vector<UserConstraint> degrade_uniform(std::vector<UserConstraint> users, const DegradationInputs& in,
                                              double& flops, Plan& plan) const;
  std::vector<UserConstraint> degrade_graded(std::vector<UserConstraint> users, const DegradationInputs& in,
                                             double& flops, Plan& plan) const;

  std::shared_ptr<const GreensOperator> model_;
  DegradationOptions options_;
  double flop_rate_ = 0;  // flops per microsecond of capacitance work (calibrated, then corrected)
  double last_predicted_flops_ = 0;
  double block_read_flops_ = 18;  // cost of reading one capacitance block, in flops (calibrated)
};

}  // namespace gf
