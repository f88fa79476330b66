// Loop subdivision into a multiresolution mesh (docs/algorithms.md §1).
// Input: a closed, oriented 2-manifold triangle mesh (see closed_manifold.h), any genus.
// Output: levels 0..L with coarse-to-fine vertex order, every level's connectivity, and every odd
// vertex's parents and Butterfly stencil.
//
// Odd vertex = 3/8 (a + b) + 1/8 (c + d). Even vertex of valence k =
// (1 - k beta) v + beta * sum(neighbours), with Loop's original beta =
// (5/8 - (3/8 + 1/4 cos(2 pi / k))^2) / k (default; CGAL's Loop_subdivision uses it too) or
// Warren's beta = 3/(8k) (k > 3), 3/16 (k = 3).
#pragma once
#include "gf/core/tri_mesh.h"
#include "gf/mesh/multires_mesh.h"

namespace gf {

MultiresMesh loop_subdivide(const TriMesh& base, int levels, LoopWeights weights = LoopWeights::loop);

// One subdivision step of connectivity only, shared with the fitting code: new faces and the odd
// vertices' stencils; odd vertices are numbered from base.num_vertices() on, in order of the
// first face and edge that reaches them.
struct SubdivisionStep {
  MatrixX3i faces;
  std::vector<OddStencil> odd;
};
SubdivisionStep subdivide_connectivity(const MatrixX3i& F, std::int64_t num_vertices);

// Loop positions of the next level, given this level's positions and the step's stencils.
MatrixX3d loop_positions(const MatrixX3d& V, const MatrixX3i& F, const SubdivisionStep& step, LoopWeights weights);

// Expected counts (docs/algorithms.md §1): F_l = 4^l F_0, V_l = 4^l (V_0 - chi) + chi.
std::int64_t expected_vertices(std::int64_t v0, int euler_characteristic, int level);
std::int64_t expected_faces(std::int64_t f0, int level);

}  // namespace gf
