// Hierarchical basis functions and hierarchical Green's functions on the free domain
// (docs/algorithms.md §10; paper §6-7, eq. 51-61).
//
// H_l (l = 0..L-1) is the interpolating, unlifted subdivision from values at the level-l free
// vertices K(l) ∩ D to values at K(l+1) ∩ D, D = Λp (the free domain): even vertices copy, odd
// vertices take the Linear or Butterfly prediction of the domain wavelet transform
// (gf/wavelets/surface_wavelets.h, docs/algorithms.md §6 step 1, exactly its domain rule: Linear = mean of the
// parents in D, 0 if none; Butterfly when its whole 8-point stencil is in D, Linear otherwise).
// H_{l->L} = H_{L-1} ... H_l. The hierarchical basis function φ[l,k] = Σ_j (H_{l->L})_jk φ[L,j]
// is the level-l "hat" of vertex k written on the finest mesh: column k of H_{l->L}, a sparse
// n_D x |K(l) ∩ D| matrix of finest-level nodal values (rows: free-domain locals, i.e. the free
// vertices ascending). It interpolates: φ[l,k](x_j) = δ_kj at the level-l free vertices j.
//
// Hierarchical GFs (eq. 57-61): ξ[l,k] = Σ_j (H_{l->L})_jk ξ[L,j], level by level
// Ξ[l] = Ξ[l+1] H_l, on block columns (each scalar weight multiplies a whole 3-column block:
// Ξ[l] = Ξ[l+1] (H_l ⊗ I_3)). Ξ[l] block column k belongs to level-l free vertex k (ascending =
// coarse to fine); rows are whatever the input's rows are (all vertices in domain order in gf
// files). Ξ[l] is also the direct response to the traction fields φ[l,k] e_axis
// (traction_fields(); paper §7.3).
//
// Integrals (for contact forces, docs/algorithms.md §10): ∫φ[l,k] = Σ_j (H_{l->L})_jk a_j with a_j the
// finest nodal areas (length²). Sum over k: both predictions reproduce constants wherever they
// have a parent in D (weights sum to 1), so Σ_k φ[l,k] = c := H_{l->L} 1 is 1 at every free vertex
// unless some free vertex of level > l has no parent in D (an "orphan": its prediction is 0, and
// its descendants inherit fractions). Hence Σ_k ∫φ[l,k] = Σ_{j in D} c_j a_j, which is exactly the
// free area Σ_{j in D} a_j when there are no orphans at levels > l (the usual case: a support
// chosen by a half-space or a cap) and less otherwise (orphans_above() counts them).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "gf/core/greens_functions.h"
#include "gf/mesh/multires_mesh.h"
#include "gf/mesh/support.h"
#include "gf/wavelets/surface_wavelets.h"

namespace gf {

enum class HierarchicalFilter { linear, butterfly };
const char* to_string(HierarchicalFilter f);                               // "linear" | "butterfly"
HierarchicalFilter hierarchical_filter_from_string(const std::string& s);  // throws UsageError

class HierarchicalBasis {
 public:
  // The free domain of `support` (throws gf::Error for a support of the wrong size or with no free
  // vertex). The mesh is only read during construction.
  HierarchicalBasis(const MultiresMesh& mesh, const Support& support, HierarchicalFilter filter);

  HierarchicalFilter filter() const { return filter_; }
  int levels() const { return levels_; }                               // L
  const std::vector<std::int32_t>& domain() const { return domain_; }  // free vertices ascending (local -> vertex)
  std::int64_t size() const { return static_cast<std::int64_t>(domain_.size()); }  // n_D
  std::int64_t count(int l) const;                                                 // |K(l) ∩ D|, l = 0..L
  // K(l) ∩ D ascending: the first count(l) domain vertices (the columns of Ξ[l]).
  std::vector<std::int32_t> level_vertices(int l) const;

  // H_l, count(l+1) x count(l), l = 0..L-1 (scalar weights; act on each axis alike).
  const Eigen::SparseMatrix<double>& refinement(int l) const;
  // H_{l->L}, n_D x count(l): column k = φ[l,k] at the finest free vertices. l = L: the identity.
  Eigen::SparseMatrix<double> basis(int l) const;
  // ∫φ[l,k] for k = 0..count(l)-1 from the finest nodal areas by VERTEX index (n entries).
  Eigen::VectorXd integrals(int l, const Eigen::VectorXd& nodal_area) const;
  // c = H_{l->L} 1 on the free domain (n_D): Σ_k φ[l,k] at the finest free vertices.
  Eigen::VectorXd partition_sum(int l) const;
  // Free vertices of level > l with no parent in D (see above).
  std::int64_t orphans_above(int l) const;

  // Ξ[l] = Ξ[l+1] H_l: `fine` has 3 count(l+1) columns (any number of rows); returns 3 count(l)
  // columns. Throws gf::Error for a column mismatch or a level outside 0..L-1.
  Eigen::MatrixXd coarsen(const Eigen::Ref<const Eigen::MatrixXd>& fine, int l) const;
  // Ξ[to] from Ξ[from] (to <= from): coarsen() from-1 down to `to`.
  Eigen::MatrixXd coarsen(const Eigen::Ref<const Eigen::MatrixXd>& xi, int from, int to) const;

  // The specified-value fields of the level-l hierarchical tractions, 3n x 3 count(l) in VERTEX
  // order (row 3 i + axis; n = mesh vertices): column 3k + b is φ[l,k] e_b at the free vertices and
  // zero displacement at the fixed ones, so compute_greens_functions(..., {specified = this})
  // returns Ξ[l] (rows in vertex order). E-scaled units: unit traction / E.
  Eigen::MatrixXd traction_fields(int l) const;

 private:
  void check_level(int l, int max, const char* what) const;

  HierarchicalFilter filter_;
  int levels_ = 0;
  std::int64_t num_vertices_ = 0;
  std::vector<std::int32_t> domain_;
  std::vector<std::int64_t> count_;
  std::vector<Eigen::SparseMatrix<double>> H_;  // H_[l] = H_l
  std::vector<std::int64_t> orphans_;           // orphans_[l]: orphans new at level l (0 for l = 0)
};

// Direct hierarchical precomputation (gf-precompute --level, paper §7.3): puts the level-l traction
// fields in front of request.specified (any given fields follow) and asks for no nodal columns;
// returns how many columns it put there (3 count(l)). After compute_greens_functions(), take them
// back: gfs.xi = those responses (Ξ[l], rows in vertex order), gfs.column_nodes = level_vertices(l),
// gfs.responses = the rest (or empty).
std::int64_t add_hierarchical_fields(GreensRequest& request, const HierarchicalBasis& H, int level);
void take_hierarchical_columns(GreensFunctions& gfs, const HierarchicalBasis& H, int level, std::int64_t columns);

}  // namespace gf
