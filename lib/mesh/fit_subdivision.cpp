#include "gf/mesh/fit_subdivision.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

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
// Relaxation (step 4a): rounds of local umbrella smoothing on the scan, each over the bad faces'
// vertices grown by a few rings (a fold is resolved by spreading it over its neighbourhood; the ring
// count grows when a round did not resolve it), with a few Jacobi sweeps per round. On the shared
// scans (scripts/fit_scans.py, docs/fit.md) it resolves every fold of most fits, not all of those
// whose thin parts 150 base vertices do not resolve (dragon_20k's claws, cow.obj), where
// hold_back remains.
constexpr int relax_rounds = 40;
constexpr int relax_sweeps = 3;
constexpr int relax_rings_first = 1;
constexpr int relax_rounds_per_ring = 4;
constexpr int relax_rings_most = 6;
// Control-point fit (step 2b): rounds of projection and least squares, the weight of the
// smoothness term per fine vertex (0.1 and 4 rounds were tried: homer's scan-to-fit max 1.27%,
// more folds left; 0.01 and 10 rounds resolve the bunny's folds), and the most work spent
// building the subdivision matrix (n_0 / 3 subdivisions of n_L vertices each): above it, the
// control points stay the simplified base's (a notice says so).
constexpr int control_fit_rounds = 10;
constexpr double control_fit_smoothing = 0.01;
constexpr double control_fit_work_limit = 3e8;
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

  // The scan point for a position q whose surface side is given by the unit normal n (of the
  // smooth surface): the closest point when its triangle faces the same way as n; otherwise (q
  // lies nearer the other side of a thin part) the nearest hit along q + t n, |t| <= reach, on a
  // triangle facing that way; the closest point when there is none. ray_first: the facing hit
  // first, the closest point when there is none.
  Eigen::Vector3d project_on_side(const Eigen::Vector3d& q, const Eigen::Vector3d& n, double reach,
                                  bool ray_first = false) const {
    const auto [closest, id] = tree_.closest_point_and_primitive(to_point(q));
    if (!ray_first && facing(id - triangles_.begin(), n)) return to_eigen(closest);
    const Kernel::Segment_3 segment(to_point(q - reach * n), to_point(q + reach * n));
    hits_.clear();
    tree_.all_intersections(segment, std::back_inserter(hits_));
    double best = std::numeric_limits<double>::infinity();
    std::ptrdiff_t best_face = std::numeric_limits<std::ptrdiff_t>::max();
    Eigen::Vector3d result = to_eigen(closest);
    for (const auto& h : hits_) {
      const std::ptrdiff_t face = h.second - triangles_.begin();
      const Point* p = boost::get<Point>(&h.first);
      if (p == nullptr || !facing(face, n)) continue;
      const double t = std::abs((to_eigen(*p) - q).dot(n));
      if (t < best || (t == best && face < best_face)) {
        best = t;
        best_face = face;
        result = to_eigen(*p);
      }
    }
    if (ray_first && best_face == std::numeric_limits<std::ptrdiff_t>::max()) return to_eigen(closest);
    return result;
  }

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
  bool facing(std::ptrdiff_t face, const Eigen::Vector3d& n) const {
    const Kernel::Triangle_3& t = triangles_[static_cast<std::size_t>(face)];
    const Eigen::Vector3d m = area_normal(to_eigen(t[0]), to_eigen(t[1]), to_eigen(t[2]));
    return m.dot(n) > 0;
  }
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

// How a smooth vertex finds its target on the scan (n: its unit normal, reach: the ray's half
// length):
//   any_hit: the nearest hit of the normal line, else the closest point (the control-point fit:
//            it must reach across thin parts to pull the surface out to them);
//   facing_hit: the nearest hit on a triangle facing the way n does, else the closest point;
//   facing_closest: the closest point when its triangle faces the way n does, else facing_hit.
// The final projection tries facing_hit, then facing_closest (fit_subdivision_mesh): the facing
// ones do not put a vertex on the far side of a thin part, where its triangles fold.
enum class Projection { any_hit, facing_hit, facing_closest };

