// Coefficient selection beyond the paper's eq. 31-33 (docs/algorithms.md §7): the RMS error budget
// (`Selection::budget`, gf-threshold / gf-hier --rms-target R, the default rule).
//
// Dropping the wavelet block ξ~_ij of a GF column adds s_i ⊗ ξ~_ij to the reconstruction error,
// where s_i = W^-1 e_i is vertex i's synthesis function on its domain (a scalar field: the
// transform acts on each displacement component alike). Its contribution to the Frobenius error is
// a_ij = ||s_i||_2 ||ξ~_ij||_F (the paper's 2^(l-L) level factor approximates ||s_i|| ~ 2^(L-l);
// the budget uses the exact norms, synthesis_norms). The budget drops block (i, j), at every level
// (level 0 included), when
//     a_ij < min(t · G, c_j)
// G = max_j ref_j over the free columns of the domain, ref_j = max_k ||ξ_kj||_F of the untransformed
// column in that domain (the reference of §7):
//   - t · G is ONE cut over the whole matrix: the smallest weighted coefficients go first, which is
//     what the RMS of eq. 70 rewards (a per-column cut, the paper's, spends as much error on a column
//     of small responses as on one of large responses);
//   - c_j caps each column: the largest cut at which column j's largest block error stays at most
//     M ref_j (eq. 71 for that column), found by binary search over the column's blocks in order of
//     a_ij and CHECKED BY RECONSTRUCTION of the column; without it the global cut drops whole small
//     columns and eq. 71's MAX error explodes. M = budget_max_ratio (1.4) times the MAX error of the
//     paper's rule at the ε where its RMS is R on the same GFs (found by bisection on ε, each step a
//     reconstruction): so at equal RMS the budget's MAX is at most 1.4 times the paper's. (A fixed
//     M proportional to R does not work across models: the paper's MAX / RMS was about 0.5 to 1.2
//     on Rabbit 4 and about 1.5 on the tests' sphere.)
// The cut t > 0 is found for the free-free block Ξ_ΛpΛp so that its RMS error (eq. 70), CHECKED BY
// RECONSTRUCTION (W^-1 of the dropped blocks, column by column, in float64), is at most R and at
// least (1 - tolerance) R: a first t from the predicted error Σ a_ij² of the dropped blocks, then
// corrections by the measured / predicted ratio, safeguarded by bisection. Columns whose cut ends
// below their cap are checked again (dropping fewer blocks may cancel less) and their cut lowered
// until the MAX bound holds. If every column at its cap leaves the RMS below R, that is the result.
// The fixed rows use the same t and M with their own weights, references and G. R = 0 keeps every
// block. The kept blocks are stored as the paper's (the same sparse block columns), so fast
// summation stays proportional to them.
#pragma once
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "gf/core/block_columns.h"
#include "gf/wavelets/surface_wavelets.h"
#include "gf/wavelets/wavelet_greens.h"
#include "gf/wavelets/wavelet_threshold.h"

