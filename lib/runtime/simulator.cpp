#include "gf/runtime/simulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <set>
#include <utility>

#include <fmt/core.h>

#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/mesh/loop_subdivide.h"
#include "input_checks.h"

namespace gf {

using detail::kMaxMagnitude;
using detail::require_finite;

namespace {
double microseconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
}

// The density is checked first (the degradation policy checks its own options next).
const SimulatorOptions& checked(const SimulatorOptions& options) {
  if (!(options.density >= 0) || !std::isfinite(options.density))
    throw UsageError("the density must be a finite number >= 0");
  if (options.max_constraints < 0 || options.max_contact_vertices < 0)
    throw UsageError("the constraint capacities must be >= 0");
  return options;
}

DegradationOptions degradation_options(const SimulatorOptions& options) {
  DegradationOptions out;
  out.budget_us = options.budget_us;
  out.mode = options.degradation;
  out.flops_per_us = options.flops_per_us;
  out.max_condition = options.degrade_max_condition;
  return out;
}

ContactOptions contact_options(const SimulatorOptions& options) {
  ContactOptions out;
  out.max_iterations = options.max_contact_iterations;
  out.tolerance = options.contact_tolerance;
  if (options.max_constraints > 0)
    out.max_contacts = options.max_contact_vertices > 0
                           ? std::min(options.max_contact_vertices, options.max_constraints)
                           : options.max_constraints;
  return out;
}
}  // namespace

namespace {
// SimulatorOptions::warm_up: a throwaway simulator (same model and options) constrains the first
// free vertex with a GF column, solves and evaluates the field, releases it, presses a sphere of
// 5% of the model's size 0.1% deep onto it (the contact solver's active set), solves and evaluates
// the field again. Best effort: an error here is left for a real solve to report.
void warm_up_code_paths(const std::shared_ptr<const GreensOperator>& model, SimulatorOptions options) {
  options.warm_up = false;
  std::int32_t v = -1;
  for (std::int64_t i = 0; i < model->num_vertices() && v < 0; ++i)
    if (!model->is_fixed(static_cast<std::int32_t>(i)) && model->has_column(static_cast<std::int32_t>(i)))
      v = static_cast<std::int32_t>(i);
  if (v < 0) return;
  try {
    Simulator sim(model, options);
    sim.displace(v, Eigen::Vector3d::Zero());
    (void)sim.solve();
    (void)sim.displacements();
    sim.release(v);
    const Eigen::Vector3d x = model->mesh().V.row(v).transpose(), n = sim.vertex_normals().row(v).transpose();
    Obstacle sphere;
    sphere.kind = Obstacle::Kind::sphere;
    sphere.radius = 0.05 * sim.model_size();
    sphere.center = x + (sphere.radius - 1e-3 * sim.model_size()) * n;
    sim.set_obstacle(sphere);
    (void)sim.solve();
    (void)sim.displacements();
  } catch (const Error&) {
  }
}
}  // namespace

Simulator::Simulator(std::shared_ptr<const GreensOperator> model, SimulatorOptions options)
    : Simulator(std::move(model), nullptr, options) {}