// Targets on the scan for the smooth surface's vertices.
MatrixX3d project_onto(const TriangleSurface& scan, const MatrixX3d& smooth, const MatrixX3i& F, int levels,
                       std::int64_t* closest_point_fallbacks, Projection how = Projection::any_hit) {
  const MatrixX3d N = vertex_normals(smooth, F);
  const Eigen::VectorXd h = mean_edge_lengths(smooth, F);
  const double base_edges_per_fine_edge = std::ldexp(1.0, levels);  // each level halves the edges
  MatrixX3d target(smooth.rows(), 3);
  *closest_point_fallbacks = 0;
  for (Eigen::Index i = 0; i < smooth.rows(); ++i) {
    const Eigen::Vector3d p = row3(smooth, static_cast<int>(i)), n = row3(N, static_cast<int>(i));
    Eigen::Vector3d hit;
    const double reach = ray_reach_in_base_edges * base_edges_per_fine_edge * h[i];
    if (n.squaredNorm() > 0 && how != Projection::any_hit) {
      target.row(i) = scan.project_on_side(p, n, reach, how == Projection::facing_hit).transpose();
    } else if (n.squaredNorm() > 0 && scan.nearest_hit_on_line(p, n, reach, &hit)) {
      target.row(i) = hit.transpose();
    } else {
      target.row(i) = scan.closest_point(p).transpose();
      ++*closest_point_fallbacks;
    }
  }
  return target;
}

// The one-ring neighbours of every vertex, sorted.
std::vector<std::vector<int>> vertex_neighbours(Eigen::Index vertices, const MatrixX3i& F) {
  std::vector<std::vector<int>> ring(static_cast<std::size_t>(vertices));
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      ring[F(f, k)].push_back(F(f, (k + 1) % 3));
      ring[F(f, k)].push_back(F(f, (k + 2) % 3));
    }
  for (auto& r : ring) {
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
  }
  return ring;
}

// ---- Step 2b: control points fitted to the scan ------------------------------------------------

// The finest positions are linear in the base positions: P_L = A P_0. A (sparse, n_L x n_0), column
// by column: three unit columns per subdivision (x, y and z carry one base vertex each).
Eigen::SparseMatrix<double> subdivision_matrix(const TriMesh& base, int levels, LoopWeights weights) {
  std::vector<SubdivisionStep> steps;
  std::vector<MatrixX3i> faces{base.F};
  Eigen::Index n = base.V.rows();
  for (int l = 0; l < levels; ++l) {
    steps.push_back(subdivide_connectivity(faces.back(), n));
    n += static_cast<Eigen::Index>(steps.back().odd.size());
    faces.push_back(steps.back().faces);
  }
  const Eigen::Index n0 = base.V.rows();
  std::vector<Eigen::Triplet<double>> entries;
  for (Eigen::Index j = 0; j < n0; j += 3) {
    MatrixX3d P = MatrixX3d::Zero(n0, 3);
    for (int d = 0; d < 3 && j + d < n0; ++d) P(j + d, d) = 1;
    for (int l = 0; l < levels; ++l) P = loop_positions(P, faces[static_cast<std::size_t>(l)], steps[l], weights);
    for (Eigen::Index i = 0; i < P.rows(); ++i)
      for (int d = 0; d < 3 && j + d < n0; ++d)
        if (P(i, d) != 0) entries.emplace_back(i, j + d, P(i, d));
  }
  Eigen::SparseMatrix<double> A(n, n0);
  A.setFromTriplets(entries.begin(), entries.end());
  return A;
}

