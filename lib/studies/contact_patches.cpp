#include "gf/studies/contact_patches.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

#include <fmt/core.h>
#include <Eigen/SVD>

#include "formats/hdf5_file.h"
#include "gf/core/dense_lu.h"
#include "gf/core/error.h"
#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/contact_solver.h"
#include "gf/runtime/simulator.h"
#include "gf/runtime/solution_error.h"

namespace gf {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

// A free vertex with a GF column; false for one outside the mesh (is_fixed does not check the range).
bool usable(const GreensOperator& op, std::int32_t v) {
  return v >= 0 && v < op.num_vertices() && !op.is_fixed(v) && op.has_column(v);
}

double norm_1(const Eigen::MatrixXd& A) { return A.size() == 0 ? 0.0 : A.cwiseAbs().colwise().sum().maxCoeff(); }

// Finest-mesh neighbours of every vertex, ascending.
std::vector<std::vector<std::int32_t>> finest_neighbours(const MultiresMesh& mesh) {
  std::vector<std::vector<std::int32_t>> nb(static_cast<std::size_t>(mesh.num_vertices()));
  const MatrixX3i& F = mesh.faces.back();
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const std::int32_t a = F(f, k), b = F(f, (k + 1) % 3);
      nb[static_cast<std::size_t>(a)].push_back(b);
      nb[static_cast<std::size_t>(b)].push_back(a);
    }
  for (auto& l : nb) {
    std::sort(l.begin(), l.end());
    l.erase(std::unique(l.begin(), l.end()), l.end());
  }
  return nb;
}

// Relative errors of per-vertex vectors (rows) against a reference.
double relative_fro(const Eigen::MatrixXd& x, const Eigen::MatrixXd& ref) {
  const double d = ref.norm();
  return d > 0 ? (x - ref).norm() / d : ((x - ref).norm() == 0 ? 0.0 : nan);
}
double relative_max(const Eigen::MatrixXd& x, const Eigen::MatrixXd& ref) {
  if (ref.rows() == 0) return 0;
  const double d = ref.rowwise().norm().maxCoeff(), e = (x - ref).rowwise().norm().maxCoeff();
  return d > 0 ? e / d : (e == 0 ? 0.0 : nan);
}
double relative_vec(const Eigen::Vector3d& x, const Eigen::Vector3d& ref) {
  const double d = ref.norm(), e = (x - ref).norm();
  return d > 0 ? e / d : (e == 0 ? 0.0 : nan);
}

