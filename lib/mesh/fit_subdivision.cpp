#include "gf/mesh/fit_subdivision.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Count_stop_predicate.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/LindstromTurk_cost.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/LindstromTurk_placement.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>
#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/mesh/loop_subdivide.h"

namespace gf {
namespace {

namespace SMS = CGAL::Surface_mesh_simplification;
using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;

// ---- Tuning constants (why each value is what it is) ------------------------------------------

// Base mesh: a collapse may not create a triangle whose smallest angle is below the guard (unless
// the triangle it replaces was already worse). The finest mesh inherits the base triangles' shapes
// (subdivision splits each into four similar ones), so slivers here become slivers there. When a
// guard stops the simplification above the wanted size, the next, weaker one takes over; the last
// (0) only refuses flipped and degenerate triangles. Stronger guards (10 to 20 degrees) were tried
// and cost accuracy (dragon_100k at 155 base vertices: mean scan distance 0.19% -> 0.54% of the
// diagonal) without better fine triangles: the projection, not the base, makes the worst ones.
constexpr double base_min_angle_guards_degrees[] = {5.0, 0.0};
// Projection: the normal line is searched up to this many local base-edge lengths on either side.
// Farther hits belong to another part of the surface (the other side of a thin ear, a neighbouring
// coil of the dragon); the closest point is a safer target then.
constexpr double ray_reach_in_base_edges = 1.0;
// Flip guard: a fitted triangle counts as degenerate when its radius ratio (2 r_in / r_circ) is
// below this and below the same triangle's on the smooth surface (which the guard can always fall
// back to). The radius ratio catches both needles (about 2 x the small angle in radians: 0.02 is a
// 0.6-degree needle) and caps (about 2 x the small angle squared: 0.02 is a 5.7-degree cap), which
// a smallest-angle test would pass.
constexpr double fitted_radius_ratio_floor = 0.02;
// Halving rounds before a still-flipped triangle's vertices are put back on the smooth surface.
constexpr int halving_rounds = 30;

// ---- Small geometry helpers --------------------------------------------------------------------

Eigen::Vector3d row3(const MatrixX3d& V, int i) { return V.row(i).transpose(); }
Eigen::Vector3d to_eigen(const Point& p) { return {p.x(), p.y(), p.z()}; }
Point to_point(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

// Twice the area vector of a triangle (its normal, length 2 * area).
Eigen::Vector3d area_normal(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return (b - a).cross(c - a);
}

// Sine of the smallest angle of a triangle (0 for a degenerate one).
double min_angle_sine(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double twice_area = area_normal(a, b, c).norm();
  const double ab = (b - a).norm(), bc = (c - b).norm(), ca = (a - c).norm();
  if (twice_area == 0 || ab == 0 || bc == 0 || ca == 0) return 0;
  // The smallest angle is opposite the shortest edge, between the two longer ones:
  // sin = 2A / (product of the two edges adjacent to it).
  const double shortest = std::min({ab, bc, ca});
  return twice_area * shortest / (ab * bc * ca);
}

double min_angle_degrees(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  // The smallest angle is at most 60 degrees, so asin is unambiguous.
  return std::asin(std::min(1.0, min_angle_sine(a, b, c))) * 180.0 / std::numbers::pi;
}

// 2 r_in / r_circ = 16 A^2 / ((a + b + c) a b c); 1 for an equilateral triangle, 0 degenerate.
double radius_ratio(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double area = 0.5 * area_normal(a, b, c).norm();
  const double ab = (b - a).norm(), bc = (c - b).norm(), ca = (a - c).norm();
  const double denominator = (ab + bc + ca) * ab * bc * ca;
  return denominator > 0 ? 16.0 * area * area / denominator : 0.0;
}

// (Scalar loops: GCC 12 warns falsely about Eigen's AVX-512 min/max packets.)
double bbox_diagonal(const MatrixX3d& V) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    for (int d = 0; d < 3; ++d) {
      lo[d] = std::min(lo[d], V(i, d));
      hi[d] = std::max(hi[d], V(i, d));
    }
  return (hi - lo).norm();
}

// ---- Step 1: simplification to the base mesh --------------------------------------------------

// Edge-collapse filter: refuses a placement that would turn a triangle of the collapsed edge's
// star over (normal turned by 90 degrees or more), make it degenerate, or make its smallest angle
// drop below `min_angle_sine` when it was not already that bad. CGAL's own geometric check only
// looks at folds between adjacent triangles; this one looks at every triangle that moves.
struct ShapeGuard {
  double floor_sine = 0;  // sine of the smallest angle a new triangle may have

