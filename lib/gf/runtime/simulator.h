// An elastic object that answers contact: the capacitance matrix algorithm on precomputed Green's
// functions (paper §3.2, §5, §9; docs/algorithms.md §5, §8-10), with rigid obstacles and a haptic point
// probe. Stateful, for a program that links libgf (a haptics loop) as much as for gf-simulate.
//
// State: the specified values of the reference problem (tractions on free vertices, a body force)
// and a set of free vertices switched to prescribed displacement, either the whole vector or its
// normal component only (frictionless contact; the tangential traction stays specified). solve()
// computes the unknown tractions g_S at the constrained vertices (eq. 18-20 written as
// g_S = C^-1 (D^T v0 - ū), C = -D^T Ξ D) and their total force; the displacement field is
// evaluated on demand, at one vertex, at a subset or everywhere (selective evaluation, §3.2.4), as
//   u = Ξ (p̄ + D g_S) + B β
// kept in one accumulator that only adds the terms that changed since the last evaluation
// (temporal coherence, eq. 11-12; field_accumulator.h). Both storages of Ξ (greens_operator.h:
// dense, or wavelet with fast summation) run the same code. With a ReferenceSolver instead, every
// solve is a direct solve of the switched problem (the ground truth and the benchmark baseline).
//
// Obstacles: a sphere (a tool tip) or a plane, frictionless, by an active set: free vertices that
// penetrate are constrained (normal only) onto the obstacle, vertices whose contact traction is
// tensile are released, until nothing changes (bounded; reported). A point probe constrains one
// vertex (the proxy, "god object", paper §9.2): it is picked where the probe enters the surface,
// slides over the surface to stay under the probe, and is released when the probe leaves
// (contact_solver.h). Graceful degradation chooses the constraint levels of a solve within a time
// budget (degradation_policy.h).
//
// The class orchestrates: it keeps the loads and the user's constraints, assembles the constraint
// list of a solve (user then contact), runs the capacitance matrix and evaluates the field; a
// FieldAccumulator per sum, a DegradationPolicy and a ContactSolver hold the rest.
//
// Units: physical. Tractions and body forces in the material's pressure unit (force per area,
// force per volume), forces in pressure x length^2, displacements in mesh length units.
#pragma once
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "gf/core/boundary_conditions.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/contact_solver.h"
#include "gf/runtime/degradation_policy.h"
#include "gf/runtime/field_accumulator.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/solution_error.h"