// Rows of the free vertices of an n x 3 field.
Eigen::MatrixXd free_rows(const GreensOperator& op, const Eigen::Ref<const Eigen::MatrixXd>& field) {
  std::vector<Eigen::Index> rows;
  for (std::int64_t v = 0; v < op.num_vertices(); ++v)
    if (!op.is_fixed(static_cast<std::int32_t>(v))) rows.push_back(static_cast<Eigen::Index>(v));
  Eigen::MatrixXd out(static_cast<Eigen::Index>(rows.size()), 3);
  for (std::size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = field.row(rows[i]);
  return out;
}

// One model's C, verdict and solution for one constraint set.
struct PatchSolution {
  PatchOnModel figures;
  Eigen::MatrixXd C;
  Eigen::MatrixXd traction;      // s x 3, E-scaled
  Eigen::MatrixXd displacement;  // free vertices x 3
};

PatchSolution solve_patch(const GreensOperator& op, const std::vector<Constraint>& set, const Eigen::VectorXd& rhs) {
  const auto s = static_cast<Eigen::Index>(set.size());
  const auto m = static_cast<Eigen::Index>(rhs.size());
  std::vector<std::int32_t> vertices(set.size());
  for (std::size_t i = 0; i < set.size(); ++i) vertices[i] = set[i].vertex;
  // C = -D^T Ξ_SS D (eq. 19) from the operator's blocks.
  Eigen::MatrixXd X(3 * s, 3 * s);
  for (Eigen::Index b = 0; b < s; ++b)
    op.column_blocks(vertices[static_cast<std::size_t>(b)], vertices, X.middleCols(3 * b, 3));
  PatchSolution out;
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(3 * s, m);
  for (Eigen::Index i = 0, o = 0; i < s; ++i) {
    const Constraint& c = set[static_cast<std::size_t>(i)];
    if (c.normal_only)
      D.block(3 * i, o++, 3, 1) = c.normal;
    else
      for (int k = 0; k < 3; ++k) D(3 * i + k, o++) = 1;
  }
  out.C = -(D.transpose() * X * D);
  out.figures.cond_1 = condition_1(out.C);
  if (out.C.allFinite()) {
    const Eigen::VectorXd sv = Eigen::BDCSVD<Eigen::MatrixXd>(out.C).singularValues();
    out.figures.sigma_max = sv(0);
    out.figures.sigma_min = sv(sv.size() - 1);
  }
  // The runtime's verdict, and its solve where it accepts the set; else an unguarded LU solve.
  CapacitanceOptions co;
  co.cache_bytes = 0;
  CapacitanceMatrix cap(op, co);
  Eigen::VectorXd g;
  try {
    cap.refactor(set);
    g = cap.solve(rhs);
    SolutionErrorModel error_model(op);
    out.figures.predicted_error = error_model.estimate(cap, g).force;
    out.figures.inaccurate = error_model.active() && out.figures.predicted_error > 3 * op.threshold_rms_error();
  } catch (const Error& e) {
    out.figures.refused = true;
    out.figures.refusal = e.what();
    try {
      g = DenseLU(out.C).solve(rhs);
    } catch (const Error&) {
      g.resize(0);  // exactly singular
    }
  }
  out.figures.solved = g.size() == m && g.allFinite();
  if (!out.figures.solved) return out;
  const Eigen::VectorXd t_all = D * g;
  out.traction.resize(s, 3);
  for (Eigen::Index i = 0; i < s; ++i) out.traction.row(i) = t_all.segment<3>(3 * i).transpose();
  auto acc = op.accumulator();
  for (Eigen::Index i = 0; i < s; ++i) {
    const std::int32_t v = vertices[static_cast<std::size_t>(i)];
    const Eigen::Vector3d t = out.traction.row(i).transpose();
    acc->add(v, t);
    out.figures.force += op.nodal_area()(v) * t * op.youngs_modulus();
  }
  Eigen::MatrixXd field(op.num_vertices(), 3);
  acc->all(field);
  out.displacement = free_rows(op, field);
  return out;
}

void check_same_model(const GreensOperator& a, const GreensOperator& b, const ContactPatchOptions& o) {
  const bool same = a.num_vertices() == b.num_vertices() && a.mesh().V == b.mesh().V &&
                    a.mesh().faces.size() == b.mesh().faces.size() && a.mesh().faces.back() == b.mesh().faces.back() &&
                    a.support().fixed == b.support().fixed;
  if (!same)
    throw Error(
        fmt::format("{}: not a model of the mesh and support of {} ({} and {} vertices, or other positions, "
                    "faces or support)",
                    o.model_name, o.reference_name, a.num_vertices(), b.num_vertices()));
}

void check_options(const ContactPatchOptions& o) {
  if (o.sizes.empty()) throw UsageError("the contact-patch study needs at least one patch size");
  for (std::int64_t s : o.sizes)
    if (s < 1) throw UsageError(fmt::format("patch size {}: a patch needs at least 1 vertex", s));
  if (!(o.direction.allFinite() && o.direction.norm() > 0))
    throw UsageError("the seed direction must be a finite non-zero vector");
  if (!(std::isfinite(o.push) && o.push > 0)) throw UsageError("the patch's push must be finite and > 0");
  if (o.sphere_contacts < 0) throw UsageError("the sphere's contact count must be >= 0");
  if (!(std::isfinite(o.sphere_radius) && o.sphere_radius > 0))
    throw UsageError("the sphere radius must be finite and > 0");
  if (!(std::isfinite(o.sphere_first_depth) && o.sphere_first_depth > 0))
    throw UsageError("the sphere's first depth must be finite and > 0");
  if (o.sphere_max_frames < 1) throw UsageError("the sphere run needs at least 1 frame");
}

PatchCase patch_case(const GreensOperator& model, const GreensOperator& reference,
                     const std::vector<std::int32_t>& patch, bool normal_only, const Eigen::MatrixXd& normals,
                     double delta) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::int32_t v : patch) mean += normals.row(v).transpose();
  mean = mean.norm() > 0 ? Eigen::Vector3d(mean.normalized()) : Eigen::Vector3d(normals.row(patch.front()).transpose());
  const Eigen::Vector3d push = -delta * mean;  // ū: inwards along the mean outward normal
  std::vector<Constraint> set;
  Eigen::VectorXd rhs(static_cast<Eigen::Index>(patch.size()) * (normal_only ? 1 : 3));
  Eigen::Index o = 0;
  for (std::int32_t v : patch) {
    Constraint c;
    c.vertex = v;
    c.normal_only = normal_only;
    if (normal_only) {
      c.normal = normals.row(v).transpose();
      rhs(o++) = -c.normal.dot(push);
    } else {
      rhs.segment<3>(o) = -push;
      o += 3;
    }
    set.push_back(c);
  }
  PatchCase pc;
  pc.vertices = static_cast<std::int64_t>(patch.size());
  pc.scalars = rhs.size();
  pc.normal_only = normal_only;
  const PatchSolution a = solve_patch(model, set, rhs);
  const PatchSolution b = &model == &reference ? a : solve_patch(reference, set, rhs);
  pc.model = a.figures;
  pc.reference = b.figures;
  const double cn = norm_1(b.C);
  pc.capacitance_error_1 = cn > 0 ? norm_1(a.C - b.C) / cn : nan;
  if (a.figures.solved && b.figures.solved) {
    pc.traction_error_fro = relative_fro(a.traction, b.traction);
    pc.traction_error_max = relative_max(a.traction, b.traction);
    pc.displacement_error_fro = relative_fro(a.displacement, b.displacement);
    pc.displacement_error_max = relative_max(a.displacement, b.displacement);
    pc.force_error = relative_vec(a.figures.force, b.figures.force);
  }
  return pc;
}