Simulator::Simulator(std::shared_ptr<const GreensOperator> model, std::shared_ptr<const ReferenceSolver> reference,
                     SimulatorOptions options)
    : model_(std::move(model)),
      reference_(std::move(reference)),
      options_(checked(options)),
      capacitance_(*model_, options.capacitance),
      error_model_(*model_),
      sum_scratch_(std::make_shared<FieldAccumulator::Scratch>()),
      load_sum_(model_, sum_scratch_),
      field_sum_(model_, sum_scratch_),
      degradation_(model_, degradation_options(options_)),
      contact_(model_, contact_options(options_)) {
  const std::int64_t n = model_->num_vertices();
  if (reference_ && reference_->num_nodes() != n)
    throw Error(fmt::format("the reference solver has {} nodes, the model {} vertices", reference_->num_nodes(), n));
  applied_traction_ = Eigen::MatrixXd::Zero(n, 3);
  is_loaded_.assign(static_cast<std::size_t>(n), 0);
  user_index_.assign(static_cast<std::size_t>(n), -1);
  traction_field_ = Eigen::MatrixXd::Zero(n, 3);
  pbar_ = Eigen::MatrixXd::Zero(n, 3);
  mark_.assign(static_cast<std::size_t>(n), 0);
  slot_.assign(static_cast<std::size_t>(n), -1);
  displacement_ = Eigen::MatrixXd::Zero(n, 3);
  support_index_.assign(static_cast<std::size_t>(n), -1);
  for (std::int32_t v = 0; v < n; ++v)
    if (model_->is_fixed(v)) {
      support_index_[static_cast<std::size_t>(v)] = static_cast<std::int32_t>(fixed_vertices_.size());
      fixed_vertices_.push_back(v);
    }
  support_field_ = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(fixed_vertices_.size()), 3);
  if (options_.max_constraints > 0) {
    const std::size_t cap = static_cast<std::size_t>(std::min<std::int64_t>(options_.max_constraints, n));
    user_.reserve(cap);
    constraints_.reserve(cap);
    solved_constraints_.reserve(cap);
    prescribed_.reserve(3 * cap);
    solved_prescribed_.reserve(3 * cap);
    constraint_traction_.reserve(cap);
    prescribed_offset_.reserve(cap + 1);
    load_terms_.reserve(static_cast<std::size_t>(n));
    field_terms_.reserve(static_cast<std::size_t>(n) + cap);
    pbar_vertices_.reserve(static_cast<std::size_t>(n));
    traction_vertices_.reserve(static_cast<std::size_t>(n));
    basis_scratch_.reserve(static_cast<std::size_t>(n));
    capacitance_.reserve_capacity(static_cast<std::int64_t>(cap), 3 * static_cast<std::int64_t>(cap));
    error_model_.reserve(3 * static_cast<std::int64_t>(cap));
    rhs_.resize(3 * static_cast<Eigen::Index>(cap));
    solved_gs_.resize(rhs_.size());
    load_sum_.reserve(static_cast<std::size_t>(n) + cap);
    field_sum_.reserve(static_cast<std::size_t>(n) + cap);
  }
  // Warm up LAPACK / OpenBLAS (its first call starts threads, milliseconds) here rather than in
  // the first frame of a haptic loop.
  DenseLU warm(Eigen::MatrixXd::Identity(4, 4));
  (void)warm;
  if (options_.warm_up && !reference_) {
    warm_up_code_paths(model_, options_);
    warm_up_storage();
  }
}

// SimulatorOptions::warm_up, on this simulator: zero displacements on two free vertices with GF
// columns, solved and evaluated, then released and the empty set solved. What it leaves is
// storage already sized (the capacitance matrix's, the sums' scratch) and nothing else: the
// constraint's tractions are exactly zero, so the field sums never add a column, and the
// capacitance matrix is reset to its constructed state, so every later solve follows the route
// and round-off of a simulator without the warm-up (a test checks them bit for bit).
void Simulator::warm_up_storage() {
  // Two vertices, so that bordering a non-empty set runs too; apart in index, so rarely adjacent.
  std::vector<std::int32_t> vs;
  for (std::int64_t i = 0; i < num_vertices() && vs.size() < 2; i += 7)
    if (!model_->is_fixed(static_cast<std::int32_t>(i)) && model_->has_column(static_cast<std::int32_t>(i)))
      vs.push_back(static_cast<std::int32_t>(i));
  if (vs.empty()) return;
  std::size_t constrained = 0;
  try {
    for (std::int32_t v : vs) {
      displace(v, Eigen::Vector3d::Zero());
      ++constrained;
    }
    (void)solve();
    (void)displacements();
    for (; constrained > 0; --constrained) release(vs[constrained - 1]);
    (void)solve();
    capacitance_.reset_to_empty();
  } catch (const Error&) {  // best effort: a real solve reports what fails
    for (; constrained > 0; --constrained) release(vs[constrained - 1]);
  }
  last_ = SolveReport{};
  field_valid_ = false;
}

Simulator::~Simulator() = default;

void Simulator::check_free(std::int32_t vertex, const char* what, int level) const {
  const std::int64_t n = num_vertices();
  if (vertex < 0 || vertex >= n)
    throw Error(fmt::format("{}: vertex {} is not in the mesh (0..{})", what, vertex, n - 1));
  if (model_->is_fixed(vertex)) throw Error(fmt::format("{}: vertex {} is fixed by the support", what, vertex));
  level = model_->resolve_level(level);
  if (!model_->has_column(vertex, level)) {
    const int L = model_->mesh().levels;
    if (level < L && model_->mesh().level_of(vertex) > level)
      throw Error(fmt::format("{}: vertex {} is not a level-{} vertex (it appears at level {})", what, vertex, level,
                              model_->mesh().level_of(vertex)));
    throw Error(fmt::format("{}: vertex {} has no GF column of level {} in this model", what, vertex, level));
  }
}

void Simulator::set_constraint_level(int level) {
  if (level < -1 || !model_->has_level(level))
    throw Error(fmt::format("level {} is not stored in this model (levels: {})", level, model_->levels_text()));
  constraint_level_ = level;
}

