// The predicted error of a solve on thresholded GFs (docs/algorithms.md §7, "The near field and the
// error model"): what the thresholding error of the stored GFs does to the constraint forces.
//
// The capacitance matrix C = -D^T Ξ D (m x m, capacitance_matrix.h) is formed from the stored
// columns ξ^_j = ξ_j + δξ_j. gf-threshold measured every column's error e_j = ||δξ_j||_F over the
// free rows (GreensOperator::column_error). The model spreads it evenly over the column's 9 n_free
// scalar entries and treats the entries' errors as independent, zero-mean, of variance
//     σ_q^2 = e_{v(q)}^2 / (9 n_free)      for the scalar constraint q of vertex v(q).
// To first order the solution g = C^-1 r moves by δg = -C^-1 ΔC g, so for any linear functional f
//     E[(f^T δg)^2] = ||C^-T f||^2 Σ_q σ_q^2 g_q^2.
// With A (m x 3) the map from g to the constraint force (a_v e_k for a full constraint, a_v n for a
// normal one; a_v = ∫φ, the nodal area), the predicted relative force error is
//     ||C^-T A||_F sqrt(Σ_q σ_q^2 g_q^2) / ||A^T g||,
// and the predicted relative traction error ||C^-1||_F sqrt(Σ_q σ_q^2 g_q^2) / ||g||. Both are
// estimates, not bounds: they track the measured errors within a small factor either way (the
// contact-patch tables of docs/RESULTS.md measure them); the rigorous bound (||ΔC||_F from the
// column errors) overstates the errors by orders of magnitude and would refuse every useful set.
//
// Cost: C^-T A and ||C^-1||_F, 7 m^2 flops, once per change of C (cached on its version()); then
// O(m) per solve. No allocation once reserve() has sized it.
#pragma once
#include <cstdint>

#include <Eigen/Core>

#include "gf/runtime/capacitance_matrix.h"
#include "gf/runtime/greens_operator.h"

namespace gf {

struct SolutionErrorEstimate {
  double force = 0;     // predicted ||δF|| / ||F|| of the constraint force (0 on exact GFs)
  double traction = 0;  // predicted ||δg|| / ||g|| of the constraint tractions
};

class SolutionErrorModel {
 public:
  explicit SolutionErrorModel(const GreensOperator& op);
  bool active() const { return op_.has_error_model(); }  // false: exact GFs, every estimate is 0
  void reserve(std::int64_t scalars);                    // scratch for up to `scalars` constraints
  // The estimate for the factorised set of `C` and its solution g (m = C.scalar_size() values,
  // E-scaled tractions in C's order). Zero when !active() or m = 0.
  SolutionErrorEstimate estimate(const CapacitanceMatrix& C, const Eigen::Ref<const Eigen::VectorXd>& g);

 private:
  void refresh(const CapacitanceMatrix& C);
  const GreensOperator& op_;
  std::uint64_t version_ = ~std::uint64_t{0};
  const CapacitanceMatrix* matrix_ = nullptr;
  Eigen::MatrixXd A_, Y_;   // m x 3: force map and C^-T A
  Eigen::VectorXd sigma2_;  // m: σ_q^2
  double inverse_frobenius_ = 0, y_frobenius_ = 0;
};

}  // namespace gf
