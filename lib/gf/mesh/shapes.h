// Procedural closed meshes for examples, tests and benchmarks (the project's own models; nothing
// fetched). All are closed, oriented outward, 2-manifold; lengths are in model units.
#pragma once
#include "gf/core/tri_mesh.h"

namespace gf {

// Regular icosahedron inscribed in the sphere of the given radius: 12 vertices, 20 faces.
TriMesh make_icosahedron(double radius = 1.0);
// Icosahedron refined `levels` times by flat 1->4 splits with new vertices projected onto the
// sphere: 10 * 4^levels + 2 vertices (12, 42, 162, 642, 2562, ...), all on the sphere.
TriMesh make_icosphere(int levels, double radius = 1.0);
// Torus of major radius R and minor radius r on a (nu x nv) grid, genus 1.
TriMesh make_torus(double major_radius, double minor_radius, int nu, int nv);
// A genus-2 solid: the boundary of a 3 x 5 x 1 block of unit cubes with two cubes removed
// (voxel faces split into triangles), centred at the origin.
TriMesh make_double_torus();
// Axis-aligned box [-sx/2, sx/2] x [-sy/2, sy/2] x [-sz/2, sz/2], 8 vertices, 12 faces.
TriMesh make_box(double sx, double sy, double sz);
// Flat 1->4 midpoint refinement (no smoothing): keeps the polyhedron, for convergence studies.
TriMesh refine_flat(const TriMesh& mesh);

}  // namespace gf
