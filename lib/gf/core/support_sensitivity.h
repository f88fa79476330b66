// How much the Green's functions depend on the discretisation of the support: the change of the
// GFs when the support loses its rim, and the warnings gf-precompute prints about it and about the
// condition number (formats/gf-greens.md "Conditioning of the reference problem").
//
// The rim R is the set of fixed vertices that share an edge with a free vertex. Freeing R (zero
// traction there instead of zero displacement) changes the GFs by a rank-3|R| correction that the
// solved problem already holds (docs/algorithms.md §4): with X the responses to unit displacements
// at the rim vertices (3n x 3|R|) and P_R the support tractions of the loads at R,
//   Ξ' = Ξ − X X_RR⁻¹ P_R,
// X_RR the traction at R per unit displacement at R (the support's stiffness). No new factorisation:
// 3|R| extra solves with the existing one and a 3|R| x 3|R| LU. A support that is one element ring
// wide (all rim) leaves nothing when its rim is freed: the change is infinite.
#pragma once
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gf/core/dense_lu.h"
#include "gf/core/tri_mesh.h"

namespace gf {

// The rim of a support: fixed vertices (fixed[v] != 0) with a free neighbour, ascending. `fixed` has
// one entry per vertex (not checked here).
std::vector<std::int32_t> support_rim(const TriMesh& mesh, const std::vector<std::uint8_t>& fixed);

// The relative change ||ΔΞ_ΛpΛp||_F / ||Ξ_ΛpΛp||_F of the free rows of the loads' responses when the
// rim is freed. `columns` (3n x 3c, vertex-ordered rows, E-scaled) holds, as block columns (3 each):
// at `load_blocks` the responses to loads with zero displacement at every fixed vertex (the free
// vertices' GF columns), at `rim_blocks` (one per `rim` vertex, in order) the responses to a unit
// displacement along x, y, z at that rim vertex. Returns +infinity when the rim is the whole support
// or X_RR is numerically singular (rcond_1 below 1e-13), 0 for an empty rim or no loads. Throws
// gf::Error for mismatched sizes or block indices outside `columns`.
double rim_release_change(const Eigen::MatrixXd& columns, const std::vector<Eigen::Index>& load_blocks,
                          const std::vector<Eigen::Index>& rim_blocks, const std::vector<std::int32_t>& rim,
                          const std::vector<std::uint8_t>& fixed);

// The same figure summed over loads that arrive in batches (gf-precompute's streamed compression
// solves its GF columns a batch at a time): made from the rim responses X (3n x 3|R|, vertex-ordered
// rows, in `rim` order), then add() per batch of loads. One add() of every load gives
// rim_release_change()'s bits; several sum the same terms in another order (round-off apart).
// Throws gf::Error for mismatched sizes, a rim vertex that is not fixed or a block outside `columns`.
class RimReleaseChange {
 public:
  RimReleaseChange(Eigen::MatrixXd rim_responses, std::vector<std::int32_t> rim, std::vector<std::uint8_t> fixed);
  // The loads at block columns `load_blocks` of `columns` (3n x 3c).
  void add(const Eigen::Ref<const Eigen::MatrixXd>& columns, const std::vector<Eigen::Index>& load_blocks);
  double value() const;  // as rim_release_change(): 0, +infinity or the relative change

  // The sums behind value(), so that processes that each added a share of the loads (MPI ranks)
  // combine them: merge() adds another's sums to these. The figure then equals the one process's
  // to round-off (the sums run in another order), and agrees once rounded as the files round it.
  struct Sums {
    double change = 0, base = 0;
    bool any_load = false;
  };
  Sums sums() const { return {change_, base_, any_load_}; }
  void merge(const Sums& other);

 private:
  Eigen::MatrixXd x_;  // X, 3n x 3|R|
  std::vector<std::int32_t> rim_;
  std::vector<std::uint8_t> fixed_;
  DenseLU x_rr_;           // X_RR's LU (unfactored when the rim is empty or the figure is infinite)
  bool infinite_ = false;  // the rim is the whole support, or X_RR is (numerically) singular
  bool any_load_ = false;
  double change_ = 0, base_ = 0;
};

// The figures of the conditioning check and their warning thresholds.
struct SupportConditioning {
  double rcond_1 = 0;  // estimate of 1 / cond_1 of the factored system (E-scaled units)
  // rim_release_change(); NaN when not computed (hierarchical or no free columns)
  double rim_change = std::numeric_limits<double>::quiet_NaN();
  std::int64_t rim_vertices = 0;  // |R|
  // Above this the support without its rim is (almost) no support: the GFs are set by how the
  // support is discretised. Supports with several vertices inside their rim and those with one or
  // none fall on either side of a wide gap that 100 lies in (measured: scripts/conditioning.py,
  // docs/conditioning.md).
  static constexpr double max_rim_change = 100;
  // kappa * eps above this: the GFs keep fewer than 6 significant digits after rounding.
  static constexpr double max_rounding_bound = 1e-6;
};

// The warnings for `c` (empty: none), each naming the figure, its value, the threshold and what to do.
// `name` (the mesh file) starts each message.
std::vector<std::string> support_warnings(const SupportConditioning& c, const std::string& name);

}  // namespace gf