SphereContactRun sphere_run(std::shared_ptr<const GreensOperator> model,
                            std::shared_ptr<const GreensOperator> reference, std::int32_t seed, double diagonal,
                            const ContactPatchOptions& o) {
  SphereContactRun run;
  run.radius = o.sphere_radius;
  run.target_contacts = o.sphere_contacts;
  Simulator ref(reference), sim(model);
  const Eigen::Vector3d p = reference->mesh().V.row(seed).transpose();
  const Eigen::Vector3d n = ref.vertex_normals().row(seed).transpose();
  const double R = o.sphere_radius * diagonal;
  double depth = o.sphere_first_depth;
  run.all_finest = true;
  for (int f = 0; f < o.sphere_max_frames; ++f) {
    Obstacle sphere;
    sphere.kind = Obstacle::Kind::sphere;
    sphere.radius = R;
    sphere.center = p + n * (R - depth * diagonal);
    ref.set_obstacle(sphere);
    sim.set_obstacle(sphere);
    SphereFrame fr;
    fr.depth = depth;
    SolveReport rr;
    try {
      rr = ref.solve();
    } catch (const Error& e) {
      throw Error(fmt::format("{}: the sphere at depth {:.4g} x the diagonal is refused on the reference: {}",
                              o.reference_name, depth, e.what()));
    }
    fr.reference_contacts = rr.contact_vertices;
    fr.reference_rounds = rr.contact_iterations;
    fr.reference_converged = rr.contact_converged;
    try {
      const SolveReport r = sim.solve();
      fr.contacts = r.contact_vertices;
      fr.rounds = r.contact_iterations;
      fr.converged = r.contact_converged;
      fr.degraded = r.degraded || r.ill_conditioned;
      fr.predicted_error = r.predicted_error;
      fr.inaccurate = r.inaccurate;
      fr.displacement_error_fro =
          relative_fro(free_rows(*model, sim.displacements()), free_rows(*reference, ref.displacements()));
      fr.displacement_error_max =
          relative_max(free_rows(*model, sim.displacements()), free_rows(*reference, ref.displacements()));
      fr.force_error = relative_vec(r.force, rr.force);
    } catch (const Error& e) {
      fr.refused = true;
      fr.refusal = e.what();
      sim.clear();  // the next frame starts from no contact, not from the set that was refused
    }
    run.all_finest = run.all_finest && !fr.refused && !fr.degraded;
    run.frames.push_back(fr);
    if (rr.contact_vertices >= o.sphere_contacts) {
      run.reached = true;
      break;
    }
    // The contact area of a sphere pressed into a smooth surface grows about linearly with the
    // depth: aim 10% past the target, by steps small enough for the warm-started active set.
    if (depth >= o.sphere_radius) break;  // the centre would pass the surface point
    const double need = 1.1 * static_cast<double>(o.sphere_contacts) /
                        static_cast<double>(std::max<std::int64_t>(rr.contact_vertices, 1));
    depth = std::min(depth * std::clamp(need, 1.1, 1.6), o.sphere_radius);
  }
  return run;
}

