// Wavelet transforms of block vectors on one surface domain (docs/algorithms.md §6; paper §4.1-4.4).
//
// A domain D is a set of mesh vertices listed coarse to fine (ascending index). A block vector on D
// holds 3 scalars per domain vertex, vertex-major: x[3 j + c] is component c of the j-th domain
// vertex ("local index" j). The transform is a lifting scheme run level by level: forward
// l = L-1 down to 0 (predict the odd vertices of level l+1 from their level-l stencil, then, for
// lifted schemes, update the parents), inverse l = 0 up to L-1. The result of forward() keeps the
// base values at the level-0 domain vertices and detail coefficients at every other vertex, in
// the same slots (in place). Units are those of x; the transform is linear and dimensionless.
//
// Prediction (§6 step 1) uses only stencil vertices in D: Linear = mean of the parents in D (0 if
// none); Butterfly = the 8-point stencil ½ (a+b) + ⅛ (c+d) - 1/16 (e+f+g+h) when all 8 exist and
// lie in D, Linear otherwise. Update (§6 step 2, lifted schemes): x_a += σ_am d_m for each of the k
// parents a of m in D, σ_am = I(l+1, m) / (k I(l, a)).
//
// Which integrals I: LiftingIntegrals::refinable (default) uses the integrals of the transform's
// own scaling functions on D, computed exactly from the finest nodal areas a_i (I(L, i) = a_i,
// I(l, p) = I(l+1, p) + Σ_m c_mp I(l+1, m) over the odd m in D whose prediction uses p with weight
// c_mp). Then every lifted wavelet ψ_m (the inverse transform of a unit detail at m, with at
// least one parent in D) has Σ_{i in D} a_i ψ_m(i) = 0 to round-off: the integral over the surface
// of its finest-level hat-function interpolant. LiftingIntegrals::geometric is §6 read literally
// (I(l, v) = a third of v's level-l triangle areas with finest positions, over the whole mesh);
// it only approximates those integrals (the level-l polyhedron is smaller than the finest one and
// ignores the domain's boundary), so its wavelets' integrals are small but not zero.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gf/mesh/multires_mesh.h"

namespace gf {

enum class WaveletScheme { linear, lifted_linear, butterfly, lifted_butterfly };
const char* to_string(WaveletScheme s);  // "linear" | "lifted-linear" | "butterfly" | "lifted-butterfly"
WaveletScheme wavelet_scheme_from_string(const std::string& s);  // throws UsageError
inline bool is_lifted(WaveletScheme s) {
  return s == WaveletScheme::lifted_linear || s == WaveletScheme::lifted_butterfly;
}
inline bool uses_butterfly(WaveletScheme s) {
  return s == WaveletScheme::butterfly || s == WaveletScheme::lifted_butterfly;
}

enum class LiftingIntegrals { refinable, geometric };
const char* to_string(LiftingIntegrals i);                             // "refinable" | "geometric"
LiftingIntegrals lifting_integrals_from_string(const std::string& s);  // throws UsageError

// A weighted list of local vertex indices (a row of a precomputed stencil).
struct StencilRow {
  const std::int32_t* index = nullptr;
  const double* weight = nullptr;
  int size = 0;
};

class SurfaceWaveletTransform {
 public:
  // `domain`: mesh vertex indices, strictly ascending (= coarse to fine); may be any subset (holes,
  // no base vertex, missing parents...). Throws gf::Error for an unsorted or out-of-range list.
  // The mesh is only read during construction.
  SurfaceWaveletTransform(const MultiresMesh& mesh, std::vector<std::int32_t> domain, WaveletScheme scheme,
                          LiftingIntegrals integrals = LiftingIntegrals::refinable);

  WaveletScheme scheme() const { return scheme_; }
  LiftingIntegrals integrals() const { return integrals_; }
  int levels() const { return levels_; }                                           // L
  std::int64_t size() const { return static_cast<std::int64_t>(domain_.size()); }  // |D|
  std::int64_t rows() const { return 3 * size(); }                                 // scalars in a block vector
  const std::vector<std::int32_t>& domain() const { return domain_; }              // local -> mesh vertex
  std::int32_t local_index(std::int64_t vertex) const;  // mesh vertex -> local, -1 if not in D
  int level(std::int64_t local) const { return level_[static_cast<std::size_t>(local)]; }
  const std::vector<std::int8_t>& vertex_levels() const { return level_; }  // per local vertex
  // Cumulative: count(l) = |K(l) ∩ D| for l = 0..L, so level-l vertices are locals [count(l-1), count(l)).
  const std::vector<std::int64_t>& level_counts() const { return count_; }
  std::int64_t new_at_level(int l) const { return count_[l] - (l > 0 ? count_[l - 1] : 0); }