  template <class Profile>
  boost::optional<typename Profile::Point> operator()(const Profile& profile,
                                                      boost::optional<typename Profile::Point> placement) const {
    if (!placement) return placement;
    const auto& vpm = profile.vertex_point_map();
    const auto& triangles = profile.triangles();
    // The first triangles are the (up to two) faces of the collapsed edge: they disappear.
    std::size_t first_kept = 0;
    if (profile.left_face_exists()) ++first_kept;
    if (profile.right_face_exists()) ++first_kept;
    const Eigen::Vector3d moved = to_eigen(*placement);
    for (std::size_t i = first_kept; i < triangles.size(); ++i) {
      // v1 is the triangle's corner at an end of the collapsed edge: it moves to the placement.
      const Eigen::Vector3d p = to_eigen(get(vpm, triangles[i].v0));
      const Eigen::Vector3d q = to_eigen(get(vpm, triangles[i].v1));
      const Eigen::Vector3d r = to_eigen(get(vpm, triangles[i].v2));
      const Eigen::Vector3d before = area_normal(p, q, r), after = area_normal(p, moved, r);
      if (!(before.dot(after) > 0)) return boost::none;
      const double sine_after = min_angle_sine(p, moved, r);
      if (!(sine_after > 0)) return boost::none;
      if (sine_after < floor_sine && sine_after < min_angle_sine(p, q, r)) return boost::none;
    }
    return placement;
  }
};

SurfaceMesh to_surface_mesh(const TriMesh& mesh) {
  SurfaceMesh sm;
  sm.reserve(static_cast<SurfaceMesh::size_type>(mesh.num_vertices()),
             static_cast<SurfaceMesh::size_type>(3 * mesh.num_faces() / 2),
             static_cast<SurfaceMesh::size_type>(mesh.num_faces()));
  std::vector<SurfaceMesh::Vertex_index> vertex(static_cast<std::size_t>(mesh.num_vertices()));
  for (int i = 0; i < mesh.num_vertices(); ++i) vertex[i] = sm.add_vertex(to_point(row3(mesh.V, i)));
  for (int f = 0; f < mesh.num_faces(); ++f)
    if (sm.add_face(vertex[mesh.F(f, 0)], vertex[mesh.F(f, 1)], vertex[mesh.F(f, 2)]) == SurfaceMesh::null_face())
      throw Error(fmt::format("face {} cannot be added to a 2-manifold surface mesh", f + 1));
  return sm;
}

// The live vertices and faces of a (collapsed) surface mesh, in index order, faces wound as stored.
TriMesh to_tri_mesh(const SurfaceMesh& sm) {
  TriMesh mesh;
  std::vector<int> index(sm.num_vertices(), -1);  // num_vertices() counts removed ones too
  mesh.V.resize(static_cast<Eigen::Index>(sm.number_of_vertices()), 3);
  int next = 0;
  for (SurfaceMesh::Vertex_index v : sm.vertices()) {
    index[v] = next;
    mesh.V.row(next++) = to_eigen(sm.point(v)).transpose();
  }
  mesh.F.resize(static_cast<Eigen::Index>(sm.number_of_faces()), 3);
  int f = 0;
  for (SurfaceMesh::Face_index face : sm.faces()) {
    int k = 0;
    for (SurfaceMesh::Vertex_index v : CGAL::vertices_around_face(sm.halfedge(face), sm)) {
      if (k == 3) throw Error("simplification produced a face that is not a triangle");
      mesh.F(f, k++) = index[v];
    }
    ++f;
  }
  return mesh;
}

// Collapses edges until the mesh has `target_vertices` vertices (a closed mesh has
// E = 3 (V - chi) edges, and each collapse removes one vertex and three edges), or until no allowed
// collapse is left.
TriMesh simplify(const TriMesh& scan, std::int64_t target_vertices, int euler_characteristic) {
  SurfaceMesh sm = to_surface_mesh(scan);
  const std::size_t target_edges = static_cast<std::size_t>(3 * (target_vertices - euler_characteristic));
  // Count_stop_predicate stops when the edge count is below its threshold.
  const SMS::Count_stop_predicate<SurfaceMesh> stop(target_edges + 1);
  const SMS::LindstromTurk_cost<SurfaceMesh> cost;
  const SMS::LindstromTurk_placement<SurfaceMesh> placement;
  for (const double guard_degrees : base_min_angle_guards_degrees) {
    if (sm.number_of_edges() <= target_edges) break;
    const ShapeGuard guard{std::sin(guard_degrees * std::numbers::pi / 180.0)};
    SMS::edge_collapse(sm, stop, CGAL::parameters::get_cost(cost).get_placement(placement).filter(guard));
    detail("simplification with a {}-degree shape guard: {} vertices", guard_degrees, sm.number_of_vertices());
  }
  return to_tri_mesh(sm);
}

// ---- Step 3: projection onto the scan -----------------------------------------------------------

class TriangleSurface {
 public:
  explicit TriangleSurface(const TriMesh& mesh) {
    triangles_.reserve(static_cast<std::size_t>(mesh.num_faces()));
    for (int f = 0; f < mesh.num_faces(); ++f)
      triangles_.emplace_back(to_point(row3(mesh.V, mesh.F(f, 0))), to_point(row3(mesh.V, mesh.F(f, 1))),
                              to_point(row3(mesh.V, mesh.F(f, 2))));
    tree_.insert(triangles_.begin(), triangles_.end());
    tree_.build();
    tree_.accelerate_distance_queries();
  }
  double distance(const Eigen::Vector3d& p) const { return std::sqrt(tree_.squared_distance(to_point(p))); }
  Eigen::Vector3d closest_point(const Eigen::Vector3d& p) const { return to_eigen(tree_.closest_point(to_point(p))); }