void Simulator::set_traction(std::int32_t vertex, const Eigen::Vector3d& traction) {
  if (model_->top_level() < model_->mesh().levels)
    throw Error(fmt::format(
        "traction: the model stores only level-{} hierarchical GFs; nodal tractions need its finest (level {}) columns",
        model_->top_level(), model_->mesh().levels));
  check_free(vertex, "traction", -1);
  require_finite(traction, "traction");
  applied_traction_.row(vertex) = traction.transpose();
  if (!is_loaded_[vertex]) {
    is_loaded_[vertex] = 1;
    loaded_.push_back(vertex);
  }
}

void Simulator::set_force(std::int32_t vertex, const Eigen::Vector3d& force) {
  check_free(vertex, "force", -1);
  require_finite(force, "force");
  set_traction(vertex, force / model_->nodal_area()[vertex]);
}

void Simulator::set_body_force(const Eigen::Vector3d& b) {
  require_finite(b, "body force");
  if (b.squaredNorm() > 0 && !model_->has_body_force())
    throw Error("the model has no body-force columns (precomputed with --no-body-force)");
  body_force_ = b;
}

void Simulator::displace(std::int32_t vertex, const Eigen::Vector3d& u) {
  check_free(vertex, "displace", constraint_level_);
  require_finite(u, "displacement");
  UserConstraint uc;
  uc.c.vertex = vertex;
  uc.c.level = model_->resolve_level(constraint_level_);
  uc.displacement = u;
  if (user_index_[vertex] >= 0)
    user_[user_index_[vertex]] = uc;
  else {
    user_index_[vertex] = static_cast<std::int32_t>(user_.size());
    user_.push_back(uc);
  }
}

void Simulator::constrain_normal(std::int32_t vertex, double normal_displacement,
                                 std::optional<Eigen::Vector3d> normal) {
  check_free(vertex, "normal", constraint_level_);
  if (!std::isfinite(normal_displacement)) throw Error("the normal displacement is not finite");
  if (std::abs(normal_displacement) > kMaxMagnitude)
    throw Error(fmt::format("the normal displacement is out of range (a magnitude above {:g})", kMaxMagnitude));
  Eigen::Vector3d n = normal ? *normal : Eigen::Vector3d(contact_.vertex_normals().row(vertex).transpose());
  if (!n.allFinite() || n.norm() < 1e-12) throw Error(fmt::format("normal: vertex {} has no usable normal", vertex));
  n.normalize();
  UserConstraint uc;
  uc.c.vertex = vertex;
  uc.c.normal_only = true;
  uc.c.normal = n;
  uc.c.level = model_->resolve_level(constraint_level_);
  uc.normal_displacement = normal_displacement;
  if (user_index_[vertex] >= 0)
    user_[user_index_[vertex]] = uc;
  else {
    user_index_[vertex] = static_cast<std::int32_t>(user_.size());
    user_.push_back(uc);
  }
}

void Simulator::release(std::int32_t vertex) {
  if (vertex < 0 || vertex >= num_vertices())
    throw Error(fmt::format("release: vertex {} is not in the mesh (0..{})", vertex, num_vertices() - 1));
  const std::int32_t i = user_index_[vertex];
  if (i < 0) throw Error(fmt::format("release: vertex {} is not constrained", vertex));
  user_.erase(user_.begin() + i);
  user_index_[vertex] = -1;
  for (std::size_t k = static_cast<std::size_t>(i); k < user_.size(); ++k)
    user_index_[user_[k].c.vertex] = static_cast<std::int32_t>(k);
}

void Simulator::clear() {
  for (std::int32_t v : loaded_) {
    applied_traction_.row(v).setZero();
    is_loaded_[v] = 0;
  }
  loaded_.clear();
  for (const UserConstraint& uc : user_) user_index_[uc.c.vertex] = -1;
  user_.clear();
  body_force_.setZero();
  contact_.clear();
  constraint_level_ = -1;
}

void Simulator::set_obstacle(const Obstacle& obstacle) { contact_.set_obstacle(obstacle); }

// ---------------------------------------------------------------------------------------------

