// The discretisation-error estimate that gf-precompute stores with every model of L >= 1
// (docs/algorithms.md §4 "Error estimate", formats/gf-greens.md "Error estimate").
//
// GF columns answer unit hat tractions, whose support shrinks with h, so the columns of two levels
// are not comparable. Instead the same four smooth, mesh-independent loads are solved on levels
// L, L - 1 and (where it exists) L - 2, by the same method, material and options:
//   load 0, 1, 2  the unit traction e_x, e_y, e_z on every free vertex,
//   load 3        the unit pressure: traction -n, n the unit vertex normal of the finest mesh,
// with zero displacement on the support (E-scaled, so the loads are 1 / E in physical units).
// Two levels l - 1 < l are compared on the vertices of level l - 1 (present at both: K(l-1)):
//   free-free  d = sqrt(Σ_k Σ_{v free in K(l-1)} |u_l - u_{l-1}|² / Σ_k Σ_v |u_l|²),
//   support    the same over the fixed v of K(l-1) with the weak tractions t_v = ∫ p φ_v, φ_v the
//              level-(l-1) hat function of v (on level l: 1 at v, ½ at the midpoints of its edges;
//              nodal-area quadrature on each level's own mesh), Σ_k over the four loads.
// Both are relative RMS figures (dimensionless). Richardson: e_L = d_L / (2^p - 1), with p =
// log2(d_{L-1} / d_L) from three levels where it lies in [0.5, 2], else (levels that do not converge
// monotonically, d_L >= d_{L-1}, or an order outside that range) p = 1; with two levels (L = 1, a level
// L - 2 with fewer than 3 fixed vertices or no free one, one its solver refuses, or one whose
// change d_{L-1} is 1 or more in either figure: too coarse to show an order) p is assumed to be 1
// (the O(h) of the support's edge).
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "formats/greens_file.h"
#include "gf/mesh/multires_mesh.h"
#include "gf/mesh/support.h"
#include "gf/precompute/precompute.h"

