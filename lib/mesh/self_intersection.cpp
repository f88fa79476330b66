#include "gf/mesh/self_intersection.h"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <iterator>
#include <limits>
#include <utility>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>
#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/core/log.h"

namespace gf {
namespace {

// EPICK: exact predicates (the triangle-triangle tests decide exactly, so touching faces and
// faces a rounding error apart are told apart correctly), double coordinates.
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
// One box per face, its row of F as the info; boxes are told apart by address, as in PMP.
using Box =
    CGAL::Box_intersection_d::Box_with_info_d<double, 3, std::int64_t, CGAL::Box_intersection_d::ID_FROM_BOX_ADDRESS>;
struct Enough {};  // thrown by the box callback when the cap is reached

// Whether faces f and g of a 2-manifold intersect other than in what they share: PMP's
// do_faces_intersect (CGAL/Polygon_mesh_processing/self_intersections.h) on face rows instead of
// halfedges. Sharing an edge: they intersect when coplanar and on the same side of it. Sharing a
// vertex: when the edge of either opposite the shared vertex meets the other triangle. Sharing
// nothing: when the triangles meet.
bool faces_intersect(const std::vector<Point>& P, const MatrixX3i& F, std::int64_t f, std::int64_t g) {
  const int fv[3] = {F(f, 0), F(f, 1), F(f, 2)}, gv[3] = {F(g, 0), F(g, 1), F(g, 2)};
  int shared = 0, fi = -1, gj = -1;  // fi, gj: a shared vertex's position in f and g
  int f_shared_mask = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (fv[i] == gv[j]) {
        ++shared;
        fi = i;
        gj = j;
        f_shared_mask |= 1 << i;
      }
  if (shared >= 3) return true;  // the same triangle twice
  if (shared == 2) {
    const int r = (f_shared_mask == 3) ? 2 : (f_shared_mask == 5 ? 1 : 0);  // f's vertex off the edge
    int s = 0;
    while (gv[s] == fv[(r + 1) % 3] || gv[s] == fv[(r + 2) % 3]) ++s;  // g's vertex off the edge
    const Point &p = P[fv[(r + 1) % 3]], &q = P[fv[(r + 2) % 3]], &a = P[fv[r]], &b = P[gv[s]];
    return CGAL::coplanar(p, q, a, b) && CGAL::coplanar_orientation(p, q, a, b) == CGAL::POSITIVE;
  }
  const Kernel::Triangle_3 tf(P[fv[0]], P[fv[1]], P[fv[2]]), tg(P[gv[0]], P[gv[1]], P[gv[2]]);
  if (shared == 1) {
    const Kernel::Segment_3 sf(P[fv[(fi + 1) % 3]], P[fv[(fi + 2) % 3]]), sg(P[gv[(gj + 1) % 3]], P[gv[(gj + 2) % 3]]);
    return CGAL::do_intersect(tf, sg) || CGAL::do_intersect(tg, sf);
  }
  return CGAL::do_intersect(tf, tg);
}

// Face and vertex numbers in messages are 1-based, like OBJ files and make_closed_manifold's.
constexpr std::int64_t index_base = 1;

std::string describe_face(const MatrixX3d& V, const MatrixX3i& F, std::int64_t f) {
  std::string s = fmt::format("face {} (vertices", f + index_base);
  for (int k = 0; k < 3; ++k) s += fmt::format(" {}", F(f, k) + index_base);
  s += " at";
  for (int k = 0; k < 3; ++k) {
    const int v = F(f, k);
    s += fmt::format(" ({:.6g}, {:.6g}, {:.6g})", V(v, 0), V(v, 1), V(v, 2));
  }
  return s + ")";
}

}  // namespace

std::vector<FacePair> self_intersecting_face_pairs(const MatrixX3d& V, const MatrixX3i& F, std::int64_t max_pairs) {
  if (max_pairs < 1) throw Error(fmt::format("self_intersecting_face_pairs: max_pairs {} is below 1", max_pairs));
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= V.rows())
        throw Error(fmt::format("self-intersection check: face {} refers to missing vertex {}", f + index_base,
                                F(f, k) + index_base));
  std::vector<Point> P;
  P.reserve(static_cast<std::size_t>(V.rows()));
  for (Eigen::Index i = 0; i < V.rows(); ++i) P.emplace_back(V(i, 0), V(i, 1), V(i, 2));

