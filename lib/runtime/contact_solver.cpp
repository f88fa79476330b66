#include "gf/runtime/contact_solver.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "input_checks.h"

namespace gf {

using detail::kMaxMagnitude;
using detail::require_finite;

ContactSolver::ContactSolver(std::shared_ptr<const GreensOperator> model, ContactOptions options)
    : model_(std::move(model)), options_(options) {
  const std::int64_t n = model_->num_vertices();
  // Undeformed vertex normals (area-weighted face normals, outward) and the 1-rings.
  const MatrixX3d& V = model_->mesh().V;
  const MatrixX3i& F = model_->mesh().faces.back();
  normals_ = Eigen::MatrixXd::Zero(n, 3);
  neighbours_.assign(static_cast<std::size_t>(n), {});
  double volume6 = 0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    const Eigen::Vector3d area2 = (b - a).cross(c - a);
    volume6 += a.dot(b.cross(c));
    for (int k = 0; k < 3; ++k) {
      normals_.row(F(f, k)) += area2.transpose();
      neighbours_[F(f, k)].push_back(F(f, (k + 1) % 3));
      neighbours_[F(f, k)].push_back(F(f, (k + 2) % 3));
    }
  }
  const double orientation = volume6 < 0 ? -1.0 : 1.0;  // normals point out of the body
  for (std::int64_t v = 0; v < n; ++v) {
    const double len = normals_.row(v).norm();
    if (len > 0) normals_.row(v) *= orientation / len;
    auto& nb = neighbours_[v];
    std::sort(nb.begin(), nb.end());
    nb.erase(std::unique(nb.begin(), nb.end()), nb.end());
  }
  const Eigen::Vector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  model_size_ = (hi - lo).norm();
  centroid_ = 0.5 * (lo + hi);
  bounding_radius_ = 0;
  for (std::int64_t v = 0; v < n; ++v)
    bounding_radius_ = std::max(bounding_radius_, (V.row(v).transpose() - centroid_).norm());
}

void ContactSolver::set_obstacle(const Obstacle& obstacle) {
  Obstacle o = obstacle;
  require_finite(o.center, "probe position");
  if (o.kind == Obstacle::Kind::sphere && !(o.radius > 0 && o.radius <= kMaxMagnitude))
    throw Error(
        fmt::format("the probe sphere's radius must be a number in (0, {:g}], not {}", kMaxMagnitude, o.radius));
  if (o.kind == Obstacle::Kind::plane) {
    require_finite(o.normal, "probe plane normal");
    if (o.normal.norm() < 1e-12) throw Error("the probe plane's normal is zero");
    o.normal.normalize();
  }
  if (o.kind != obstacle_.kind) {
    contact_.clear();
    contact_value_.clear();
    proxy_vertex_ = -1;
  }
  obstacle_ = o;
}

void ContactSolver::clear() {
  obstacle_ = Obstacle{};
  contact_.clear();
  contact_value_.clear();
  proxy_vertex_ = -1;
}

void ContactSolver::drop_contacts() {
  contact_.clear();
  contact_value_.clear();
}

double ContactSolver::gap(std::int32_t v, const Eigen::Vector3d& x, Eigen::Vector3d* normal, double* value) const {
  const Eigen::Vector3d X = model_->mesh().V.row(v).transpose();
  if (obstacle_.kind == Obstacle::Kind::sphere) {
    Eigen::Vector3d d = x - obstacle_.center;
    const double len = d.norm();
    Eigen::Vector3d n = len > 1e-300 ? Eigen::Vector3d(d / len) : Eigen::Vector3d(normals_.row(v).transpose());
    if (normal) *normal = n;
    // Onto the sphere along n: n·(c + R n - X) (the node lands on the tangent plane).
    if (value) *value = n.dot(obstacle_.center - X) + obstacle_.radius;
    return len - obstacle_.radius;
  }
  // Plane
  if (normal) *normal = obstacle_.normal;
  if (value) *value = obstacle_.normal.dot(obstacle_.center - X);
  return obstacle_.normal.dot(x - obstacle_.center);
}

