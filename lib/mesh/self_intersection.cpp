#include "gf/mesh/self_intersection.h"

#include <algorithm>
#include <chrono>
#include <iterator>
#include <limits>
#include <utility>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/core/log.h"

namespace gf {
namespace {

// EPICK: exact predicates (the triangle-triangle tests decide exactly, so touching faces and
// faces a rounding error apart are told apart correctly), double coordinates.
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;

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
  Mesh mesh;
  mesh.reserve(static_cast<Mesh::size_type>(V.rows()), static_cast<Mesh::size_type>(3 * F.rows()),
               static_cast<Mesh::size_type>(F.rows()));
  for (Eigen::Index i = 0; i < V.rows(); ++i) mesh.add_vertex(Kernel::Point_3(V(i, 0), V(i, 1), V(i, 2)));
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= V.rows())
        throw Error(fmt::format("self-intersection check: face {} refers to missing vertex {}", f + index_base,
                                F(f, k) + index_base));
    const Mesh::Face_index added = mesh.add_face(Mesh::Vertex_index(static_cast<Mesh::size_type>(F(f, 0))),
                                                 Mesh::Vertex_index(static_cast<Mesh::size_type>(F(f, 1))),
                                                 Mesh::Vertex_index(static_cast<Mesh::size_type>(F(f, 2))));
    // Surface_mesh numbers faces in insertion order, so a face's index is its row of F.
    if (added == Mesh::null_face())
      throw Error(fmt::format("self-intersection check: face {} makes the mesh non-manifold", f + index_base));
  }

  std::vector<std::pair<Mesh::Face_index, Mesh::Face_index>> found;
  const auto cap =
      static_cast<unsigned int>(std::min<std::int64_t>(max_pairs, std::numeric_limits<unsigned int>::max()));
  CGAL::Polygon_mesh_processing::self_intersections<CGAL::Sequential_tag>(mesh, std::back_inserter(found),
                                                                          CGAL::parameters::maximum_number(cap));

  std::vector<FacePair> pairs;
  pairs.reserve(found.size());
  for (const auto& [a, b] : found) {
    const auto i = static_cast<std::int64_t>(a.idx()), j = static_cast<std::int64_t>(b.idx());
    pairs.push_back({std::min(i, j), std::max(i, j)});
  }
  std::sort(pairs.begin(), pairs.end(), [](const FacePair& x, const FacePair& y) {
    return std::pair(x.first, x.second) < std::pair(y.first, y.second);
  });
  return pairs;
}

SelfIntersectionReport find_self_intersecting_level(const MultiresMesh& mesh, std::int64_t max_pairs) {
  const auto start = std::chrono::steady_clock::now();
  SelfIntersectionReport report;
  report.max_pairs = max_pairs;
  // The base mesh at its control positions first: an input (or simplified base) that crosses
  // itself is reported as such, before its subdivision. Level 0 at the finest positions is the
  // same surface when L = 0 (then checked once).
  const MatrixX3i& F0 = mesh.faces.front();
  report.pairs = self_intersecting_face_pairs(mesh.base_control, F0, max_pairs);
  if (!report.pairs.empty()) {
    report.level = 0;
    report.control_mesh = true;
  }
  for (int l = 0; report.level < 0 && l <= mesh.levels; ++l) {
    const TriMesh m = mesh.level_mesh(l);
    if (l == 0 && m.V.rows() == mesh.base_control.rows() && m.V == mesh.base_control) continue;
    report.pairs = self_intersecting_face_pairs(m.V, m.F, max_pairs);
    if (!report.pairs.empty()) report.level = l;
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

void check_no_self_intersections(const MultiresMesh& mesh, const std::string& name, bool fitted) {
  const SelfIntersectionReport r = find_self_intersecting_level(mesh);
  detail("{}: self-intersection check of the base mesh and levels 0 to {}: {:.3f} s", name, mesh.levels, r.seconds);
  if (r.level < 0) return;

  const MatrixX3d V = r.control_mesh ? mesh.base_control : MatrixX3d(mesh.V.topRows(mesh.level_count[r.level]));
  const MatrixX3i& F = mesh.faces[static_cast<std::size_t>(r.level)];
  const std::string where =
      r.control_mesh ? std::string(fitted ? "the simplified base mesh (level 0)" : "the input mesh (level 0)")
                     : fmt::format("level {} of the {} surface", r.level, fitted ? "fitted" : "subdivided");
  const std::string count =
      fmt::format("{}{} pair{} of faces", r.pairs.size() == static_cast<std::size_t>(r.max_pairs) ? "at least " : "",
                  r.pairs.size(), r.pairs.size() == 1 ? "" : "s");
  const FacePair& p = r.pairs.front();
  const std::string example =
      p.first == p.second ? fmt::format("{} is degenerate", describe_face(V, F, p.first))
                          : fmt::format("{} crosses {}", describe_face(V, F, p.first), describe_face(V, F, p.second));
  const std::string advice =
      fitted ? "use more base vertices (a larger --base-vertices) or fewer --levels"
             : (r.control_mesh ? "repair the input mesh, or fit it (--fit --base-vertices N)"
                               : "use a finer input mesh (more base vertices: --fit --base-vertices N on a dense "
                                 "scan) or fewer --levels");
  throw Error(fmt::format(
      "{}: {} intersects itself in {}, so it bounds no solid and its Green's functions would mean nothing; "
      "e.g. {} (faces and vertices numbered from 1 at that level, in gf's vertex order as --export-mesh writes "
      "it); {}",
      name, where, count, example, advice));
}

}  // namespace gf