  std::vector<FacePair> pairs;
  const auto cap = static_cast<std::size_t>(max_pairs);
  // A degenerate face has no box (as in PMP): it is reported on its own.
  std::vector<Box> boxes;
  boxes.reserve(static_cast<std::size_t>(F.rows()));
  for (Eigen::Index f = 0; f < F.rows() && pairs.size() < cap; ++f) {
    const Point &a = P[F(f, 0)], &b = P[F(f, 1)], &c = P[F(f, 2)];
    if (CGAL::collinear(a, b, c))
      pairs.push_back({f, f});
    else
      boxes.emplace_back(a.bbox() + b.bbox() + c.bbox(), static_cast<std::int64_t>(f));
  }
  if (pairs.size() < cap) {
    std::vector<const Box*> box_ptr;
    box_ptr.reserve(boxes.size());
    for (const Box& b : boxes) box_ptr.push_back(&b);
    const auto callback = [&](const Box* x, const Box* y) {
      if (!faces_intersect(P, F, x->info(), y->info())) return;
      pairs.push_back({std::min(x->info(), y->info()), std::max(x->info(), y->info())});
      if (pairs.size() >= cap) throw Enough{};
    };
    try {
      // The cutoff below which the segment tree scans directly: PMP's value.
      CGAL::box_self_intersection_d<CGAL::Sequential_tag>(box_ptr.begin(), box_ptr.end(), callback,
                                                          std::ptrdiff_t{2000});
    } catch (const Enough&) {
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const FacePair& x, const FacePair& y) {
    return std::pair(x.first, x.second) < std::pair(y.first, y.second);
  });
  return pairs;
}

SelfIntersectionReport find_self_intersecting_level(const MultiresMesh& mesh, std::int64_t max_pairs) {
  const auto start = std::chrono::steady_clock::now();
  const std::clock_t cpu_start = std::clock();
  SelfIntersectionReport report;
  report.max_pairs = max_pairs;
  for (int l = 0; report.level < 0 && l <= mesh.levels; ++l) {
    const TriMesh m = mesh.level_mesh(l);
    report.pairs = self_intersecting_face_pairs(m.V, m.F, max_pairs);
    if (!report.pairs.empty()) report.level = l;
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  report.cpu_seconds = static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
  return report;
}

void check_no_self_intersections(const MultiresMesh& mesh, const std::string& name, bool fitted) {
  const SelfIntersectionReport r = find_self_intersecting_level(mesh);
  detail("{}: self-intersection check of levels 0 to {}: {:.3f} s ({:.3f} s CPU)", name, mesh.levels, r.seconds,
         r.cpu_seconds);
  if (r.level < 0) return;

  const MatrixX3d V = mesh.V.topRows(mesh.level_count[static_cast<std::size_t>(r.level)]);
  const MatrixX3i& F = mesh.faces[static_cast<std::size_t>(r.level)];
  const std::string where = !fitted && mesh.levels == 0
                                ? std::string("the input mesh (level 0)")
                                : fmt::format("level {} of the {} surface", r.level, fitted ? "fitted" : "subdivided");
  const std::string count =
      fmt::format("{}{} pair{} of faces", r.pairs.size() == static_cast<std::size_t>(r.max_pairs) ? "at least " : "",
                  r.pairs.size(), r.pairs.size() == 1 ? "" : "s");
  const FacePair& p = r.pairs.front();
  const std::string example =
      p.first == p.second ? fmt::format("{} is degenerate", describe_face(V, F, p.first))
                          : fmt::format("{} crosses {}", describe_face(V, F, p.first), describe_face(V, F, p.second));
  const std::string advice = fitted ? "use more base vertices (a larger --base-vertices) or fewer --levels"
                                    : (mesh.levels == 0 ? "repair the input mesh, or fit it (--fit --base-vertices N)"
                                                        : "use a finer input mesh (more base vertices: --fit "
                                                          "--base-vertices N on a dense scan) or fewer --levels");
  throw Error(fmt::format(
      "{}: {} intersects itself in {}, so it bounds no solid and its Green's functions would mean nothing; "
      "e.g. {} (faces and vertices numbered from 1 at that level, in gf's vertex order as --export-mesh writes "
      "it); {}",
      name, where, count, example, advice));
}

}  // namespace gf
