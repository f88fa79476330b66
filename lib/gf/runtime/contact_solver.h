// Frictionless contact of an elastic model with a rigid obstacle: the contact constraints a solve
// adds to the user's, and the undeformed surface geometry they are built from.
//
// Sphere (a tool tip) or plane: an active set. Free vertices that penetrate are constrained
// (normal only) onto the obstacle, vertices whose contact traction is tensile are released, and on
// a sphere the contact normals follow the nodes, until nothing changes (bounded by max_iterations;
// past half of them one vertex changes per round). Each round is one solve of the elastic body,
// which the caller supplies (run_active_set). The set is warm-started from the last solve's.
//
// Point probe: one vertex, the proxy ("god object", paper §9.2), fully constrained to the probe
// tip: picked (the nearest usable vertex) where the probe enters the surface, slid over the
// surface (to the 1-ring neighbour closest to the probe in the proxy's tangent plane) to stay
// under the probe, and released when the probe leaves (update_point_probe).
//
// Units: mesh length units throughout (positions, gaps, prescribed normal displacements);
// tractions as the caller's (only their sign along the normal is used). Vertices are mesh indices.
// Errors: set_obstacle throws gf::Error for a non-finite or out-of-range centre, radius or
// normal; run_active_set passes on what the caller's solve throws (the contact set is then the
// one that solve was given). Nothing else throws.
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/greens_operator.h"

namespace gf {

struct Obstacle {
  enum class Kind { none, sphere, plane, point } kind = Kind::none;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();   // sphere centre, a point of the plane, or the probe tip
  double radius = 0;                                  // sphere
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // plane: unit normal pointing out of the obstacle
};

struct ContactOptions {
  int max_iterations = 60;  // active-set rounds per solve (at least 1 is run)
  double tolerance = 1e-9;  // penetration allowed, relative to the model's bounding-box diagonal
  // Real-time use: the most contact vertices at once (0: no limit, storage grows as needed). With
  // a limit all scratch is reserved at construction and a round that would exceed it throws
  // gf::CapacityError (the contact set is then the one that round was given).
  std::int64_t max_contacts = 0;
};

class ContactSolver {
 public:
  // Computes the undeformed surface geometry of `model` (non-null): outward unit vertex normals
  // (area-weighted face normals), 1-rings, the bounding box and a bounding sphere.
  explicit ContactSolver(std::shared_ptr<const GreensOperator> model, ContactOptions options = {});

  // The obstacle of later solves (the plane's normal is normalised). Changing its kind drops the
  // contact set and the proxy. Throws gf::Error as above (the obstacle is then unchanged).
  void set_obstacle(const Obstacle& obstacle);
  const Obstacle& obstacle() const { return obstacle_; }
  void clear();          // no obstacle, no contact, no proxy
  void drop_contacts();  // no contact constraints (the obstacle and the proxy stay)

  // Signed distance of position x of vertex v to the obstacle (sphere or plane; negative:
  // penetrating); the contact normal there and the normal displacement n·(target - X_v) that puts
  // v on the obstacle (the tangent plane at the point under x, for a sphere).
  double gap(std::int32_t v, const Eigen::Vector3d& x, Eigen::Vector3d* normal, double* value) const;

