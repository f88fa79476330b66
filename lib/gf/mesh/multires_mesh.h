// A multiresolution triangle mesh with subdivision connectivity (docs/algorithms.md §1, §6, §10).
//
// Vertices are numbered coarse to fine: the n_0 base vertices first, then the vertices added at
// level 1, and so on; a vertex keeps its index through all levels, so K(l) = {0 .. n_l - 1}.
// Positions are those of the finest level (the surface the BEM discretises); coarser levels
// reuse them with their own connectivity. Lengths are in the input file's units.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gf/core/tri_mesh.h"

namespace gf {

enum class LoopWeights { loop, warren };
const char* to_string(LoopWeights w);
LoopWeights loop_weights_from_string(const std::string& s);  // "loop" | "warren"; throws UsageError

// Butterfly stencil of an odd vertex m splitting level-l edge (a, b): c, d the vertices opposite
// the edge in its two triangles; e, f the vertices across edges (a, c) and (b, c); g, h across
// (a, d) and (b, d). -1 marks a vertex that does not exist (an open boundary).
struct OddStencil {
  std::int32_t a, b;        // parents (Linear prediction uses these)
  std::int32_t c, d;        // weight 1/8
  std::int32_t e, f, g, h;  // weight -1/16
  bool has_butterfly() const { return c >= 0 && d >= 0 && e >= 0 && f >= 0 && g >= 0 && h >= 0; }
};

struct MultiresMesh {
  int levels = 0;                         // L: the finest level
  MatrixX3d V;                            // n_L x 3 finest positions
  std::vector<MatrixX3i> faces;           // faces[l]: connectivity of level l (4^l F_0 faces)
  std::vector<std::int64_t> level_count;  // level_count[l] = n_l = |K(l)|
  std::vector<OddStencil> odd;            // odd[i - n_0] for every vertex i >= n_0
  MatrixX3d base_control;                 // n_0 x 3 positions of the input (control) mesh
  LoopWeights weights = LoopWeights::loop;

  std::int64_t num_vertices() const { return V.rows(); }
  std::int64_t num_base_vertices() const { return level_count.front(); }
  int level_of(std::int64_t v) const;  // the level at which v first appears
  const OddStencil& stencil(std::int64_t v) const { return odd[static_cast<std::size_t>(v - level_count[0])]; }
  TriMesh level_mesh(int l) const;  // level-l connectivity over its n_l vertices (finest positions)
  TriMesh finest_mesh() const { return level_mesh(levels); }
  // I(l, v) for v in K(l): one third of the area of v's level-l triangles, finest positions (§6).
  Eigen::VectorXd nodal_areas(int l) const;
};

// Nodal areas of a triangle mesh (one third of the triangle areas around each vertex).
Eigen::VectorXd nodal_areas(const MatrixX3d& V, const MatrixX3i& F, std::int64_t num_vertices);

}  // namespace gf