  // Where the line p + t n, |t| <= reach, first meets the surface: the hit with the smallest |t|
  // (ties: the first triangle). False when it misses.
  bool nearest_hit_on_line(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double reach,
                           Eigen::Vector3d* hit) const {
    const Kernel::Segment_3 segment(to_point(p - reach * n), to_point(p + reach * n));
    hits_.clear();
    tree_.all_intersections(segment, std::back_inserter(hits_));
    double best = std::numeric_limits<double>::infinity();
    std::ptrdiff_t best_face = std::numeric_limits<std::ptrdiff_t>::max();
    auto consider = [&](const Point& q, std::ptrdiff_t face) {
      const double t = std::abs((to_eigen(q) - p).dot(n));
      if (t < best || (t == best && face < best_face)) {
        best = t;
        best_face = face;
        *hit = to_eigen(q);
      }
    };
    for (const auto& h : hits_) {
      const std::ptrdiff_t face = h.second - triangles_.begin();
      if (const Point* q = boost::get<Point>(&h.first)) {
        consider(*q, face);
      } else if (const Kernel::Segment_3* s = boost::get<Kernel::Segment_3>(&h.first)) {
        // The line lies in the triangle's plane: its nearer end is where it enters.
        consider(s->source(), face);
        consider(s->target(), face);
      }
    }
    return best_face != std::numeric_limits<std::ptrdiff_t>::max();
  }

 private:
  using Triangles = std::vector<Kernel::Triangle_3>;
  using Primitive = CGAL::AABB_triangle_primitive<Kernel, Triangles::const_iterator>;
  using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;
  Triangles triangles_;
  Tree tree_;
  mutable std::vector<Tree::Intersection_and_primitive_id<Kernel::Segment_3>::Type> hits_;
};

// Area-weighted vertex normals (unit; zero where the faces cancel).
MatrixX3d vertex_normals(const MatrixX3d& V, const MatrixX3i& F) {
  MatrixX3d N = MatrixX3d::Zero(V.rows(), 3);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::RowVector3d n = area_normal(row3(V, F(f, 0)), row3(V, F(f, 1)), row3(V, F(f, 2))).transpose();
    for (int k = 0; k < 3; ++k) N.row(F(f, k)) += n;
  }
  for (Eigen::Index i = 0; i < N.rows(); ++i) {
    const double length = N.row(i).norm();
    if (length > 0) N.row(i) /= length;
  }
  return N;
}

// Mean length of the edges around each vertex (each edge is seen twice, once per face).
Eigen::VectorXd mean_edge_lengths(const MatrixX3d& V, const MatrixX3i& F) {
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(V.rows()), count = Eigen::VectorXd::Zero(V.rows());
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      const double length = (V.row(a) - V.row(b)).norm();
      sum[a] += length;
      sum[b] += length;
      count[a] += 1;
      count[b] += 1;
    }
  for (Eigen::Index i = 0; i < sum.size(); ++i)
    if (count[i] > 0) sum[i] /= count[i];
  return sum;
}

