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
  // The grid: about one vertex per cell on average over the bounding box.
  const Eigen::Vector3d extent = (hi - lo).cwiseMax(1e-12 * std::max(1.0, model_size_));
  cell_ = std::cbrt(extent.prod() / static_cast<double>(std::max<std::int64_t>(n, 1)));
  cell_ = std::max(cell_, extent.maxCoeff() / 256.0);
  grid_lo_ = lo;
  std::int64_t cells = 1;
  for (int a = 0; a < 3; ++a) {
    grid_dims_[a] = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil(extent[a] / cell_)));
    cells *= grid_dims_[a];
  }
  auto cell_of = [&](std::int64_t v) {
    std::array<std::int64_t, 3> i{};
    for (int a = 0; a < 3; ++a)
      i[a] = std::clamp<std::int64_t>(static_cast<std::int64_t>((V(v, a) - grid_lo_[a]) / cell_), 0, grid_dims_[a] - 1);
    return (i[2] * grid_dims_[1] + i[1]) * grid_dims_[0] + i[0];
  };
  cell_start_.assign(static_cast<std::size_t>(cells) + 1, 0);
  for (std::int64_t v = 0; v < n; ++v) ++cell_start_[static_cast<std::size_t>(cell_of(v)) + 1];
  for (std::int64_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_vertices_.resize(static_cast<std::size_t>(n));
  {
    std::vector<std::int64_t> next(cell_start_.begin(), cell_start_.end() - 1);
    for (std::int64_t v = 0; v < n; ++v) cell_vertices_[next[cell_of(v)]++] = static_cast<std::int32_t>(v);
  }
  // Scratch: every vertex can be a candidate; the contact set up to its limit.
  in_contact_.assign(static_cast<std::size_t>(n), 0);
  candidates_.reserve(static_cast<std::size_t>(n));
  penetrating_.reserve(static_cast<std::size_t>(n));
  const std::size_t contacts = static_cast<std::size_t>(options_.max_contacts > 0 ? options_.max_contacts : 64);
  contact_.reserve(contacts);
  contact_value_.reserve(contacts);
  tensile_.reserve(contacts);
  renormal_.reserve(contacts);
  drop_.reserve(contacts);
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

template <class Displacement>
void ContactSolver::warm_start(const Displacement& displacement_of, const std::vector<std::int32_t>& user_index) {
  const MatrixX3d& V = model_->mesh().V;
  // Warm start: last frame's contact set, minus vertices the user now constrains (in place).
  std::size_t kept = 0;
  for (std::size_t i = 0; i < contact_.size(); ++i)
    if (user_index[static_cast<std::size_t>(contact_[i].vertex)] < 0) {
      contact_[kept] = contact_[i];
      contact_value_[kept] = contact_value_[i];
      ++kept;
    }
  contact_.resize(kept);
  contact_value_.resize(kept);
  // Re-aim the warm-start constraints at the moved obstacle from the last positions.
  for (std::size_t i = 0; i < contact_.size(); ++i) {
    const std::int32_t v = contact_[i].vertex;
    const Eigen::Vector3d x = V.row(v).transpose() + displacement_of(v);
    gap(v, x, &contact_[i].normal, &contact_value_[i]);
  }
}

ContactSolver::ActiveSetReport ContactSolver::run_active_set(const std::function<void()>& solve,
                                                             const Eigen::MatrixXd& displacement,
                                                             const Eigen::MatrixXd& traction,
                                                             const std::vector<std::int32_t>& user_index) {
  auto displacement_of = [&displacement](std::int32_t v) -> Eigen::Vector3d { return displacement.row(v).transpose(); };
  warm_start(displacement_of, user_index);
  return active_set(solve, displacement_of, traction, user_index, nullptr);
}

ContactSolver::ActiveSetReport ContactSolver::run_active_set_near(
    const std::function<void()>& solve, const std::function<Eigen::Vector3d(std::int32_t)>& displacement_of,
    const Eigen::MatrixXd& traction, const std::vector<std::int32_t>& user_index) {
  if (obstacle_.kind != Obstacle::Kind::sphere) throw Error("run_active_set_near: the obstacle is not a sphere");
  warm_start(displacement_of, user_index);
  gather_candidates();
  return active_set(solve, displacement_of, traction, user_index, &candidates_);
}

void ContactSolver::gather_candidates() {
  const MatrixX3d& V = model_->mesh().V;
  const Eigen::Vector3d& c = obstacle_.center;
  const double R = obstacle_.radius, tol = options_.tolerance * model_size_;
  auto visit = [&](double r, auto&& f) {
    std::array<std::int64_t, 3> lo{}, hi{};
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((c[a] - r - grid_lo_[a]) / cell_)), 0,
                                       grid_dims_[a] - 1);
      hi[a] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((c[a] + r - grid_lo_[a]) / cell_)), 0,
                                       grid_dims_[a] - 1);
      if (c[a] + r < grid_lo_[a] || c[a] - r > grid_lo_[a] + cell_ * static_cast<double>(grid_dims_[a])) return;
    }
    for (std::int64_t z = lo[2]; z <= hi[2]; ++z)
      for (std::int64_t y = lo[1]; y <= hi[1]; ++y)
        for (std::int64_t x = lo[0]; x <= hi[0]; ++x) {
          const std::int64_t cell = (z * grid_dims_[1] + y) * grid_dims_[0] + x;
          for (std::int64_t k = cell_start_[cell]; k < cell_start_[cell + 1]; ++k) {
            const std::int32_t v = cell_vertices_[k];
            const double d = (V.row(v).transpose() - c).norm();
            if (d < r) f(v, d);
          }
        }
  };
  double depth = 0;  // the deepest rest penetration
  visit(R, [&](std::int32_t, double d) { depth = std::max(depth, R - d); });
  candidates_.clear();
  visit(R + 2 * depth + tol, [&](std::int32_t v, double) { candidates_.push_back(v); });
}