  // Precomputed stencils of a local vertex of level >= 1 (empty rows for level 0):
  // prediction sources (level < level(local)) with their weights, and the parents it updates with σ.
  StencilRow prediction(std::int64_t local) const;
  StencilRow update(std::int64_t local) const;
  int parents_in_domain(std::int64_t local) const;   // k of §6 (0, 1 or 2)
  bool uses_butterfly_at(std::int64_t local) const;  // full 8-point stencil in D
  std::int64_t butterfly_count() const { return butterfly_count_; }
  // Update weights that fell back to geometric areas because a refinable integral was not
  // positive (only conceivable for Butterfly on odd-shaped domains; 0 in every test case).
  std::int64_t integral_fallbacks() const { return integral_fallbacks_; }

  // Cost of one forward (= one inverse) transform of one scalar field on D, a multiply-add
  // counting 2 flops (docs/algorithms.md §0); a block vector costs 3 times this. c_fwt() is it per
  // domain vertex, the C_FWT of the cost model (docs/algorithms.md §8, eq. 48: 3 C_FWT n per solve).
  double flops() const { return flops_; }
  double c_fwt() const { return size() ? flops_ / static_cast<double>(size()) : 0.0; }

  // In place on block vectors: X is 3|D| x k, each column one block vector (a 3|D| x 3 matrix is
  // a block column of 3x3 blocks; a VectorXd binds as k = 1). Throws gf::Error on a row mismatch.
  void forward(Eigen::Ref<Eigen::MatrixXd> X) const;
  void inverse(Eigen::Ref<Eigen::MatrixXd> X) const;
  // Raw form: `columns` block vectors of 3|D| doubles, `stride` doubles apart (0: 3|D|). The
  // data of a row-major |D| x 3 matrix (e.g. MatrixX3d of per-vertex vectors) is one block vector.
  void forward(double* x, std::int64_t columns = 1, std::int64_t stride = 0) const;
  void inverse(double* x, std::int64_t columns = 1, std::int64_t stride = 0) const;
  // Level of detail (paper §9.1): only the inverse steps up to level `level` (0..L); afterwards the
  // level-`level` domain vertices (locals [0, level_counts()[level])) hold that level's scaling
  // coefficients and the finer slots are untouched details.
  void inverse_to_level(double* x, int level) const;
  // The whole inverse on one block vector stored 4 doubles per domain vertex (x4[4 j + c], c < 3;
  // the 4th slot of every vertex is carried through the same arithmetic and means nothing), the
  // layout the runtime keeps its coefficients in. Each stencil term is one 4-wide multiply-add
  // instead of three scalar ones, and the lifting update is applied parent by parent (each parent's
  // children in the order inverse() applies them), so the result equals inverse()'s up to the
  // compiler's choice of fused multiply-adds: round-off, not bits.
  void inverse_padded(double* x4) const;

 private:
  void forward_one(double* x) const;
  void inverse_one(double* x, int max_level = 1 << 30) const;

  WaveletScheme scheme_;
  LiftingIntegrals integrals_;
  int levels_ = 0;
  std::vector<std::int32_t> domain_;
  std::vector<std::int32_t> local_of_;  // per mesh vertex
  std::vector<std::int8_t> level_;
  std::vector<std::int64_t> count_;
  // CSR over odd locals j >= count_[0] (row j - count_[0]).
  std::vector<std::int64_t> pred_ptr_, upd_ptr_;
  std::vector<std::int32_t> pred_idx_, upd_idx_;
  std::vector<double> pred_w_, upd_w_;
  // The update stencils by parent (inverse_padded): level l's parents are entries
  // [gather_level_ptr_[l], gather_level_ptr_[l + 1]) of gather_parent_, parent entry p's children
  // and weights [gather_ptr_[p], gather_ptr_[p + 1]) of gather_child_ and gather_w_.
  std::vector<std::int64_t> gather_level_ptr_, gather_ptr_;
  std::vector<std::int32_t> gather_parent_, gather_child_;
  std::vector<double> gather_w_;
  std::vector<std::uint8_t> butterfly_;
  std::int64_t butterfly_count_ = 0;
  std::int64_t integral_fallbacks_ = 0;
  double flops_ = 0;
};

}  // namespace gf