std::string num(double x) { return std::isfinite(x) ? fmt::format("{}", x) : std::string(); }
std::string json_num(double x) { return std::isfinite(x) ? fmt::format("{}", x) : std::string("null"); }

std::string on_model_json(const PatchOnModel& m) {
  return h5::JsonObject()
      .add_raw("cond_1", json_num(m.cond_1))
      .add_raw("sigma_min", json_num(m.sigma_min))
      .add_raw("sigma_max", json_num(m.sigma_max))
      .add("refused", m.refused)
      .add_raw("refusal", m.refused ? h5::json_quote(m.refusal) : "null")
      .add("solved", m.solved)
      .add_raw("predicted_error", json_num(m.predicted_error))
      .add("inaccurate", m.inaccurate)
      .add_raw("force", m.solved ? fmt::format("[{}, {}, {}]", json_num(m.force.x()), json_num(m.force.y()),
                                               json_num(m.force.z()))
                                 : "null")
      .str();
}

}  // namespace

double condition_1(const Eigen::MatrixXd& C) {
  if (C.size() == 0) return 1.0;
  if (!C.allFinite()) return std::numeric_limits<double>::infinity();
  try {
    const DenseLU lu(C);
    const Eigen::MatrixXd inv = lu.solve(Eigen::MatrixXd::Identity(C.rows(), C.cols()));
    const double c = norm_1(C) * norm_1(inv);
    return std::isfinite(c) ? c : std::numeric_limits<double>::infinity();
  } catch (const Error&) {
    return std::numeric_limits<double>::infinity();
  }
}

Eigen::Vector3d axis_direction(const std::string& spec) {
  if (spec.size() != 2 || (spec[0] != '+' && spec[0] != '-') || spec[1] < 'x' || spec[1] > 'z')
    throw UsageError(fmt::format("direction '{}': give +x, -x, +y, -y, +z or -z", spec));
  Eigen::Vector3d u = Eigen::Vector3d::Zero();
  u(spec[1] - 'x') = spec[0] == '+' ? 1.0 : -1.0;
  return u;
}