namespace gf {

inline constexpr int error_estimate_num_loads = 4;
inline constexpr double error_estimate_min_order = 0.5, error_estimate_max_order = 2.0;
inline constexpr double error_estimate_assumed_order = 1.0;        // the O(h) of the support's edge
inline constexpr double error_estimate_reference_max_order = 4.0;  // check_error_estimates' reference limit

// The four loads on level l as specified values, 3 n_l x 4, vertex order (tractions at the free
// vertices of K(l), zero displacements at the fixed ones). `support` is the finest level's.
Eigen::MatrixXd error_estimate_loads(const MultiresMesh& mesh, const Support& support, int level);

// The weak boundary tractions t_v = ∫ p φ_v (3 n_hat x k, length² times the E-scaled traction)
// against the level-`hat_level` hats of the vertices of K(hat_level), of responses u (3 n_l x k,
// vertex order, k = error_estimate_num_loads: the responses to error_estimate_loads(), whose
// columns give the loads at the free vertices; gf::Error for another shape) of level l >= hat_level: p is the traction
// field of level l (the solved tractions at its fixed vertices, the loads at its free ones, linear on each face),
// integrated exactly against level l's hats (its consistent mass matrix), then restricted level by level with the
// linear refinement relation φ_v = φ'_v + ½ Σ φ'_w (w the midpoints of v's edges).
Eigen::MatrixXd weak_boundary_tractions(const MultiresMesh& mesh, const Support& support, int level, int hat_level,
                                        const Eigen::MatrixXd& u);

// The vertices of K(level) whose level-`level` hat touches the support: fixed, or on a face of
// level `level` with a fixed vertex (1), others 0.
std::vector<std::uint8_t> near_support(const MultiresMesh& mesh, const Support& support, int level);

// Whether level l can be solved for the estimate: K(l) holds at least 3 fixed vertices (two leave
// the rotation about their line free: a singular FEM stiffness, a nearly singular BEM) and one free.
bool error_estimate_level_solvable(const MultiresMesh& mesh, const Support& support, int level);

// The relative RMS changes d (see above) between the responses of level `fine` (3 n_fine x k)
// and of a level coarse < fine (3 n_coarse x k), both in vertex order (u at free rows, p at
// fixed), compared on K(coarse) (the weak tractions against level coarse's hats, restricted level
// by level). The estimate uses coarse = fine - 1; the tests measure true errors against a finer
// level with it. Throws gf::Error for responses of the wrong shape. A zero denominator gives 0.
struct LevelChange {
  double free_free = 0, support = 0;
};
LevelChange level_change(const MultiresMesh& mesh, const Support& support, int fine, int coarse,
                         const Eigen::MatrixXd& u_fine, const Eigen::MatrixXd& u_coarse);

// p = log2(d_coarse / d_fine) where it lies in [0.5, 2]; 1 (assumed) outside it, when d_fine >= d_coarse
// or when d_fine is 0.
double richardson_order(double d_coarse, double d_fine);

// The estimate of level L from d_L (levels L - 1, L) and, when three levels were solved,
// d_{L-1} (levels L - 2, L - 1); coarsest_level is L - 2 whenever d_{L-1} is given.
formats::GreensErrorEstimate richardson_estimate(int level, const LevelChange& d_level,
                                                 const std::optional<LevelChange>& d_previous);

// The responses (3 n_l x 4, vertex order) of level l < L of `mesh` to the four loads: precompute()
// on the mesh cut to its levels 0..l, with `options`' method, material, FEM options and memory
// limit, no GF columns and no body force. Throws as precompute().
Eigen::MatrixXd error_estimate_responses(const formats::MeshFile& mesh, int level, const PrecomputeOptions& options);

// Whether precompute() estimates the error: never with ErrorEstimateMode::off or for
// hierarchical columns; with `automatic` when L >= 1 and level L - 1 is solvable (a notice says
// why not otherwise). Throws gf::UsageError for `required` with L = 0 or hierarchical columns, and
// gf::Error for `required` when level L - 1 is not solvable.
bool error_estimate_wanted(const formats::MeshFile& mesh, const PrecomputeOptions& options, bool hierarchical);

// The estimate of `mesh`'s finest level L from its responses u_L (3 n_L x 4, vertex order) and
// the coarse solves of levels L - 1 and L - 2 (the latter when solvable and its solver accepts
// it; a notice says why not); `seconds` gets the coarse solves' wall time. Throws as
// error_estimate_responses() for level L - 1.
formats::GreensErrorEstimate estimate_discretisation_error(const formats::MeshFile& mesh,
                                                           const Eigen::MatrixXd& u_finest,
                                                           const PrecomputeOptions& options, double& seconds);

// The validation of the estimate on one surface (gf-precompute --check-error-estimate,
// scripts/error_estimate.py): the loads solved on every level 0..L of `mesh`; for every level
// 1 <= l <= L - 2, the estimate of level l from levels l - 2..l (what a model of that level gets,
// here on the finest surface's positions) and its true error against the Richardson limit of
// levels L - 1 and L (u_L + (u_L - u_{L-1}) / (2^p - 1), p observed from levels L - 2..L where it
// lies in [0.5, 4], else 1), in the estimate's figures: on K(l - 1), the free displacements and
// the weak boundary tractions near the support against level l - 1's hats. Levels l whose level
// l - 1 is not solvable are left out (and level l - 2 as for the estimate). Needs L >= 3 and levels
// L - 2..L solvable (gf::Error otherwise). Solves cost those of columns none on each level.
struct ErrorEstimateCheck {
  formats::GreensErrorEstimate estimate;
  double true_free_free = 0, true_support = 0;
};
std::vector<ErrorEstimateCheck> check_error_estimates(const formats::MeshFile& mesh, const PrecomputeOptions& options);
// One JSON object: {"levels": [{"level", "estimate_free_free", "estimate_support", "order",
// "true_free_free", "true_support"}, ...]}.
std::string error_estimate_checks_json(const std::vector<ErrorEstimateCheck>& checks);

}  // namespace gf