void Simulator::build_constraints(const std::vector<UserConstraint>& users) {
  constraints_.clear();
  prescribed_.clear();
  for (const UserConstraint& uc : users) {
    constraints_.push_back(uc.c);
    if (uc.c.normal_only)
      prescribed_.push_back(uc.normal_displacement);
    else
      prescribed_.insert(prescribed_.end(), uc.displacement.data(), uc.displacement.data() + 3);
  }
  const std::vector<Constraint>& contact = contact_.constraints();
  if (options_.max_constraints > 0 &&
      static_cast<std::int64_t>(users.size() + contact.size()) > options_.max_constraints)
    throw CapacityError(
        fmt::format("{} constrained vertices ({} user, {} contact), more than the {} reserved "
                    "(max_constraints)",
                    users.size() + contact.size(), users.size(), contact.size(), options_.max_constraints));
  const Eigen::Vector3d& probe = contact_.probe_displacement();
  for (std::size_t i = 0; i < contact.size(); ++i) {
    constraints_.push_back(contact[i]);
    constraints_.back().level = model_->resolve_level(contact[i].level);
    if (contact[i].normal_only)
      prescribed_.push_back(contact_.values()[i]);
    else
      prescribed_.insert(prescribed_.end(), probe.data(), probe.data() + 3);
  }
  // p̄: applied tractions on vertices that stay traction-specified; the tangential part on
  // normal-only constrained vertices; nothing on fully constrained ones.
  for (std::int32_t v : pbar_vertices_) pbar_.row(v).setZero();
  pbar_vertices_.clear();
  for (const Constraint& c : constraints_) slot_[c.vertex] = c.normal_only ? 1 : 0;
  for (std::int32_t v : loaded_) {
    Eigen::Vector3d p = applied_traction_.row(v).transpose();
    if (slot_[v] == 0) continue;
    if (slot_[v] == 1) {
      const Constraint& c = constraints_[constraint_index_of(v)];
      p -= c.normal * c.normal.dot(p);
    }
    if (p.squaredNorm() == 0) continue;
    pbar_.row(v) = p.transpose();
    pbar_vertices_.push_back(v);
  }
  for (const Constraint& c : constraints_) slot_[c.vertex] = -1;
  load_terms_.clear();
  const int top = model_->top_level();
  for (std::int32_t v : pbar_vertices_) load_terms_.push_back(FieldTerm{v, top, pbar_.row(v).transpose()});
}

std::size_t Simulator::constraint_index_of(std::int32_t v) const {
  for (std::size_t i = 0; i < constraints_.size(); ++i)
    if (constraints_[i].vertex == v) return i;
  return constraints_.size();
}

void Simulator::set_traction_field(const std::vector<Eigen::Vector3d>& constraint_traction) {
  for (std::int32_t v : traction_vertices_) traction_field_.row(v).setZero();
  traction_vertices_.clear();
  field_terms_ = load_terms_;
  auto touch = [&](std::int32_t v) {
    if (!mark_[v]) {
      mark_[v] = 1;
      traction_vertices_.push_back(v);
    }
  };
  for (std::int32_t v : pbar_vertices_) {
    traction_field_.row(v) = pbar_.row(v);
    touch(v);
  }
  last_.force.setZero();
  for (std::size_t i = 0; i < constraints_.size(); ++i) {
    const Constraint& c = constraints_[i];
    const std::int32_t v = c.vertex;
    // The solved traction field: g_i φ[l_i, k_i] (the nodal hat at the finest level), and its
    // force g_i ∫φ[l_i, k_i] (docs/algorithms.md §10).
    const Eigen::Vector3d g = constraint_traction[i];
    field_terms_.push_back(FieldTerm{v, c.level, g});
    last_.force += model_->phi_integral(v, c.level) * g;
    model_->basis_function(v, c.level, basis_scratch_);
    for (const auto& [u, weight] : basis_scratch_) {
      traction_field_.row(u) += weight * g.transpose();
      touch(u);
    }
    if (c.normal_only) {  // the specified tangential traction stays (it is part of p̄)
      const Eigen::Vector3d applied = applied_traction_.row(v).transpose();
      if (applied.squaredNorm() > 0)
        last_.force += model_->nodal_area()[v] * (applied - c.normal * c.normal.dot(applied));
    }
  }
  for (std::int32_t v : traction_vertices_) mark_[v] = 0;
}

void Simulator::set_budget(double us) { degradation_.set_budget(us); }

DegradationInputs Simulator::degradation_inputs() const {
  return DegradationInputs{user_, user_index_, contact_.constraints(), capacitance_, contact_.vertex_normals()};
}