namespace gf {

// Obstacle (contact_solver.h) and Degradation (degradation_policy.h) are declared with the
// classes that use them.

struct SimulatorOptions {
  double density = 1.0;             // mass per volume, for gravity(): b = density g
  int max_contact_iterations = 60;  // active-set rounds per solve
  double contact_tolerance = 1e-9;  // penetration allowed, relative to the model's bounding-box diagonal
  double budget_us = 0;             // graceful degradation: per-solve time budget (0: none), see set_budget
  Degradation degradation = Degradation::uniform;
  // The cost model's rate in flops per microsecond: 0 calibrates it at start-up and corrects it
  // by every measured solve (the levels chosen then depend on the machine and its load); a fixed
  // rate makes degradation decisions deterministic (regression runs, tests).
  double flops_per_us = 0;
  // Degrading, a set whose cond_1(C) exceeds this also moves coarser (as a singular one does): the
  // solution's relative error is up to cond_1 times the GFs' (ε on thresholded GFs). Without a
  // budget only capacitance.max_condition applies.
  double degrade_max_condition = 1e6;
  CapacitanceOptions capacitance;
  // Real-time use (the C API, gf/gf.h). With max_constraints > 0, every scratch a solve against a
  // sphere or with user constraints needs is reserved at construction for at most
  // max_constraints constrained vertices (user and contact) of which at most max_contact_vertices
  // (0: max_constraints) in contact, and a solve beyond them throws gf::CapacityError (the previous
  // solution stays) instead of growing; after a warm-up such solves allocate nothing when the
  // capacitance cache is off (capacitance.cache_bytes = 0; the cache copies factorisations).
  std::int64_t max_constraints = 0;
  std::int64_t max_contact_vertices = 0;
  // No first-touch stall: construction runs a throwaway Simulator on the same model through what a
  // poke runs (a displacement constraint, a sphere pressed in by contact, the whole field) and
  // discards it, so that the code a first solve would run for the first time (its text pages,
  // the dynamic linker's first lookups, LAPACK's buffers) is paid here, not in the first frame of a
  // haptic loop; then a zero displacement solved and released on this one sizes its own storage.
  // Later solves are bit for bit those of a simulator without it. Off: the first solve pays
  // (bench_first_touch measures both).
  bool warm_up = true;
  // Sphere obstacles: check penetration only near the sphere and evaluate the field only at those
  // vertices (ContactSolver::run_active_set_near), never the whole field; displacements() then
  // evaluates it on demand. Off: every vertex is checked against the whole field each round.
  bool local_contact = false;
  // Thresholded GFs with an error model (GreensOperator::has_error_model, solution_error.h): a
  // solve whose predicted force error exceeds inaccurate_factor times the GFs' RMS error (eq. 70)
  // is reported inaccurate (SolveReport::inaccurate); one whose predicted force error reaches
  // refuse_predicted_error (10: the force all noise, with an order of
  // magnitude to spare for the estimate's spread) is refused like a singular set (the previous solution stays;
  // degrading, the constraints move a level coarser). 0 turns the refusal off.
  double inaccurate_factor = 3;
  double refuse_predicted_error = 10;
};

struct SolveReport {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();  // Σ_{i in S} a_i p_i: what the constraints exert on the body
  std::int64_t constraints = 0;                     // constrained vertices (user and contact)
  std::int64_t contact_vertices = 0;
  double microseconds = 0;
  int contact_iterations = 0;
  bool contact_converged = true;
  double max_penetration = 0;  // after the solve, length units (0 without an obstacle)
  // Graceful degradation (set_budget): the user constraints were moved to a coarser level.
  bool degraded = false;
  int level = -1;                // the coarsest constraint level of the user constraints solved (-1: none)
  std::int64_t coarsened = 0;    // user constraints solved below the finest level asked (after merging)
  bool over_budget = false;      // even the coarsest level was predicted over the budget (solved there anyway)
  bool ill_conditioned = false;  // the set chosen was singular or above degrade_max_condition and moved coarser
  double predicted_us = 0;       // the cost model's prediction for the set solved
  // Thresholded GFs: the error model's predicted relative error of `force` for the set solved, and
  // whether it is above SimulatorOptions::inaccurate_factor times the GFs' RMS error (0 / false on
  // exact GFs and without constraints). With contact: the last active-set round's.
  double predicted_error = 0;
  bool inaccurate = false;
  CapacitanceCounters capacitance;  // cumulative
  // Where `microseconds` went, summed over the contact rounds (steady_clock, about 20 ns a
  // reading): the capacitance matrix reaching each round's set (updates or a factorisation, with
  // the new constraints' GF entries); the constraint solve (the load sum D^T v0, the m x m product
  // with C^-1, the error estimate); the field's sum for the contact checks (with local contact the
  // sum's update only: the rows the checks read, a selective reconstruction each on wavelet GFs,
  // are not timed one by one, which would cost about 50 ns a row; without, the whole field). The
  // rest is the active set's own: its checks, with those rows.
  double capacitance_us = 0, constraint_solve_us = 0, field_us = 0;
};

class Simulator {
 public:
  explicit Simulator(std::shared_ptr<const GreensOperator> model, SimulatorOptions options = {});
  // Direct solves on `reference` (same mesh and support) instead of the CMA.
  Simulator(std::shared_ptr<const GreensOperator> model, std::shared_ptr<const ReferenceSolver> reference,
            SimulatorOptions options = {});
  ~Simulator();

  const GreensOperator& model() const { return *model_; }
  std::int64_t num_vertices() const { return model_->num_vertices(); }
  bool is_reference() const { return reference_ != nullptr; }