// Loop subdivision smooths and shrinks: the subdivided simplified base lies inside the scan where
// it curves, by far the most on thin parts (ears, fingers, legs), whose projection then folds.
// The control points are moved so that the subdivided surface follows the scan (as Hoppe et al.
// 1994 fit subdivision surfaces): a few rounds of: project the finest vertices onto the scan
// (project_onto), then the least-squares control points for those targets,
//   min |A C - T|^2 + lambda |D (C - C_0)|^2,
// with D the base mesh's umbrella operator (the change of the control mesh is kept smooth; it also
// makes the problem well posed) and lambda = control_fit_smoothing 4^L (A has about 4^L rows per
// column). Returns the fitted control points.
MatrixX3d fit_control_points(const TriMesh& base, const Eigen::SparseMatrix<double>& A, const TriangleSurface& scan,
                             const MatrixX3i& F, int levels) {
  const Eigen::Index n0 = base.V.rows();
  std::vector<Eigen::Triplet<double>> entries;
  const std::vector<std::vector<int>> ring = vertex_neighbours(n0, base.F);
  for (Eigen::Index i = 0; i < n0; ++i) {
    entries.emplace_back(i, i, 1.0);
    for (int j : ring[static_cast<std::size_t>(i)])
      entries.emplace_back(i, j, -1.0 / static_cast<double>(ring[static_cast<std::size_t>(i)].size()));
  }
  Eigen::SparseMatrix<double> D(n0, n0);
  D.setFromTriplets(entries.begin(), entries.end());
  const double lambda = control_fit_smoothing * std::ldexp(1.0, 2 * levels);
  const Eigen::SparseMatrix<double> At = A.transpose();
  const Eigen::SparseMatrix<double> DtD = Eigen::SparseMatrix<double>(D.transpose()) * D;
  const Eigen::SparseMatrix<double> M = Eigen::SparseMatrix<double>(At * A) + lambda * DtD;
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(M);
  if (solver.info() != Eigen::Success) throw Error("fit: the control-point least-squares system is singular");
  const MatrixX3d prior = lambda * (DtD * base.V);
  MatrixX3d C = base.V;
  for (int round = 0; round < control_fit_rounds; ++round) {
    std::int64_t fallbacks = 0;
    const MatrixX3d target = project_onto(scan, A * C, F, levels, &fallbacks);
    C = solver.solve(At * target + prior);
  }
  return C;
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

// The faces the fit may not keep: bad ones (FlipGuard), and, when `avoid_self_intersections`, once
// there is none, those crossing another face (the costlier test).
std::vector<Eigen::Index> faces_to_resolve(const MatrixX3d& P, const MatrixX3i& F, const FlipGuard& guard,
                                           bool avoid_self_intersections) {
  std::vector<Eigen::Index> bad;
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    if (guard.bad(P, f)) bad.push_back(f);
  if (bad.empty() && avoid_self_intersections) bad = self_intersecting_faces(P, F);
  return bad;
}

// Step 4a: where projected triangles are bad, relaxes the parameterisation locally and keeps the
// vertices on the scan. Each round takes the bad faces' vertices and their neighbourhood
// (relax_rings_first rings, one more every relax_rounds_per_ring rounds, at most relax_rings_most),
// and moves each vertex, relax_sweeps times, to the scan point of the mean of its neighbours
// (project_on_side: on the side of the smooth surface's normal there): an umbrella (Laplacian)
// smoothing of the map from the smooth surface to the scan, which unfolds it and evens the
// triangles out, while the vertices stay on the scan. Jacobi sweeps (new positions from the old
// ones), so the result does not depend on the order of visits. Returns the vertices so moved;
// `*fitted` enters with the projected positions and leaves with the relaxed ones (some faces may
// still be bad after relax_rounds: hold_back resolves those).
std::int64_t relax(const TriangleSurface& scan, const MatrixX3d& smooth, const MatrixX3i& F, const FlipGuard& guard,
                   bool avoid_self_intersections, int levels, MatrixX3d* fitted) {
  const Eigen::Index n = smooth.rows();
  const std::vector<std::vector<int>> ring = vertex_neighbours(n, F);
  const MatrixX3d N = vertex_normals(smooth, F);
  const Eigen::VectorXd h = mean_edge_lengths(smooth, F);
  const double reach_per_edge = ray_reach_in_base_edges * std::ldexp(1.0, levels);
  std::vector<char> relaxed(static_cast<std::size_t>(n), 0), in_region(static_cast<std::size_t>(n), 0);
  std::vector<int> region, frontier;
  std::vector<Eigen::Vector3d> next;
  for (int round = 0; round < relax_rounds; ++round) {
    const std::vector<Eigen::Index> bad = faces_to_resolve(*fitted, F, guard, avoid_self_intersections);
    detail("fit: relaxation round {}: {} faces to resolve", round, bad.size());
    if (bad.empty()) break;
    std::fill(in_region.begin(), in_region.end(), 0);
    region.clear();
    for (Eigen::Index f : bad)
      for (int k = 0; k < 3; ++k)
        if (!in_region[F(f, k)]) {
          in_region[F(f, k)] = 1;
          region.push_back(F(f, k));
        }
    const int rings = std::min(relax_rings_most, relax_rings_first + round / relax_rounds_per_ring);
    for (int r = 0; r < rings; ++r) {
      frontier.clear();
      for (int v : region)
        for (int u : ring[v])
          if (!in_region[u]) {
            in_region[u] = 1;
            frontier.push_back(u);
          }
      region.insert(region.end(), frontier.begin(), frontier.end());
    }
    std::sort(region.begin(), region.end());
    next.resize(region.size());
    for (int sweep = 0; sweep < relax_sweeps; ++sweep) {
      for (std::size_t i = 0; i < region.size(); ++i) {
        const int v = region[i];
        Eigen::Vector3d centre = Eigen::Vector3d::Zero();
        for (int u : ring[v]) centre += row3(*fitted, u);
        centre /= static_cast<double>(ring[v].size());
        next[i] = scan.project_on_side(centre, row3(N, v), reach_per_edge * h[v]);
      }
      for (std::size_t i = 0; i < region.size(); ++i) {
        fitted->row(region[i]) = next[i].transpose();
        relaxed[static_cast<std::size_t>(region[i])] = 1;
      }
    }
  }
  return std::count(relaxed.begin(), relaxed.end(), 1);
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

  // 2. Smooth subdivision surface, its control points fitted to the scan.
  const TriangleSurface scan_surface(scan);
  FitResult result;
  result.mesh = loop_subdivide(base, options.levels, options.weights);
  if (static_cast<double>(base.num_vertices()) * static_cast<double>(result.mesh.V.rows()) / 3 >
      control_fit_work_limit) {
    notice(
        "{}: {} base vertices at L = {}: the control points are not fitted to the scan (too costly); the fit "
        "follows thin parts less closely",
        name, base.num_vertices(), options.levels);
  } else {
    const Eigen::SparseMatrix<double> A = subdivision_matrix(base, options.levels, options.weights);
    TriMesh control = base;
    control.V = fit_control_points(base, A, scan_surface, result.mesh.faces.back(), options.levels);
    MultiresMesh fitted_control = loop_subdivide(control, options.levels, options.weights);
    // Kept unless it makes the smooth surface cross itself where the simplified base's does not
    // (thin parts close to each other can be pulled through one another).
    const MatrixX3i& fine = fitted_control.faces.back();
    if (!self_intersecting_faces(fitted_control.V, fine).empty() &&
        self_intersecting_faces(result.mesh.V, fine).empty())
      notice(
          "{}: fitting the control points to the scan would make the surface cross itself; they stay the "
          "simplified base's",
          name);
    else
      result.mesh = std::move(fitted_control);
  }
  const MatrixX3d smooth = result.mesh.V;
  const MatrixX3i& F = result.mesh.faces.back();
  const FlipGuard guard(smooth, F);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    if (!guard.smooth_is_valid(f))
      throw Error(
          fmt::format("{}: the subdivided base mesh has a degenerate triangle (face {}); try another "
                      "--base-vertices",
                      name, f + 1));

  // 3. Projection, 4. relaxation, 5. flip guard: facing_hit first; if it leaves a vertex held
  // back, facing_closest too, and the one with fewer held back is kept (ties: the first).
  FitReport& report = result.report;
  // Self-intersections can only be avoided when the smooth surface itself has none (the fallback).
  const bool smooth_self_intersects = !self_intersecting_faces(smooth, F).empty();
  if (smooth_self_intersects)
    notice(
        "{}: the subdivided base mesh intersects itself; the fit keeps triangles from flipping but cannot keep "
        "the surface from crossing itself (try another --base-vertices)",
        name);
  for (const Projection how : {Projection::facing_hit, Projection::facing_closest}) {
    std::int64_t fallbacks = 0;
    MatrixX3d relaxed = project_onto(scan_surface, smooth, F, options.levels, &fallbacks, how);
    const std::int64_t moved = relax(scan_surface, smooth, F, guard, !smooth_self_intersects, options.levels, &relaxed);
    MatrixX3d fitted;
    const std::int64_t held = hold_back(smooth, relaxed, F, guard, !smooth_self_intersects, &fitted);
    detail("{}: projection {}: {} vertices relaxed, {} held back", name, how == Projection::facing_hit ? 1 : 2, moved,
           held);
    if (how == Projection::facing_hit || held < report.vertices_held_back) {
      report.vertices_relaxed = moved;
      report.vertices_held_back = held;
      result.mesh.V = std::move(fitted);
    }
    if (report.vertices_held_back == 0) break;
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) report.flipped_triangles += guard.flipped(result.mesh.V, f);
  if (report.flipped_triangles != 0)
    throw Error(fmt::format("{}: {} fitted triangles are flipped", name, report.flipped_triangles));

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