void Simulator::solve_fixed_set() {
  last_.degraded = false;
  last_.over_budget = false;
  last_.ill_conditioned = false;
  last_.predicted_us = 0;
  last_.predicted_error = 0;
  last_.inaccurate = false;
  last_.coarsened = 0;
  const std::vector<UserConstraint>* solved = &user_;
  std::vector<UserConstraint> users;
  const bool degrading = degradation_.active() && !reference_;
  if (degrading) {
    DegradationPolicy::Plan plan = degradation_.plan(user_, degradation_inputs());
    users = std::move(plan.users);
    last_.degraded = plan.degraded;
    last_.over_budget = plan.over_budget;
    last_.predicted_us = plan.predicted_us;
    solved = &users;
  }
  int asked = -1;
  for (const UserConstraint& uc : user_) asked = std::max(asked, uc.c.level);
  for (;;) {
    last_.level = -1;
    last_.coarsened = 0;
    for (const UserConstraint& uc : *solved) {
      last_.level = last_.level < 0 ? uc.c.level : std::min(last_.level, uc.c.level);
      if (uc.c.level < asked) ++last_.coarsened;
    }
    build_constraints(*solved);
    solved_sources_.clear();
    if (solved != &user_)  // degraded: where each constraint's value came from (reproduce)
      for (const UserConstraint& uc : *solved)
        solved_sources_.push_back(uc.sources.empty() ? std::vector<std::int32_t>{uc.c.vertex} : uc.sources);
    field_valid_ = false;
    if (reference_) {
      solve_reference();
      return;
    }
    try {
      const CapacitanceCounters before = capacitance_.counters();
      const auto t_set = std::chrono::steady_clock::now();
      capacitance_.set(constraints_);
      last_.capacitance_us += microseconds_since(t_set);
      const CapacitanceCounters& after = capacitance_.counters();
      const bool changed = after.factorisations != before.factorisations || after.additions != before.additions ||
                           after.removals != before.removals || after.cache_hits != before.cache_hits;
      // Degrading, the set must also be well enough conditioned for the GFs' own error: on
      // thresholded GFs, cond_1 amplifies their relative error ε into the solution's.
      if (degrading && changed && !(capacitance_.condition_1() <= degradation_.max_condition()))
        throw Error(fmt::format("cond_1 = {:.3g} is above the degradation limit {:.3g}", capacitance_.condition_1(),
                                degradation_.max_condition()));
      const auto t_solve = std::chrono::steady_clock::now();
      solve_current_set();  // throws, before changing the solution, when the error model refuses the set
      last_.constraint_solve_us += microseconds_since(t_solve);
      break;
    } catch (const Error&) {
      // Degrading, a set the capacitance matrix refuses (thresholded GFs cannot tell adjacent
      // fine vertices apart) moves one level coarser as a whole, until it solves or nothing is
      // coarser; without a budget the refusal stands.
      if (!degrading) throw;
      std::optional<std::vector<UserConstraint>> coarser =
          degradation_.coarser_after_refusal(*solved, degradation_inputs());
      if (!coarser) throw;
      users = std::move(*coarser);
      solved = &users;
      last_.degraded = true;
      last_.ill_conditioned = true;
      last_.predicted_us = degradation_.predicted_us();
    }
  }
}

void Simulator::solve_current_set() {
  // The capacitance matrix keeps its own order of the constraints: map to ours.
  const auto& order = capacitance_.constraints();
  for (std::size_t i = 0; i < constraints_.size(); ++i) slot_[constraints_[i].vertex] = static_cast<std::int32_t>(i);
  // slot_ is -1 between calls (build_constraints reads it as "not constrained"), also when the
  // error model refuses the set below: a refused set must leave no vertex marked.
  struct SlotReset {
    std::vector<std::int32_t>& slot;
    const std::vector<Constraint>& constraints;
    ~SlotReset() {
      for (const Constraint& c : constraints) slot[static_cast<std::size_t>(c.vertex)] = -1;
    }
  } reset_slots{slot_, constraints_};
  std::vector<std::int64_t>& prescribed_offset = prescribed_offset_;
  prescribed_offset.assign(constraints_.size() + 1, 0);
  for (std::size_t i = 0; i < constraints_.size(); ++i)
    prescribed_offset[i + 1] = prescribed_offset[i] + constraints_[i].size();

  // v0 at S: D^T (Ξ p̄ + B β) - ū (eq. 20, docs/algorithms.md §5; on wavelet GFs §8 steps 3-4).
  load_sum_.sync(load_terms_, body_force_);
  const std::int64_t m = capacitance_.scalar_size();
  if (rhs_.size() < m) {  // capacity, kept (reserved up front with max_constraints)
    rhs_.resize(std::max<Eigen::Index>(m, 2 * rhs_.size()));
    solved_gs_.resize(rhs_.size());
  }
  for (std::size_t k = 0; k < order.size(); ++k) {
    const std::int32_t v = order[k].vertex;
    const std::size_t i = static_cast<std::size_t>(slot_[v]);
    const Eigen::Vector3d x =
        (load_terms_.empty() && body_force_.squaredNorm() == 0) ? Eigen::Vector3d::Zero() : load_sum_.row(v);
    const std::int64_t o = capacitance_.offset(k);
    if (order[k].normal_only)
      rhs_[o] = order[k].normal.dot(x) - prescribed_[prescribed_offset[i]];
    else
      for (int a = 0; a < 3; ++a) rhs_[o + a] = x[a] - prescribed_[prescribed_offset[i] + a];
  }
  // g_S = C^-1 (D^T v0) (eq. 18, docs/algorithms.md §5): the unknown tractions at S, E-scaled.
  solved_gs_.head(m).noalias() = capacitance_.inverse() * rhs_.head(m);
  // What the GFs' thresholding error does to it (solution_error.h): reported, or refused when the
  // force is predicted to be mostly noise.
  const SolutionErrorEstimate predicted = error_model_.estimate(capacitance_, solved_gs_.head(m));
  if (options_.refuse_predicted_error > 0 && predicted.force >= options_.refuse_predicted_error)
    throw Error(fmt::format(
        "the compressed GFs cannot resolve these {} constrained vertices: the error model predicts a force error "
        "of {:.3g} (refused at {:.3g}; the GFs' RMS error is {:.3g}): constrain at a coarser level or use GFs "
        "thresholded less",
        order.size(), predicted.force, options_.refuse_predicted_error, model_->threshold_rms_error()));
  last_.predicted_error = predicted.force;
  last_.inaccurate =
      error_model_.active() && predicted.force > options_.inaccurate_factor * model_->threshold_rms_error();
  const double E = model_->youngs_modulus();
  std::vector<Eigen::Vector3d>& p = constraint_traction_;
  p.resize(constraints_.size());
  for (std::size_t k = 0; k < order.size(); ++k) {
    const std::size_t i = static_cast<std::size_t>(slot_[order[k].vertex]);
    const std::int64_t o = capacitance_.offset(k);
    p[i] = order[k].normal_only ? Eigen::Vector3d(E * solved_gs_[o] * order[k].normal)
                                : Eigen::Vector3d(E * solved_gs_.segment<3>(o));
  }
  set_traction_field(p);
}