double ContactSolver::max_penetration_near(const std::function<Eigen::Vector3d(std::int32_t)>& displacement_of) const {
  double worst = 0;
  const MatrixX3d& V = model_->mesh().V;
  for (std::int32_t v : candidates_) {
    if (model_->is_fixed(v)) continue;
    const Eigen::Vector3d x = V.row(v).transpose() + displacement_of(v);
    worst = std::max(worst, -gap(v, x, nullptr, nullptr));
  }
  return worst;
}

template <class Displacement>
ContactSolver::ActiveSetReport ContactSolver::active_set(const std::function<void()>& solve,
                                                         const Displacement& displacement_of,
                                                         const Eigen::MatrixXd& traction,
                                                         const std::vector<std::int32_t>& user_index,
                                                         const std::vector<std::int32_t>* candidates) {
  const std::int64_t n = model_->num_vertices();
  const double tol = options_.tolerance * model_size_;
  const MatrixX3d& V = model_->mesh().V;
  std::vector<char>& in_contact = in_contact_;
  ActiveSetReport report;
  int iteration = 0;
  const int max_iterations = std::max(1, options_.max_iterations);
  const std::int64_t count = candidates ? static_cast<std::int64_t>(candidates->size()) : n;
  for (iteration = 1; iteration <= max_iterations; ++iteration) {
    solve();
    for (const Constraint& c : contact_) in_contact[c.vertex] = 1;
    // Tensile contact tractions (n·p < 0: the obstacle would pull) are released.
    double max_pressure = 0;
    for (const Constraint& c : contact_)
      max_pressure = std::max(max_pressure, std::abs(c.normal.dot(traction.row(c.vertex).transpose())));
    std::vector<std::pair<double, std::size_t>>& tensile = tensile_;
    tensile.clear();
    for (std::size_t i = 0; i < contact_.size(); ++i) {
      const double lambda = contact_[i].normal.dot(traction.row(contact_[i].vertex).transpose());
      if (lambda < -1e-9 * max_pressure) tensile.push_back({lambda, i});
    }
    // Penetrating free vertices are constrained onto the obstacle.
    std::vector<std::pair<double, std::int32_t>>& penetrating = penetrating_;
    penetrating.clear();
    for (std::int64_t k = 0; k < count; ++k) {
      const std::int32_t vi = candidates ? (*candidates)[static_cast<std::size_t>(k)] : static_cast<std::int32_t>(k);
      const std::size_t v = static_cast<std::size_t>(vi);
      if (in_contact[v] || model_->is_fixed(vi) || user_index[v] >= 0 || !model_->has_column(vi)) continue;
      const Eigen::Vector3d x = V.row(vi).transpose() + displacement_of(vi);
      const double g = gap(vi, x, nullptr, nullptr);
      if (g < -tol) penetrating.push_back({g, vi});
    }
    // Sphere: the contact normals follow the nodes (frictionless contact pushes along the radius).
    bool normals_moved = false;
    std::vector<std::pair<Eigen::Vector3d, double>>& renormal = renormal_;
    renormal.resize(contact_.size());
    if (obstacle_.kind == Obstacle::Kind::sphere) {
      for (std::size_t i = 0; i < contact_.size(); ++i) {
        const std::int32_t v = contact_[i].vertex;
        const Eigen::Vector3d x = V.row(v).transpose() + displacement_of(v);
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
    if (options_.max_contacts > 0 &&
        static_cast<std::int64_t>(contact_.size() - tensile.size() + penetrating.size()) > options_.max_contacts)
      throw CapacityError(fmt::format("the contact needs {} vertices, more than the {} reserved (max_contact_vertices)",
                                      contact_.size() - tensile.size() + penetrating.size(), options_.max_contacts));
    if (obstacle_.kind == Obstacle::Kind::sphere)
      for (std::size_t i = 0; i < contact_.size(); ++i) {
        contact_[i].normal = renormal[i].first;
        contact_value_[i] = renormal[i].second;
      }
    // Drop the tensile ones in place (order kept), then append the penetrating ones.
    drop_.assign(contact_.size(), 0);
    for (const auto& t : tensile) drop_[t.second] = 1;
    std::size_t kept = 0;
    for (std::size_t i = 0; i < contact_.size(); ++i)
      if (!drop_[i]) {
        contact_[kept] = contact_[i];
        contact_value_[kept] = contact_value_[i];
        ++kept;
      }
    contact_.resize(kept);
    contact_value_.resize(kept);
    for (const auto& [g, v] : penetrating) {
      Constraint c;
      c.vertex = v;
      c.normal_only = true;
      double value = 0;
      const Eigen::Vector3d x = V.row(v).transpose() + displacement_of(v);
      gap(v, x, &c.normal, &value);
      contact_.push_back(c);
      contact_value_.push_back(value);
    }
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