// Targets on the scan for the smooth surface's vertices: along the normal, else the closest point.
MatrixX3d project_onto(const TriangleSurface& scan, const MatrixX3d& smooth, const MatrixX3i& F, int levels,
                       std::int64_t* closest_point_fallbacks) {
  const MatrixX3d N = vertex_normals(smooth, F);
  const Eigen::VectorXd h = mean_edge_lengths(smooth, F);
  const double base_edges_per_fine_edge = std::ldexp(1.0, levels);  // each level halves the edges
  MatrixX3d target(smooth.rows(), 3);
  *closest_point_fallbacks = 0;
  for (Eigen::Index i = 0; i < smooth.rows(); ++i) {
    const Eigen::Vector3d p = row3(smooth, static_cast<int>(i)), n = row3(N, static_cast<int>(i));
    Eigen::Vector3d hit;
    const double reach = ray_reach_in_base_edges * base_edges_per_fine_edge * h[i];
    if (n.squaredNorm() > 0 && scan.nearest_hit_on_line(p, n, reach, &hit)) {
      target.row(i) = hit.transpose();
    } else {
      target.row(i) = scan.closest_point(p).transpose();
      ++*closest_point_fallbacks;
    }
  }
  return target;
}

// ---- Step 4: the flip guard ----------------------------------------------------------------------

// Faces whose fitted triangle is flipped or degenerate with respect to the smooth one.
class FlipGuard {
 public:
  FlipGuard(const MatrixX3d& smooth, const MatrixX3i& F) : F_(F) {
    smooth_normal_.resize(F.rows(), 3);
    smooth_ratio_.resize(F.rows());
    for (Eigen::Index f = 0; f < F.rows(); ++f) {
      const auto [a, b, c] = corners(smooth, f);
      smooth_normal_.row(f) = area_normal(a, b, c).transpose();
      smooth_ratio_[f] = radius_ratio(a, b, c);
    }
  }
  bool flipped(const MatrixX3d& P, Eigen::Index f) const {
    const auto [a, b, c] = corners(P, f);
    return !(area_normal(a, b, c).dot(row3(smooth_normal_, static_cast<int>(f))) > 0);
  }
  bool bad(const MatrixX3d& P, Eigen::Index f) const {
    if (flipped(P, f)) return true;
    const auto [a, b, c] = corners(P, f);
    const double ratio = radius_ratio(a, b, c);
    return ratio < fitted_radius_ratio_floor && ratio < smooth_ratio_[f];
  }
  // The smooth surface itself must be a valid reference: no degenerate triangle.
  bool smooth_is_valid(Eigen::Index f) const { return smooth_ratio_[f] > 0; }

 private:
  std::array<Eigen::Vector3d, 3> corners(const MatrixX3d& P, Eigen::Index f) const {
    return {row3(P, F_(f, 0)), row3(P, F_(f, 1)), row3(P, F_(f, 2))};
  }
  const MatrixX3i& F_;
  MatrixX3d smooth_normal_;
  Eigen::VectorXd smooth_ratio_;
};

// Faces that cross a face they are not adjacent to (CGAL, exact predicates), sorted. A boundary
// element mesh must not touch itself, and projecting onto a scan that folds close to itself (or
// that self-intersects: dragon_100k does) can make it.
std::vector<Eigen::Index> self_intersecting_faces(const MatrixX3d& P, const MatrixX3i& F) {
  using ExactKernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Mesh = CGAL::Surface_mesh<ExactKernel::Point_3>;
  Mesh mesh;
  std::vector<Mesh::Vertex_index> vertex(static_cast<std::size_t>(P.rows()));
  for (Eigen::Index i = 0; i < P.rows(); ++i) vertex[i] = mesh.add_vertex({P(i, 0), P(i, 1), P(i, 2)});
  for (Eigen::Index f = 0; f < F.rows(); ++f) mesh.add_face(vertex[F(f, 0)], vertex[F(f, 1)], vertex[F(f, 2)]);
  std::vector<std::pair<Mesh::Face_index, Mesh::Face_index>> pairs;
  CGAL::Polygon_mesh_processing::self_intersections(mesh, std::back_inserter(pairs));
  std::vector<Eigen::Index> faces;  // face indices are insertion order
  for (const auto& [a, b] : pairs) {
    faces.push_back(static_cast<Eigen::Index>(a.idx()));
    faces.push_back(static_cast<Eigen::Index>(b.idx()));
  }
  std::sort(faces.begin(), faces.end());
  faces.erase(std::unique(faces.begin(), faces.end()), faces.end());
  return faces;
}