Simulator::Reproduction Simulator::reproduce(const Eigen::MatrixXd& field) {
  if (reference_) throw Error("reproduce: not available with direct (reference) solves");
  if (field.rows() != num_vertices() || field.cols() != 3)
    throw Error(fmt::format("reproduce: the field is {} x {}, not {} x 3", field.rows(), field.cols(), num_vertices()));
  if (solved_constraints_.empty() || capacitance_.constraints().size() != constraints_.size()) {
    Reproduction r;
    r.displacement = displacements();
    r.force = last_.force;
    return r;
  }
  const std::vector<double> saved = prescribed_;
  const SolveReport saved_report = last_;
  std::size_t o = 0;
  for (std::size_t i = 0; i < constraints_.size(); ++i) {
    const Constraint& c = constraints_[i];
    // A user constraint takes the field where its values came from (its own vertex, or the mean
    // over the vertices merged into it); a contact constraint the field at its vertex.
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    if (i < solved_sources_.size()) {  // empty when not degraded
      for (std::int32_t v : solved_sources_[i]) x += field.row(v).transpose();
      x /= static_cast<double>(solved_sources_[i].size());
    } else {
      x = field.row(c.vertex).transpose();
    }
    if (c.normal_only)
      prescribed_[o] = c.normal.dot(x);
    else
      for (int a = 0; a < 3; ++a) prescribed_[o + a] = x[a];
    o += c.size();
  }
  Reproduction r;
  solve_current_set();
  field_valid_ = false;
  r.displacement = displacements();
  r.force = last_.force;
  prescribed_ = saved;
  solve_current_set();
  field_valid_ = false;
  last_ = saved_report;
  return r;
}

void Simulator::solve_reference() {
  const std::int64_t n = num_vertices();
  for (const Constraint& c : constraints_)
    if (c.level < model_->mesh().levels)
      throw Error(
          fmt::format("the direct solver takes finest-level constraints only (vertex {} is constrained at level {})",
                      c.vertex, c.level));
  BoundaryConditions bc = BoundaryConditions::traction_free(n);
  for (std::int64_t v = 0; v < n; ++v)
    if (model_->is_fixed(static_cast<std::int32_t>(v))) bc.type[v] = NodeCondition::displacement;  // u = 0
  for (std::int32_t v : loaded_) bc.value.row(v) = applied_traction_.row(v);
  std::size_t o = 0;
  for (const Constraint& c : constraints_) {
    if (c.normal_only) {
      bc.type[c.vertex] = NodeCondition::normal_displacement;
      bc.normal.row(c.vertex) = c.normal.transpose();
      bc.normal_value[c.vertex] = prescribed_[o++];
    } else {
      bc.type[c.vertex] = NodeCondition::displacement;
      bc.value.row(c.vertex) = Eigen::RowVector3d(prescribed_[o], prescribed_[o + 1], prescribed_[o + 2]);
      o += 3;
    }
  }
  bc.body_force = body_force_;
  reference_solution_ = reference_->solve(bc);
  std::vector<Eigen::Vector3d> p(constraints_.size());
  for (std::size_t i = 0; i < constraints_.size(); ++i) {
    const Constraint& c = constraints_[i];
    Eigen::Vector3d t = reference_solution_->traction.row(c.vertex).transpose();
    // The specified tangential part is added back by set_traction_field.
    p[i] = c.normal_only ? Eigen::Vector3d(c.normal * c.normal.dot(t)) : t;
  }
  set_traction_field(p);
  displacement_ = reference_solution_->displacement;
  field_valid_ = true;
}