std::int32_t farthest_free_along(const GreensOperator& model, const Eigen::Vector3d& direction) {
  std::int32_t best = -1;
  double best_d = -std::numeric_limits<double>::infinity();
  for (std::int64_t v = 0; v < model.num_vertices(); ++v) {
    const auto vi = static_cast<std::int32_t>(v);
    if (!usable(model, vi)) continue;
    const double d = model.mesh().V.row(v).dot(direction);
    if (d > best_d) {
      best_d = d;
      best = vi;
    }
  }
  if (best < 0) throw Error("the model has no free vertex with a GF column");
  return best;
}

std::vector<std::int32_t> adjacent_patch(const GreensOperator& model, std::int32_t seed, std::int64_t count,
                                         const std::string& name) {
  if (seed < 0 || seed >= model.num_vertices() || !usable(model, seed))
    throw Error(fmt::format("{}: seed vertex {} is not a free vertex with a GF column ({} vertices)", name, seed,
                            model.num_vertices()));
  const auto nb = finest_neighbours(model.mesh());
  std::vector<char> seen(static_cast<std::size_t>(model.num_vertices()), 0);
  std::vector<std::int32_t> order{seed};
  seen[static_cast<std::size_t>(seed)] = 1;
  for (std::size_t head = 0; head < order.size() && static_cast<std::int64_t>(order.size()) < count; ++head)
    for (std::int32_t w : nb[static_cast<std::size_t>(order[head])]) {
      if (seen[static_cast<std::size_t>(w)] || !usable(model, w)) continue;
      seen[static_cast<std::size_t>(w)] = 1;
      order.push_back(w);
      if (static_cast<std::int64_t>(order.size()) == count) break;
    }
  if (static_cast<std::int64_t>(order.size()) < count)
    throw Error(
        fmt::format("{}: a patch of {} adjacent vertices asked, but only {} free vertices with GF columns are "
                    "connected to seed vertex {}",
                    name, count, order.size(), seed));
  return order;
}

ContactPatchStudy study_contact_patches(std::shared_ptr<const GreensOperator> model,
                                        std::shared_ptr<const GreensOperator> reference,
                                        const ContactPatchOptions& options) {
  if (!model || !reference) throw UsageError("the contact-patch study needs a model and a reference");
  check_options(options);
  check_same_model(*model, *reference, options);
  ContactPatchStudy out;
  out.model_name = options.model_name;
  out.reference_name = options.reference_name;
  const MatrixX3d& V = model->mesh().V;
  out.diagonal = (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm();
  out.seed_vertex =
      options.seed_vertex >= 0 ? options.seed_vertex : farthest_free_along(*model, options.direction.normalized());
  if (!usable(*reference, out.seed_vertex) && usable(*model, out.seed_vertex))
    throw Error(fmt::format("{}: seed vertex {} has no GF column", options.reference_name, out.seed_vertex));
  std::vector<std::int64_t> sizes = options.sizes;
  std::sort(sizes.begin(), sizes.end());
  sizes.erase(std::unique(sizes.begin(), sizes.end()), sizes.end());
  out.order = adjacent_patch(*model, out.seed_vertex, sizes.back(), options.model_name);
  for (std::int32_t v : out.order)
    if (!usable(*reference, v))
      throw Error(fmt::format("{}: vertex {} of the patch has no GF column", options.reference_name, v));
  const ContactSolver geometry(model);
  const Eigen::MatrixXd& normals = geometry.vertex_normals();
  const double delta = options.push * out.diagonal;
  for (std::int64_t s : sizes) {
    const std::vector<std::int32_t> patch(out.order.begin(), out.order.begin() + s);
    for (bool normal_only : {false, true})
      out.cases.push_back(patch_case(*model, *reference, patch, normal_only, normals, delta));
  }
  if (options.sphere_contacts > 0) {
    out.has_sphere = true;
    out.sphere = sphere_run(model, reference, out.seed_vertex, out.diagonal, options);
  }
  return out;
}

std::string contact_patches_csv(const ContactPatchStudy& s) {
  std::string t =
      "seed_vertex,kind,vertices,scalars,cond1_reference,cond1_model,sigma_min_reference,sigma_min_model,"
      "refused_reference,refused_model,capacitance_error_1,traction_error_fro,traction_error_max,"
      "displacement_error_fro,displacement_error_max,force_error\n";
  for (const PatchCase& c : s.cases)
    t += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", s.seed_vertex,
                     c.normal_only ? "normal" : "full", c.vertices, c.scalars, num(c.reference.cond_1),
                     num(c.model.cond_1), num(c.reference.sigma_min), num(c.model.sigma_min),
                     c.reference.refused ? 1 : 0, c.model.refused ? 1 : 0, num(c.capacitance_error_1),
                     num(c.traction_error_fro), num(c.traction_error_max), num(c.displacement_error_fro),
                     num(c.displacement_error_max), num(c.force_error));
  return t;
}