  // The active set against a sphere or plane. `solve` solves the body with the user's constraints
  // and constraints() and leaves its displacements and tractions (n x 3 by vertex) in
  // `displacement` and `traction`; `user_index` (n entries: the vertex's user constraint, -1 for
  // none) tells which vertices contact must leave alone.
  struct ActiveSetReport {
    int iterations = 0;
    bool converged = false;
  };
  ActiveSetReport run_active_set(const std::function<void()>& solve, const Eigen::MatrixXd& displacement,
                                 const Eigen::MatrixXd& traction, const std::vector<std::int32_t>& user_index);
  // The same against a sphere, looking only near it: penetration is checked at the vertices whose
  // rest position lies within R + 2 d + tolerance of the centre (d: the deepest rest penetration
  // into the sphere; found with a uniform grid), and displacements are asked of
  // `displacement_of(v)` (length units) at those vertices and the contact vertices only, so that a
  // solve never needs the whole field. It assumes what a tool pressing a free surface gives: no
  // vertex farther away moves by more than 2 d towards the tool.
  ActiveSetReport run_active_set_near(const std::function<void()>& solve,
                                      const std::function<Eigen::Vector3d(std::int32_t)>& displacement_of,
                                      const Eigen::MatrixXd& traction, const std::vector<std::int32_t>& user_index);
  // The largest penetration among the vertices the last run_active_set_near looked at.
  double max_penetration_near(const std::function<Eigen::Vector3d(std::int32_t)>& displacement_of) const;
  // The largest penetration (length units, >= 0) of the free vertices displaced by `displacement`
  // (n x 3) into a sphere or plane.
  double max_penetration(const Eigen::MatrixXd& displacement) const;
  // Point probe: picks, slides or releases the proxy for the probe at obstacle().center and makes
  // it the one contact constraint (a full one, to probe_displacement()). Usable proxies are free
  // vertices with a GF column that the user does not constrain (`user_index` as above).
  void update_point_probe(const std::vector<std::int32_t>& user_index);

  // The contact constraints (finest level) and their prescribed values: n·u for a normal-only one,
  // probe_displacement() for the probe's full one.
  const std::vector<Constraint>& constraints() const { return contact_; }
  const std::vector<double>& values() const { return contact_value_; }
  const Eigen::Vector3d& probe_displacement() const { return probe_displacement_; }
  std::int32_t proxy_vertex() const { return proxy_vertex_; }  // -1 when the probe is not in contact

  const Eigen::MatrixXd& vertex_normals() const { return normals_; }  // undeformed, unit, outward, n x 3
  const std::vector<std::int32_t>& neighbours(std::int32_t v) const { return neighbours_[static_cast<std::size_t>(v)]; }
  double model_size() const { return model_size_; }  // bounding-box diagonal

 private:
  template <class Displacement>
  void warm_start(const Displacement& displacement_of, const std::vector<std::int32_t>& user_index);
  template <class Displacement>
  ActiveSetReport active_set(const std::function<void()>& solve, const Displacement& displacement_of,
                             const Eigen::MatrixXd& traction, const std::vector<std::int32_t>& user_index,
                             const std::vector<std::int32_t>* candidates);
  void gather_candidates();  // candidates_: the vertices near the sphere (run_active_set_near)

  std::shared_ptr<const GreensOperator> model_;
  ContactOptions options_;
  Obstacle obstacle_;
  // Contact state: normal constraints onto a sphere or plane, or the point probe's one full constraint.
  std::vector<Constraint> contact_;
  std::vector<double> contact_value_;  // n·u prescribed (normal constraints)
  Eigen::Vector3d probe_displacement_ = Eigen::Vector3d::Zero();
  std::int32_t proxy_vertex_ = -1;

  Eigen::MatrixXd normals_;
  std::vector<std::vector<std::int32_t>> neighbours_;
  double model_size_ = 1;
  Eigen::Vector3d centroid_ = Eigen::Vector3d::Zero();  // of the bounding box
  double bounding_radius_ = 0;                          // about centroid_

  // Active-set scratch, kept between solves (reserved up front with options_.max_contacts).
  std::vector<char> in_contact_;  // by vertex, all 0 between rounds
  std::vector<std::pair<double, std::size_t>> tensile_;
  std::vector<std::pair<double, std::int32_t>> penetrating_;
  std::vector<std::pair<Eigen::Vector3d, double>> renormal_;
  std::vector<char> drop_;
  std::vector<std::int32_t> candidates_;
  // Uniform grid of the rest positions (CSR by cell) for run_active_set_near.
  Eigen::Vector3d grid_lo_ = Eigen::Vector3d::Zero();
  double cell_ = 1;
  std::array<std::int64_t, 3> grid_dims_{1, 1, 1};
  std::vector<std::int64_t> cell_start_;
  std::vector<std::int32_t> cell_vertices_;
};

}  // namespace gf