void Simulator::evaluate_field() {
  if (field_valid_) return;
  field_sum_.sync(field_terms_, body_force_);
  // The whole field straight into the displacements; the support rows (tractions / E there) are
  // moved aside and cleared.
  field_sum_.all(displacement_);
  for (std::size_t i = 0; i < fixed_vertices_.size(); ++i) {
    const std::int32_t v = fixed_vertices_[i];
    support_field_.row(static_cast<Eigen::Index>(i)) = displacement_.row(v);
    displacement_.row(v).setZero();
  }
  // Fully constrained vertices take their prescribed displacement exactly (the CMA reproduces it
  // to round-off; the exactness tests compare the field itself).
  std::size_t o = 0;
  for (const Constraint& c : constraints_) {
    if (!c.normal_only)
      displacement_.row(c.vertex) = Eigen::RowVector3d(prescribed_[o], prescribed_[o + 1], prescribed_[o + 2]);
    o += c.size();
  }
  field_valid_ = true;
}

// ---------------------------------------------------------------------------------------------
// Contact

void Simulator::solve_contact() {
  if (options_.local_contact && contact_.obstacle().kind == Obstacle::Kind::sphere) {
    // Only near the tool: rows of the field at the vertices the contact looks at (selective
    // evaluation, §3.2.4), never all of it.
    auto row = [this](std::int32_t v) -> Eigen::Vector3d { return field_sum_.row(v); };
    const ContactSolver::ActiveSetReport active = contact_.run_active_set_near(
        [this] {
          solve_fixed_set();
          const auto t_field = std::chrono::steady_clock::now();
          field_sum_.sync(field_terms_, body_force_);
          last_.field_us += microseconds_since(t_field);
        },
        row, traction_field_, user_index_);
    last_.contact_converged = active.converged;
    last_.contact_iterations = active.iterations;
    last_.max_penetration = contact_.max_penetration_near(row);
    return;
  }
  const ContactSolver::ActiveSetReport active = contact_.run_active_set(
      [this] {
        solve_fixed_set();
        const auto t_field = std::chrono::steady_clock::now();
        evaluate_field();
        last_.field_us += microseconds_since(t_field);
      },
      displacement_, traction_field_, user_index_);
  last_.contact_converged = active.converged;
  last_.contact_iterations = active.iterations;
  last_.max_penetration = contact_.max_penetration(displacement_);
}

SolveReport Simulator::solve() {
  const auto t0 = std::chrono::steady_clock::now();
  const SolveReport previous = last_;
  try {
    last_.contact_iterations = 0;
    last_.capacitance_us = last_.constraint_solve_us = last_.field_us = 0;
    last_.contact_converged = true;
    last_.max_penetration = 0;
    switch (contact_.obstacle().kind) {
      case Obstacle::Kind::none:
        contact_.drop_contacts();
        solve_fixed_set();
        break;
      case Obstacle::Kind::point:
        contact_.update_point_probe(user_index_);
        solve_fixed_set();
        break;
      case Obstacle::Kind::sphere:
      case Obstacle::Kind::plane:
        solve_contact();
        break;
    }
  } catch (...) {
    last_ = previous;
    constraints_ = solved_constraints_;
    prescribed_ = solved_prescribed_;
    throw;
  }
  solved_constraints_ = constraints_;
  solved_prescribed_ = prescribed_;
  last_.constraints = static_cast<std::int64_t>(constraints_.size());
  last_.contact_vertices = static_cast<std::int64_t>(contact_.constraints().size());
  last_.capacitance = capacitance_.counters();
  last_.microseconds = microseconds_since(t0);
  // The cost model learns from what solves really take (a plain solve, no contact rounds).
  if (contact_.obstacle().kind == Obstacle::Kind::none) degradation_.learn(last_.microseconds);
  return last_;
}

// ---------------------------------------------------------------------------------------------
// Results