// Positions smooth + alpha (target - smooth) with per-vertex alpha in [0, 1], alpha halved for the
// vertices of bad faces until no face is bad: flipped or degenerate (FlipGuard), or, when
// `avoid_self_intersections`, crossing another face (checked once the local test passes, since it
// costs more). Returns the number of vertices with alpha < 1.
std::int64_t hold_back(const MatrixX3d& smooth, const MatrixX3d& target, const MatrixX3i& F, const FlipGuard& guard,
                       bool avoid_self_intersections, MatrixX3d* fitted) {
  Eigen::VectorXd alpha = Eigen::VectorXd::Ones(smooth.rows());
  *fitted = target;
  std::vector<Eigen::Index> bad_faces;
  // After `halving_rounds` rounds, a bad face's vertices go back onto the smooth surface, where
  // the face is good by construction (the caller checked that the smooth surface does not
  // self-intersect); each such round zeroes at least one vertex, so this ends.
  for (int round = 0;; ++round) {
    bad_faces.clear();
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      if (guard.bad(*fitted, f)) bad_faces.push_back(f);
    if (bad_faces.empty() && avoid_self_intersections) bad_faces = self_intersecting_faces(*fitted, F);
    if (bad_faces.empty()) break;
    if (round > halving_rounds + smooth.rows()) throw Error("fit: the flip guard did not converge");
    for (Eigen::Index f : bad_faces)
      for (int k = 0; k < 3; ++k) {
        double& a = alpha[F(f, k)];
        a = round < halving_rounds ? 0.5 * a : 0.0;
      }
    for (Eigen::Index f : bad_faces)
      for (int k = 0; k < 3; ++k) {
        const int v = F(f, k);
        fitted->row(v) = smooth.row(v) + alpha[v] * (target.row(v) - smooth.row(v));
      }
  }
  return (alpha.array() < 1.0).count();
}

// ---- Step 5: the report ---------------------------------------------------------------------------

void measure(const TriMesh& scan, const TriangleSurface& scan_surface, const TriMesh& fitted, FitReport* r) {
  r->bbox_diagonal = bbox_diagonal(scan.V);
  double max_d = 0, sum_d = 0;
  for (int i = 0; i < fitted.num_vertices(); ++i) {
    const double d = scan_surface.distance(row3(fitted.V, i));
    max_d = std::max(max_d, d);
    sum_d += d;
  }
  r->max_vertex_distance = max_d / r->bbox_diagonal;
  r->mean_vertex_distance = sum_d / fitted.num_vertices() / r->bbox_diagonal;
  const TriangleSurface fitted_surface(fitted);
  max_d = sum_d = 0;
  for (int i = 0; i < scan.num_vertices(); ++i) {
    const double d = fitted_surface.distance(row3(scan.V, i));
    max_d = std::max(max_d, d);
    sum_d += d;
  }
  r->max_scan_distance = max_d / r->bbox_diagonal;
  r->mean_scan_distance = sum_d / scan.num_vertices() / r->bbox_diagonal;
  r->min_angle_degrees = 180;
  r->worst_radius_ratio = 1;
  for (int f = 0; f < fitted.num_faces(); ++f) {
    const Eigen::Vector3d a = row3(fitted.V, fitted.F(f, 0)), b = row3(fitted.V, fitted.F(f, 1)),
                          c = row3(fitted.V, fitted.F(f, 2));
    r->min_angle_degrees = std::min(r->min_angle_degrees, min_angle_degrees(a, b, c));
    r->worst_radius_ratio = std::min(r->worst_radius_ratio, radius_ratio(a, b, c));
  }
}

std::int64_t fewest_vertices(const MeshTopology& topology) {
  std::int64_t n = 0;
  for (int g : topology.genus) n += fewest_closed_mesh_vertices(g);
  return n;
}

std::string genus_words(const MeshTopology& t) {
  if (t.components == 1) return fmt::format("genus {}", t.genus.front());
  return fmt::format("{} components of total genus {}", t.components, t.total_genus());
}

}  // namespace

std::int64_t fewest_closed_mesh_vertices(int genus) {
  if (genus < 0) throw Error(fmt::format("genus {} is negative", genus));
  if (genus == 2) return 10;  // the one exception to Heawood's bound (Jungerman & Ringel 1980)
  return static_cast<std::int64_t>(std::ceil((7.0 + std::sqrt(1.0 + 48.0 * genus)) / 2.0 - 1e-9));
}