std::string contact_patches_json(const ContactPatchStudy& s) {
  std::string cases = "[";
  for (std::size_t i = 0; i < s.cases.size(); ++i) {
    const PatchCase& c = s.cases[i];
    cases += (i ? ", " : "") + h5::JsonObject()
                                   .add("kind", c.normal_only ? "normal" : "full")
                                   .add("vertices", c.vertices)
                                   .add("scalars", c.scalars)
                                   .add_raw("model", on_model_json(c.model))
                                   .add_raw("reference", on_model_json(c.reference))
                                   .add_raw("capacitance_error_1", json_num(c.capacitance_error_1))
                                   .add_raw("traction_error_fro", json_num(c.traction_error_fro))
                                   .add_raw("traction_error_max", json_num(c.traction_error_max))
                                   .add_raw("displacement_error_fro", json_num(c.displacement_error_fro))
                                   .add_raw("displacement_error_max", json_num(c.displacement_error_max))
                                   .add_raw("force_error", json_num(c.force_error))
                                   .str();
  }
  std::string sphere = "null";
  if (s.has_sphere) {
    std::string frames = "[";
    for (std::size_t i = 0; i < s.sphere.frames.size(); ++i) {
      const SphereFrame& f = s.sphere.frames[i];
      frames += (i ? ", " : "") + h5::JsonObject()
                                      .add("depth", f.depth)
                                      .add("contacts", f.contacts)
                                      .add("reference_contacts", f.reference_contacts)
                                      .add("rounds", static_cast<std::int64_t>(f.rounds))
                                      .add("reference_rounds", static_cast<std::int64_t>(f.reference_rounds))
                                      .add("converged", f.converged)
                                      .add("reference_converged", f.reference_converged)
                                      .add("refused", f.refused)
                                      .add_raw("refusal", f.refused ? h5::json_quote(f.refusal) : "null")
                                      .add("degraded", f.degraded)
                                      .add_raw("predicted_error", json_num(f.predicted_error))
                                      .add("inaccurate", f.inaccurate)
                                      .add_raw("displacement_error_fro", json_num(f.displacement_error_fro))
                                      .add_raw("displacement_error_max", json_num(f.displacement_error_max))
                                      .add_raw("force_error", json_num(f.force_error))
                                      .str();
    }
    sphere = h5::JsonObject()
                 .add("radius", s.sphere.radius)
                 .add("target_contacts", s.sphere.target_contacts)
                 .add("reached", s.sphere.reached)
                 .add("all_finest", s.sphere.all_finest)
                 .add_raw("frames", frames + "]")
                 .str();
  }
  return h5::JsonObject()
             .add("model", s.model_name)
             .add("reference", s.reference_name)
             .add("seed_vertex", static_cast<std::int64_t>(s.seed_vertex))
             .add("diagonal", s.diagonal)
             .add_raw("patches", cases + "]")
             .add_raw("sphere", sphere)
             .str() +
         "\n";
}

}  // namespace gf