void ContactSolver::warm_start(const Eigen::MatrixXd& displacement, const std::vector<std::int32_t>& user_index) {
  const MatrixX3d& V = model_->mesh().V;
  // Warm start: last frame's contact set, minus vertices the user now constrains.
  {
    std::vector<Constraint> kept;
    std::vector<double> kept_value;
    for (std::size_t i = 0; i < contact_.size(); ++i)
      if (user_index[static_cast<std::size_t>(contact_[i].vertex)] < 0) {
        kept.push_back(contact_[i]);
        kept_value.push_back(contact_value_[i]);
      }
    contact_ = std::move(kept);
    contact_value_ = std::move(kept_value);
  }
  // Re-aim the warm-start constraints at the moved obstacle from the last positions.
  for (std::size_t i = 0; i < contact_.size(); ++i) {
    const std::int32_t v = contact_[i].vertex;
    const Eigen::Vector3d x = V.row(v).transpose() + displacement.row(v).transpose();
    gap(v, x, &contact_[i].normal, &contact_value_[i]);
  }
}

ContactSolver::ActiveSetReport ContactSolver::run_active_set(const std::function<void()>& solve,
                                                             const Eigen::MatrixXd& displacement,
                                                             const Eigen::MatrixXd& traction,
                                                             const std::vector<std::int32_t>& user_index) {
  const std::int64_t n = model_->num_vertices();
  const double tol = options_.tolerance * model_size_;
  const MatrixX3d& V = model_->mesh().V;
  warm_start(displacement, user_index);
  std::vector<char> in_contact(static_cast<std::size_t>(n), 0);
  ActiveSetReport report;
  int iteration = 0;
  const int max_iterations = std::max(1, options_.max_iterations);
  for (iteration = 1; iteration <= max_iterations; ++iteration) {
    solve();
    for (const Constraint& c : contact_) in_contact[c.vertex] = 1;
    // Tensile contact tractions (n·p < 0: the obstacle would pull) are released.
    double max_pressure = 0;
    for (const Constraint& c : contact_)
      max_pressure = std::max(max_pressure, std::abs(c.normal.dot(traction.row(c.vertex).transpose())));
    std::vector<std::pair<double, std::size_t>> tensile;
    for (std::size_t i = 0; i < contact_.size(); ++i) {
      const double lambda = contact_[i].normal.dot(traction.row(contact_[i].vertex).transpose());
      if (lambda < -1e-9 * max_pressure) tensile.push_back({lambda, i});
    }
    // Penetrating free vertices are constrained onto the obstacle.
    std::vector<std::pair<double, std::int32_t>> penetrating;
    for (std::int64_t v = 0; v < n; ++v) {
      const std::int32_t vi = static_cast<std::int32_t>(v);
      if (in_contact[v] || model_->is_fixed(vi) || user_index[v] >= 0 || !model_->has_column(vi)) continue;
      const Eigen::Vector3d x = V.row(v).transpose() + displacement.row(v).transpose();
      const double g = gap(vi, x, nullptr, nullptr);
      if (g < -tol) penetrating.push_back({g, vi});
    }
    // Sphere: the contact normals follow the nodes (frictionless contact pushes along the radius).
    bool normals_moved = false;
    std::vector<std::pair<Eigen::Vector3d, double>> renormal(contact_.size());
    if (obstacle_.kind == Obstacle::Kind::sphere) {
      for (std::size_t i = 0; i < contact_.size(); ++i) {
        const std::int32_t v = contact_[i].vertex;
        const Eigen::Vector3d x = V.row(v).transpose() + displacement.row(v).transpose();
        gap(v, x, &renormal[i].first, &renormal[i].second);
        if ((renormal[i].first - contact_[i].normal).norm() > 1e-9) normals_moved = true;
      }
    }
    for (const Constraint& c : contact_) in_contact[c.vertex] = 0;
    if (tensile.empty() && penetrating.empty() && !normals_moved) {
      report.converged = true;
      break;
    }
    if (iteration == max_iterations) break;  // the last solve stands; reported as not converged
    // Past half the budget, change one vertex per round (the worst), which cannot cycle as easily.
    const bool one_at_a_time = iteration > max_iterations / 2;
    if (one_at_a_time) {
      if (!penetrating.empty()) {
        std::sort(penetrating.begin(), penetrating.end());
        penetrating.resize(1);
        tensile.clear();
      } else if (!tensile.empty()) {
        std::sort(tensile.begin(), tensile.end());
        tensile.resize(1);
      }
    }
    if (obstacle_.kind == Obstacle::Kind::sphere)
      for (std::size_t i = 0; i < contact_.size(); ++i) {
        contact_[i].normal = renormal[i].first;
        contact_value_[i] = renormal[i].second;
      }
    std::vector<char> drop(contact_.size(), 0);
    for (const auto& t : tensile) drop[t.second] = 1;
    std::vector<Constraint> next;
    std::vector<double> next_value;
    for (std::size_t i = 0; i < contact_.size(); ++i)
      if (!drop[i]) {
        next.push_back(contact_[i]);
        next_value.push_back(contact_value_[i]);
      }
    for (const auto& [g, v] : penetrating) {
      Constraint c;
      c.vertex = v;
      c.normal_only = true;
      double value = 0;
      const Eigen::Vector3d x = V.row(v).transpose() + displacement.row(v).transpose();
      gap(v, x, &c.normal, &value);
      next.push_back(c);
      next_value.push_back(value);
    }
    contact_ = std::move(next);
    contact_value_ = std::move(next_value);
  }
  report.iterations = std::min(iteration, max_iterations);
  return report;
}