FitResult fit_subdivision_mesh(const TriMesh& scan, const std::string& name, const FitOptions& options) {
  if (options.levels < 0 || options.levels > 10)
    throw UsageError(fmt::format("--levels: {} is outside 0..10", options.levels));
  const MeshTopology scan_topology = check_closed_manifold(scan, name);
  const std::int64_t fewest = fewest_vertices(scan_topology);
  if (options.base_vertices < fewest)
    throw UsageError(fmt::format("{}: --base-vertices {} is too few: a closed triangle mesh of {} needs at least {}",
                                 name, options.base_vertices, genus_words(scan_topology), fewest));
  if (options.base_vertices > scan.num_vertices())
    throw UsageError(
        fmt::format("{}: --base-vertices {} is more than the scan's {} vertices (fitting simplifies the "
                    "scan, it does not refine it)",
                    name, options.base_vertices, scan.num_vertices()));

  // 1. Base mesh.
  const TriMesh base = simplify(scan, options.base_vertices, scan_topology.euler_characteristic);
  const MeshTopology base_topology = check_closed_manifold(base, fmt::format("{} (simplified base mesh)", name));
  if (base_topology.components != scan_topology.components ||
      base_topology.total_genus() != scan_topology.total_genus())
    throw Error(fmt::format("{}: the simplified base mesh has {}, the scan {}", name, genus_words(base_topology),
                            genus_words(scan_topology)));
  if (base.num_vertices() != options.base_vertices)
    notice(
        "{}: simplification stopped at {} base vertices ({} asked): no further collapse keeps the topology and "
        "the triangles valid",
        name, base.num_vertices(), options.base_vertices);

  // 2. Smooth subdivision surface.
  FitResult result;
  result.mesh = loop_subdivide(base, options.levels, options.weights);
  const MatrixX3d smooth = result.mesh.V;
  const MatrixX3i& F = result.mesh.faces.back();
  const FlipGuard guard(smooth, F);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    if (!guard.smooth_is_valid(f))
      throw Error(
          fmt::format("{}: the subdivided base mesh has a degenerate triangle (face {}); try another "
                      "--base-vertices",
                      name, f + 1));

  // 3. Projection, 4. flip guard.
  const TriangleSurface scan_surface(scan);
  std::int64_t fallbacks = 0;
  const MatrixX3d target = project_onto(scan_surface, smooth, F, options.levels, &fallbacks);
  FitReport& report = result.report;
  // Self-intersections can only be avoided when the smooth surface itself has none (the fallback).
  const bool smooth_self_intersects = !self_intersecting_faces(smooth, F).empty();
  if (smooth_self_intersects)
    notice(
        "{}: the subdivided base mesh intersects itself; the fit keeps triangles from flipping but cannot keep "
        "the surface from crossing itself (try another --base-vertices)",
        name);
  report.vertices_held_back = hold_back(smooth, target, F, guard, !smooth_self_intersects, &result.mesh.V);
  for (Eigen::Index f = 0; f < F.rows(); ++f) report.flipped_triangles += guard.flipped(result.mesh.V, f);
  if (report.flipped_triangles != 0)
    throw Error(fmt::format("{}: {} fitted triangles are flipped", name, report.flipped_triangles));
  detail("{}: {} of {} vertices projected to the closest scan point (the normal line missed)", name, fallbacks,
         smooth.rows());

  // The fitted mesh must be what the rest of gf expects.
  const TriMesh fitted = result.mesh.finest_mesh();
  result.topology = check_closed_manifold(fitted, fmt::format("{} (fitted)", name));
  if (result.topology.total_genus() != scan_topology.total_genus())
    throw Error(fmt::format("{}: the fitted mesh has {}, the scan {}", name, genus_words(result.topology),
                            genus_words(scan_topology)));
  if (!(signed_volume(fitted) > 0))
    throw Error(fmt::format("{}: the fitted mesh encloses a non-positive volume", name));

  // 5. Report.
  report.scan_name = name;
  report.scan_vertices = scan.num_vertices();
  report.scan_faces = scan.num_faces();
  report.base_vertices = base.num_vertices();
  report.base_faces = base.num_faces();
  measure(scan, scan_surface, fitted, &report);
  return result;
}

}  // namespace gf