  // Specified values. Vertices are mesh indices; these throw gf::Error for a fixed or
  // out-of-range vertex, non-finite values, or (body force) a model without B.
  void set_traction(std::int32_t vertex, const Eigen::Vector3d& traction);
  void set_force(std::int32_t vertex, const Eigen::Vector3d& force);  // traction = force / a_vertex
  void set_body_force(const Eigen::Vector3d& b);
  void set_gravity(const Eigen::Vector3d& g) { set_body_force(options_.density * g); }
  // Switch a free vertex to a prescribed displacement (whole vector), or its normal component
  // (along the vertex normal of the undeformed surface, or `normal`).
  void displace(std::int32_t vertex, const Eigen::Vector3d& u);
  void constrain_normal(std::int32_t vertex, double normal_displacement,
                        std::optional<Eigen::Vector3d> normal = std::nullopt);
  void release(std::int32_t vertex);
  // The constraint level of later displace / constrain_normal calls (hierarchical constraints,
  // docs/algorithms.md §10): the prescribed displacement acts at the level-l vertex and the unknown
  // traction is a multiple of φ[l, vertex]. -1 (default) = the model's finest level. Throws
  // gf::Error for a level the model does not store.
  void set_constraint_level(int level);
  // Graceful degradation (paper §8.2, docs/algorithms.md §10): before each solve, predict its cost from
  // flop counts (capacitance update or refactorisation, the solve) at a flop rate calibrated at
  // start-up and corrected by every measured solve; while the prediction exceeds `us`, move every
  // user constraint one level coarser (to an ancestor vertex of that level; constraints that land
  // on the same vertex merge: the value the user prescribed at that vertex if any, else their
  // mean), or (Degradation::graded*) only some of them, as few as the budget needs. A set the
  // capacitance matrix refuses as singular, or whose cond_1 is above degrade_max_condition, then
  // moves a whole level coarser until it solves (SolveReport::ill_conditioned). 0 turns it off.
  void set_budget(double us);
  void set_degradation(Degradation mode) { degradation_.set_mode(mode); }
  Degradation degradation() const { return degradation_.mode(); }
  double flops_per_us() const { return degradation_.flops_per_us(); }
  int constraint_level() const { return constraint_level_; }
  void clear();  // every traction, constraint, the body force and the probe
  void set_obstacle(const Obstacle& obstacle);
  const Obstacle& obstacle() const { return contact_.obstacle(); }

  // Solves the current problem. Throws gf::Error for a singular constraint set (the previous
  // solution stays).
  SolveReport solve();

  // The last solve's constraint set (its levels, its factorisation) with its prescribed values
  // taken from `field` (n x 3) instead of the user's: at each constrained vertex, or for a
  // constraint that degradation merged, the mean of `field` over the user's vertices it stands for
  // (the normal component for normal-only ones): the displacements and force of that solve. One more C^-1 product and
  // field update; the state is left as it was. LevelBlend uses it to measure what a level switch changes on the same
  // data (the last frame's shape) rather than on new data.
  struct Reproduction {
    Eigen::MatrixXd displacement;
    Eigen::Vector3d force = Eigen::Vector3d::Zero();
  };
  Reproduction reproduce(const Eigen::MatrixXd& field);

  // Results of the last solve (all zero before the first).
  Eigen::Vector3d displacement(std::int32_t vertex);
  Eigen::MatrixXd displacements(const std::vector<std::int32_t>& vertices);
  const Eigen::MatrixXd& displacements();  // n x 3 by vertex
  // Level of detail (paper §9.1-9.2): displacements at the level-l vertices only (n_l x 3; from a
  // partial inverse transform on wavelet models), and the finest surface drawn from them: the rest
  // positions plus the level-l displacements refined by Loop subdivision (for Loop's linearity this
  // is the coarse deformed mesh subdivided plus the rest shape's detail: displacement mapping).
  Eigen::MatrixXd displacements_at_level(int level);
  MatrixX3d detail_positions(int level);
  Eigen::Vector3d traction(std::int32_t vertex);  // applied, contact or support traction
  Eigen::MatrixXd tractions();                    // n x 3 by vertex
  const Eigen::Vector3d& constraint_force() const { return last_.force; }
  const SolveReport& last_report() const { return last_; }
  // Constrained vertices of the last solve: user constraints first, then contact vertices.
  std::vector<Constraint> constrained() const;
  std::vector<std::int32_t> contact_vertices() const;
  // The contact constraints of the last solve (normals, finest level), without a copy.
  const std::vector<Constraint>& contact_constraints() const { return contact_.constraints(); }
  // Point probe: the proxy vertex (-1 when not in contact) and its deformed position.
  std::int32_t proxy_vertex() const { return contact_.proxy_vertex(); }
  Eigen::Vector3d proxy_position();