double ContactSolver::max_penetration(const Eigen::MatrixXd& displacement) const {
  double worst = 0;
  const MatrixX3d& V = model_->mesh().V;
  for (std::int64_t v = 0; v < model_->num_vertices(); ++v) {
    if (model_->is_fixed(static_cast<std::int32_t>(v))) continue;
    const Eigen::Vector3d x = V.row(v).transpose() + displacement.row(v).transpose();
    worst = std::max(worst, -gap(static_cast<std::int32_t>(v), x, nullptr, nullptr));
  }
  return worst;
}

void ContactSolver::update_point_probe(const std::vector<std::int32_t>& user_index) {
  const Eigen::Vector3d y = obstacle_.center;
  const MatrixX3d& V = model_->mesh().V;
  const std::int64_t n = model_->num_vertices();
  auto usable = [&](std::int32_t v) {
    return !model_->is_fixed(v) && model_->has_column(v) && user_index[static_cast<std::size_t>(v)] < 0;
  };
  if (proxy_vertex_ >= 0 && !usable(proxy_vertex_)) proxy_vertex_ = -1;
  if (proxy_vertex_ < 0) {
    // Entering: the nearest usable vertex, if the probe is under the surface there. Far from the
    // model (outside its bounding sphere) nothing is searched.
    if ((y - centroid_).norm() <= bounding_radius_) {
      std::int32_t best = -1;
      double best_d = INFINITY;
      for (std::int64_t v = 0; v < n; ++v) {
        const std::int32_t vi = static_cast<std::int32_t>(v);
        if (!usable(vi)) continue;
        const double d = (V.row(v).transpose() - y).squaredNorm();
        if (d < best_d) {
          best_d = d;
          best = vi;
        }
      }
      if (best >= 0 && (y - V.row(best).transpose()).dot(normals_.row(best).transpose()) < 0) proxy_vertex_ = best;
    }
  } else {
    const Eigen::Vector3d n0 = normals_.row(proxy_vertex_).transpose();
    if ((y - V.row(proxy_vertex_).transpose()).dot(n0) >= 0) {
      proxy_vertex_ = -1;  // the probe has left the surface
    } else {
      // Slide over the surface (frictionless): to the neighbour closest to the probe in the
      // tangent plane, while that gets closer.
      auto tangential = [&](std::int32_t v) {
        const Eigen::Vector3d d = y - V.row(v).transpose();
        return (d - n0 * n0.dot(d)).squaredNorm();
      };
      double here = tangential(proxy_vertex_);
      for (std::int64_t step = 0; step < n; ++step) {
        std::int32_t best = -1;
        for (std::int32_t w : neighbours_[proxy_vertex_])
          if (usable(w) && tangential(w) < here) {
            here = tangential(w);
            best = w;
          }
        if (best < 0) break;
        proxy_vertex_ = best;
      }
    }
  }
  contact_.clear();
  contact_value_.clear();
  if (proxy_vertex_ >= 0) {
    Constraint c;
    c.vertex = proxy_vertex_;
    contact_.push_back(c);
    contact_value_.push_back(0);
    probe_displacement_ = y - V.row(proxy_vertex_).transpose();
  }
}

}  // namespace gf