Eigen::Vector3d Simulator::displacement(std::int32_t vertex) {
  if (vertex < 0 || vertex >= num_vertices())
    throw Error(fmt::format("vertex {} is not in the mesh (0..{})", vertex, num_vertices() - 1));
  if (field_valid_) return displacement_.row(vertex).transpose();
  if (model_->is_fixed(vertex)) return Eigen::Vector3d::Zero();
  // Selective evaluation (§3.2.4): this row only.
  field_sum_.sync(field_terms_, body_force_);
  Eigen::Vector3d u = field_sum_.row(vertex);
  std::size_t o = 0;
  for (const Constraint& c : constraints_) {
    if (!c.normal_only && c.vertex == vertex)
      return Eigen::Vector3d(prescribed_[o], prescribed_[o + 1], prescribed_[o + 2]);
    o += c.size();
  }
  return u;
}

Eigen::MatrixXd Simulator::displacements(const std::vector<std::int32_t>& vertices) {
  Eigen::MatrixXd out(static_cast<Eigen::Index>(vertices.size()), 3);
  for (std::size_t a = 0; a < vertices.size(); ++a)
    out.row(static_cast<Eigen::Index>(a)) = displacement(vertices[a]).transpose();
  return out;
}

const Eigen::MatrixXd& Simulator::displacements() {
  evaluate_field();
  return displacement_;
}

Eigen::MatrixXd Simulator::displacements_at_level(int level) {
  const MultiresMesh& mesh = model_->mesh();
  if (level < 0 || level > mesh.levels) throw Error(fmt::format("level {} is outside 0..{}", level, mesh.levels));
  const std::int64_t nl = mesh.level_count[static_cast<std::size_t>(level)];
  Eigen::MatrixXd u(nl, 3);
  if (reference_) {
    u = displacements().topRows(nl);
    return u;
  }
  field_sum_.sync(field_terms_, body_force_);
  field_sum_.up_to_level(level, u);
  for (std::int64_t v = 0; v < nl; ++v)
    if (model_->is_fixed(static_cast<std::int32_t>(v))) u.row(v).setZero();
  std::size_t o = 0;
  for (const Constraint& c : constraints_) {
    if (!c.normal_only && c.vertex < nl)
      u.row(c.vertex) = Eigen::RowVector3d(prescribed_[o], prescribed_[o + 1], prescribed_[o + 2]);
    o += c.size();
  }
  return u;
}

MatrixX3d Simulator::detail_positions(int level) {
  const MultiresMesh& mesh = model_->mesh();
  MatrixX3d u = displacements_at_level(level);
  for (int l = level; l < mesh.levels; ++l) {
    const SubdivisionStep step = subdivide_connectivity(mesh.faces[static_cast<std::size_t>(l)], u.rows());
    u = loop_positions(u, mesh.faces[static_cast<std::size_t>(l)], step, mesh.weights);
  }
  return mesh.V + u;
}

Eigen::Vector3d Simulator::traction(std::int32_t vertex) {
  if (vertex < 0 || vertex >= num_vertices())
    throw Error(fmt::format("vertex {} is not in the mesh (0..{})", vertex, num_vertices() - 1));
  if (!model_->is_fixed(vertex)) return traction_field_.row(vertex).transpose();
  if (reference_solution_ && reference_) return reference_solution_->traction.row(vertex).transpose();
  // Support traction: the fixed row of the field, E-scaled.
  if (field_valid_)
    return model_->youngs_modulus() * support_field_.row(support_index_[static_cast<std::size_t>(vertex)]).transpose();
  field_sum_.sync(field_terms_, body_force_);
  return model_->youngs_modulus() * field_sum_.row(vertex);
}

Eigen::MatrixXd Simulator::tractions() {
  if (reference_ && reference_solution_) return reference_solution_->traction;
  evaluate_field();
  Eigen::MatrixXd out = traction_field_;
  for (std::size_t i = 0; i < fixed_vertices_.size(); ++i)
    out.row(fixed_vertices_[i]) = model_->youngs_modulus() * support_field_.row(static_cast<Eigen::Index>(i));
  return out;
}

std::vector<Constraint> Simulator::constrained() const { return solved_constraints_; }

std::vector<std::int32_t> Simulator::contact_vertices() const {
  std::vector<std::int32_t> out;
  for (std::size_t i = user_.size(); i < solved_constraints_.size(); ++i) out.push_back(solved_constraints_[i].vertex);
  return out;
}

Eigen::Vector3d Simulator::proxy_position() {
  const std::int32_t proxy = contact_.proxy_vertex();
  if (proxy < 0) return contact_.obstacle().center;
  return model_->mesh().V.row(proxy).transpose() + displacement(proxy);
}

}  // namespace gf