  const Eigen::MatrixXd& vertex_normals() const { return contact_.vertex_normals(); }  // undeformed, unit, n x 3
  double model_size() const { return contact_.model_size(); }                          // bounding-box diagonal

 private:
  void check_free(std::int32_t vertex, const char* what, int level) const;
  void build_constraints(const std::vector<UserConstraint>& users);  // constraints_, prescribed_, p̄
  DegradationInputs degradation_inputs() const;
  std::size_t constraint_index_of(std::int32_t vertex) const;
  void set_traction_field(const std::vector<Eigen::Vector3d>& constraint_traction);
  void solve_fixed_set();    // one solve of constraints_ (user + contact)
  void solve_current_set();  // g_S and the traction field for the factorised set and prescribed_
  void solve_reference();
  void warm_up_storage();  // SimulatorOptions::warm_up on this simulator (construction only)
  void evaluate_field();
  void solve_contact();  // the active set against a sphere or plane

  std::shared_ptr<const GreensOperator> model_;
  std::shared_ptr<const ReferenceSolver> reference_;
  SimulatorOptions options_;  // as constructed: the budget and mode live in degradation_
  CapacitanceMatrix capacitance_;
  SolutionErrorModel error_model_;
  // Ξ p̄ + B β (for D^T v0), and the whole field; one scratch between them, as the sums' round-off
  // depends on it (FieldAccumulator::Scratch).
  std::shared_ptr<FieldAccumulator::Scratch> sum_scratch_;
  FieldAccumulator load_sum_, field_sum_;
  DegradationPolicy degradation_;
  ContactSolver contact_;  // the obstacle, the contact set, the probe's proxy; the surface's normals

  // Specified values.
  Eigen::MatrixXd applied_traction_;  // n x 3, physical
  std::vector<std::int32_t> loaded_;  // vertices given a traction (unique)
  std::vector<char> is_loaded_;
  Eigen::Vector3d body_force_ = Eigen::Vector3d::Zero();
  std::vector<UserConstraint> user_;      // in the order given
  std::vector<std::int32_t> user_index_;  // vertex -> index into user_, -1

  // The constraint list of a solve (user then contact) and its prescribed values (3 or 1 each).
  std::vector<Constraint> constraints_, solved_constraints_;
  std::vector<double> prescribed_, solved_prescribed_;
  std::vector<std::vector<std::int32_t>>
      solved_sources_;    // degraded solves: per user constraint of constraints_, its sources
  Eigen::MatrixXd pbar_;  // n x 3 physical: p̄, on pbar_vertices_
  std::vector<std::int32_t> pbar_vertices_;
  std::vector<FieldTerm> load_terms_, field_terms_;  // p̄ as columns; p̄ + D g_S as columns (levels as constrained)
  int constraint_level_ = -1;
  std::vector<std::pair<std::int32_t, double>> basis_scratch_;
  Eigen::VectorXd rhs_, solved_gs_;  // D^T v0 and g_S (E-scaled), capacitance order
  // The traction field p̄ + D g_S (physical), on traction_vertices_.
  std::vector<std::int32_t> traction_vertices_;
  Eigen::MatrixXd traction_field_;
  std::vector<Eigen::Vector3d> constraint_traction_;  // solve_current_set's scratch, by constraint
  std::vector<std::int64_t> prescribed_offset_;
  std::vector<char> mark_;          // scratch, all 0 between calls
  std::vector<std::int32_t> slot_;  // scratch, all -1 between calls
  Eigen::MatrixXd displacement_;    // n x 3 physical
  // The support: its vertices (ascending), each vertex's index among them (-1: free), and the
  // field's rows there (|support| x 3, tractions / E), kept by evaluate_field.
  std::vector<std::int32_t> fixed_vertices_, support_index_;
  Eigen::MatrixXd support_field_;
  bool field_valid_ = false;
  std::optional<BoundarySolution> reference_solution_;
  SolveReport last_;
};

}  // namespace gf