namespace gf {

// ||W^-1 e_i||_2 for every local vertex i of W's domain (|D| values, dimensionless): the norms of the
// synthesis functions, exact (one inverse transform per three vertices). A finest-level detail of
// the unlifted Linear scheme has norm 1; coarser ones grow about as 2^(L-l).
std::vector<double> synthesis_norms(const SurfaceWaveletTransform& W);

// Appends one column selected by the weighted cut: block i of `wavelet_column` (3|D| x 3) is kept
// when weight[i] ||ξ~_ij||_F >= cut, at every level. Returns the number of blocks kept.
std::int64_t threshold_weighted_append(const SurfaceWaveletTransform& W,
                                       const Eigen::Ref<const Eigen::MatrixXd>& wavelet_column,
                                       const std::vector<double>& weight, double cut, SparseBlockColumns& out,
                                       ThresholdStats* stats = nullptr);

// What the budget's search did.
struct BudgetSearch {
  double cut = 0;              // t (0: every block kept)
  double rms_error = 0;        // eq. 70 of the free-free block at t, by reconstruction (float64)
  int reconstructions = 0;     // reconstructions of the free-free block the search made
  double predicted_error = 0;  // the predicted RMS sqrt(Σ a²) / ||Ξ_ff||_F at t, for comparison
  double max_cap = 0;          // M: no free column's eq. 71 error exceeds it
  double paper_epsilon = 0;    // the paper's ε whose RMS is R (M = budget_max_ratio × its MAX); 0 when no
                               // ε reaches R (level 0 kept whole, the RMS saturates below it)
};

struct BudgetOptions {
  double rms_target = 0;    // R in [0, 1): the free-free RMS error of eq. 70 to reach
  double tolerance = 0.02;  // accept a cut whose measured RMS lies in [(1 - tolerance) R, R]
  int max_reconstructions = 14;
};

// The budget selection of every block column of Ξ~ = W Ξ (3n x 3c, domain order), `reference_max`
// (c x 2) from domain_reference_maxima() of the untransformed Ξ, `free_column` (c) which columns
// form the free-free block the RMS is measured on. The result's epsilon is the cut t, rms_target R.
// Throws UsageError for R outside [0, 1) or not finite (R = 1 is the error of dropping every block);
// gf::Error for shapes that do not match W.
SparseGreens select_budget(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wavelet_xi,
                           const Eigen::Ref<const Eigen::MatrixXd>& reference_max, const std::vector<bool>& free_column,
                           const BudgetOptions& options, BudgetSearch* search = nullptr);
// The same over columns visited a batch at a time (a scratch file when Ξ~ is larger than memory,
// gf/core/block_columns.h): every pass reads the columns in order, so the result has the same bits
// as on the matrix in memory. About 20 to 40 passes (the paper's ε search, the caps, the cut's
// reconstructions, the verification, the kept blocks).
SparseGreens select_budget(const DomainWavelets& W, const BlockColumnSource& wavelet_xi,
                           const Eigen::Ref<const Eigen::MatrixXd>& reference_max, const std::vector<bool>& free_column,
                           const BudgetOptions& options, BudgetSearch* search = nullptr);

// The budget's per-column cap of eq. 71 is this many times the paper's MAX error at the same RMS.
inline constexpr double budget_max_ratio = 1.4;

// Checks R as select_budget does (the message names --rms-target).
void check_rms_target(double rms_target);

// The selection of gf-threshold and gf-hier from their flags: `selection` "" (not given), "paper" or
// "budget", and whether --epsilon and --rms-target were given. Not given: --rms-target selects the
// budget (the default rule), --epsilon alone the paper's rule. Throws UsageError for an unknown name,
// for both flags, for neither, and for the flag of the other rule.
Selection resolve_selection(const std::string& selection, bool epsilon_given, bool rms_target_given);

// The sweep of gf-stats --sweep over selections: for each scheme, transform once, then the paper's
// rule at each of `epsilons` (none: skipped) and the budget at each of `rms_targets` (none:
// skipped), each compared with the dense Ξ (compare_with_dense). Rows: scheme-major; the paper's
// rule at every ε first (rms_target 0), then per R the budget's row and, when `epsilons` is not
// empty and some ε reaches R > 0, the paper's rule at the ε where its RMS is R
// (BudgetSearch::paper_epsilon; the row's rms_target is R): the two rules at equal RMS, compared
// without interpolating across the swept ε. With no `rms_targets` this is the paper's sweep of
// Fig. 14-15.
std::vector<SweepRow> sweep_selections(const MultiresMesh& mesh, const Support& support,
                                       const Eigen::Ref<const Eigen::MatrixXd>& xi,
                                       const std::vector<std::int32_t>& column_vertices,
                                       const std::vector<WaveletScheme>& schemes, const std::vector<double>& epsilons,
                                       const std::vector<double>& rms_targets);

// The same on one copy of the GFs: `xi` is transformed in place per scheme (and transformed back,
// to round-off, afterwards), and the errors are measured against W^-1 of it, so the sweep holds one
// dense matrix instead of two (a 10k-vertex model's 6 GB, not 12). Figures equal sweep_selections'
// to round-off (1e-12 relative).
std::vector<SweepRow> sweep_selections_in_place(const MultiresMesh& mesh, const Support& support, Eigen::MatrixXd& xi,
                                                const std::vector<std::int32_t>& column_vertices,
                                                const std::vector<WaveletScheme>& schemes,
                                                const std::vector<double>& epsilons,
                                                const std::vector<double>& rms_targets);

}  // namespace gf
