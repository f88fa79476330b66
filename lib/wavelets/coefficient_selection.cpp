#include "gf/wavelets/coefficient_selection.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/core/log.h"

namespace gf {

const char* to_string(Selection s) { return s == Selection::paper ? "paper" : "budget"; }

Selection selection_from_string(const std::string& s) {
  if (s == "paper") return Selection::paper;
  if (s == "budget") return Selection::budget;
  throw UsageError(fmt::format("unknown selection '{}' (paper, budget)", s));
}

std::vector<double> synthesis_norms(const SurfaceWaveletTransform& W) {
  const std::int64_t n = W.size();
  std::vector<double> norm(static_cast<std::size_t>(n), 0.0);
  // Three unit details per block vector (components 0, 1, 2 of three vertices): the transform acts
  // on each component alike, so each component of the result is one vertex's synthesis function.
  const std::int64_t batch = 512;  // block vectors per pass: 3|D| x 512 doubles
  Eigen::MatrixXd X;
  for (std::int64_t first = 0; first < n; first += 3 * batch) {
    const std::int64_t count = std::min<std::int64_t>(3 * batch, n - first);
    const std::int64_t cols = (count + 2) / 3;
    X.setZero(3 * n, cols);
    for (std::int64_t q = 0; q < count; ++q) X(3 * (first + q) + q % 3, q / 3) = 1.0;
    W.inverse(X);
    for (std::int64_t q = 0; q < count; ++q) {
      double s = 0;
      for (std::int64_t r = q % 3; r < 3 * n; r += 3) s += X(r, q / 3) * X(r, q / 3);
      norm[static_cast<std::size_t>(first + q)] = std::sqrt(s);
    }
  }
  return norm;
}

std::int64_t threshold_weighted_append(const SurfaceWaveletTransform& W, const Eigen::Ref<const Eigen::MatrixXd>& Xt,
                                       const std::vector<double>& weight, double cut, SparseBlockColumns& out,
                                       ThresholdStats* stats) {
  if (Xt.cols() != 3 || Xt.rows() != W.rows())
    throw Error(fmt::format("selection: a {} x {} matrix is not a block column of {} vertices", Xt.rows(), Xt.cols(),
                            W.size()));
  if (static_cast<std::int64_t>(weight.size()) != W.size())
    throw Error(fmt::format("selection: {} weights for {} vertices", weight.size(), W.size()));
  if (out.col_ptr.empty()) out.col_ptr.push_back(0);
  if (out.block_cols() == 0) out.block_rows = W.size();
  if (out.block_rows != W.size())
    throw Error(fmt::format("selection: appending a {}-row column to {} block rows", W.size(), out.block_rows));
  if (stats && static_cast<int>(stats->kept.size()) != W.levels() + 1) stats->resize(W.levels());
  std::int64_t kept = 0;
  for (std::int64_t i = 0; i < W.size(); ++i) {
    const auto b = Xt.middleRows<3>(3 * i);
    const bool keep = weight[static_cast<std::size_t>(i)] * b.norm() >= cut;
    if (stats) {
      ++stats->total[W.level(i)];
      if (keep) ++stats->kept[W.level(i)];
    }
    if (!keep) continue;
    out.row.push_back(static_cast<std::int32_t>(i));
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) out.blocks.push_back(static_cast<float>(b(r, c)));
    ++kept;
  }
  out.col_ptr.push_back(out.col_ptr.back() + kept);
  return kept;
}

void check_rms_target(double rms_target) {
  if (!(rms_target >= 0 && rms_target < 1) || !std::isfinite(rms_target))
    throw UsageError(fmt::format(
        "--rms-target must be in [0, 1) (a relative RMS error; 1 is the error of dropping every block), not {}",
        rms_target));
}

Selection resolve_selection(const std::string& selection, bool epsilon_given, bool rms_target_given) {
  if (selection.empty()) {
    if (epsilon_given && rms_target_given)
      throw UsageError(
          "--epsilon (the paper's rule) and --rms-target (the budget) do not go together: give one of them");
    if (!epsilon_given && !rms_target_given)
      throw UsageError(
          "give --rms-target R (the budget, the default selection) or --epsilon E (the paper's rule, eq. 31-33)");
    return epsilon_given ? Selection::paper : Selection::budget;
  }
  const Selection s = selection_from_string(selection);
  if (s == Selection::paper && rms_target_given)
    throw UsageError("--selection paper takes --epsilon, not --rms-target (that is the budget's)");
  if (s == Selection::paper && !epsilon_given) throw UsageError("--selection paper needs --epsilon E");
  if (s == Selection::budget && epsilon_given)
    throw UsageError("--selection budget takes --rms-target, not --epsilon (that is the paper's rule)");
  if (s == Selection::budget && !rms_target_given) throw UsageError("--selection budget needs --rms-target R");
  return s;
}

namespace {
// The largest per-column cut c_j of one domain's column (3|D| x 3 wavelet coefficients `Xt`, synthesis
// norms `w`, reference max `ref`): dropping every block with w_i ||ξ~_ij|| < c_j leaves the largest
// block error of the reconstruction at most `cap` · ref (eq. 71 of this column), checked by
// reconstruction; +inf when every block may go. Binary search over the column's blocks in order of
// w_i ||ξ~_ij|| (the error grows as more are dropped).
// With `below` finite, only the blocks with w_i ||ξ~_ij|| < below may go (the search then starts from
// dropping all of those).
double column_cap(const SurfaceWaveletTransform& W, const Eigen::Ref<const Eigen::MatrixXd>& Xt,
                  const std::vector<double>& w, double ref, double cap, Eigen::MatrixXd& col,
                  std::vector<std::pair<double, std::int64_t>>& order,
                  double below = std::numeric_limits<double>::infinity()) {
  const std::int64_t n = W.size();
  order.clear();
  for (std::int64_t i = 0; i < n; ++i) {
    const double a = w[static_cast<std::size_t>(i)] * Xt.middleRows<3>(3 * i).norm();
    if (a < below) order.emplace_back(a, i);
  }
  std::sort(order.begin(), order.end());
  const bool all = !std::isfinite(below);
  const double limit = cap * ref;
  auto ok = [&](std::size_t k) {  // drop order[0..k)
    col.setZero(3 * n, 3);
    for (std::size_t q = 0; q < k; ++q) col.middleRows<3>(3 * order[q].second) = Xt.middleRows<3>(3 * order[q].second);
    W.inverse(col);
    double worst = 0;
    for (std::int64_t i = 0; i < n; ++i) worst = std::max(worst, col.middleRows<3>(3 * i).norm());
    return worst <= limit;
  };
  std::size_t lo = 0, hi = order.size();  // ok(lo) holds (nothing dropped); ok(hi) fails
  if (ok(order.size())) return all ? std::numeric_limits<double>::infinity() : below;
  while (hi - lo > 1) {
    const std::size_t mid = lo + (hi - lo) / 2;
    (ok(mid) ? lo : hi) = mid;
  }
  // Drop exactly order[0..lo), verified: the cut is the score of the first kept block.
  return order[lo].first;
}

// Caps of every column of one domain (rows [r0, r0 + 3|D|) of the source's columns).
std::vector<double> domain_caps(const SurfaceWaveletTransform& W, const BlockColumnSource& wxi, Eigen::Index r0,
                                const std::vector<double>& w, const Eigen::Ref<const Eigen::VectorXd>& ref,
                                double cap) {
  std::vector<double> caps(static_cast<std::size_t>(wxi.block_cols()));
  Eigen::MatrixXd col;
  std::vector<std::pair<double, std::int64_t>> order;
  wxi.for_each([&](Eigen::Index j0, const Eigen::Ref<const Eigen::MatrixXd>& X) {
    for (Eigen::Index q = 0; q < X.cols() / 3; ++q)
      caps[static_cast<std::size_t>(j0 + q)] =
          column_cap(W, X.block(r0, 3 * q, W.rows(), 3), w, ref(j0 + q), cap, col, order);
  });
  return caps;
}

// The predicted squared error Σ a² of the blocks with a / n_j below a cut, as a histogram over
// log2(a / n_j) (32 bins per octave), and its inverse.
class PredictedError {
 public:
  static constexpr double bins_per_octave = 32;
  void add(double score, double a2) {
    if (!(score > 0)) return;  // a zero block adds nothing whatever the cut
    scores_.push_back(std::log2(score));
    a2_.push_back(a2);
  }
  void finish() {
    if (scores_.empty()) return;
    lo_ = std::floor(*std::min_element(scores_.begin(), scores_.end()));
    const double hi = std::ceil(*std::max_element(scores_.begin(), scores_.end())) + 1;
    const std::size_t nb = static_cast<std::size_t>((hi - lo_) * bins_per_octave) + 1;
    std::vector<double> h(nb, 0.0);
    for (std::size_t k = 0; k < scores_.size(); ++k) h[bin(scores_[k])] += a2_[k];
    cum_.assign(nb + 1, 0.0);
    for (std::size_t b = 0; b < nb; ++b) cum_[b + 1] = cum_[b] + h[b];
    scores_.clear();
    scores_.shrink_to_fit();
    a2_.clear();
    a2_.shrink_to_fit();
  }
  // Σ a² below the cut t (log-linear inside a bin).
  double at(double t) const {
    if (cum_.empty() || !(t > 0)) return 0;
    const double x = (std::log2(t) - lo_) * bins_per_octave;
    if (x <= 0) return 0;
    const std::size_t b = static_cast<std::size_t>(x);
    if (b + 1 >= cum_.size()) return cum_.back();
    return cum_[b] + (x - static_cast<double>(b)) * (cum_[b + 1] - cum_[b]);
  }
  // The cut t with at(t) = target (the smallest such).
  double inverse(double target) const {
    if (cum_.empty() || target <= 0) return 0;
    if (target >= cum_.back()) return std::exp2(lo_ + static_cast<double>(cum_.size()) / bins_per_octave);
    const std::size_t b =
        static_cast<std::size_t>(std::upper_bound(cum_.begin(), cum_.end(), target) - cum_.begin()) - 1;
    const double f = cum_[b + 1] > cum_[b] ? (target - cum_[b]) / (cum_[b + 1] - cum_[b]) : 0.0;
    return std::exp2(lo_ + (static_cast<double>(b) + f) / bins_per_octave);
  }

 private:
  std::size_t bin(double x) const { return static_cast<std::size_t>((x - lo_) * bins_per_octave); }
  std::vector<double> scores_, a2_;
  std::vector<double> cum_;
  double lo_ = 0;
};
}  // namespace

namespace {
// The paper's rule at ε on the free-free block, by reconstruction of the dropped blocks: RMS (eq. 70)
// and MAX (eq. 71).
struct PaperPoint {
  double eps = 0, rms = 0, max = 0;
};
PaperPoint paper_point(const SurfaceWaveletTransform& Wf, const BlockColumnSource& wxi,
                       const Eigen::Ref<const Eigen::VectorXd>& ref, const std::vector<bool>& free_column, double den,
                       double eps, Eigen::MatrixXd& col) {
  const Eigen::Index nf = Wf.rows();
  const std::vector<double> el = level_epsilons(Wf.levels(), eps);
  double num2 = 0, worst = 0;
  wxi.for_each([&](Eigen::Index j0, const Eigen::Ref<const Eigen::MatrixXd>& X) {
    for (Eigen::Index q = 0; q < X.cols() / 3; ++q) {
      const Eigen::Index j = j0 + q;
      if (!free_column[static_cast<std::size_t>(j)] || !(ref(j) > 0)) continue;
      col.setZero(nf, 3);
      for (std::int64_t i = 0; i < Wf.size(); ++i) {
        const int l = Wf.level(i);
        const auto b = X.block<3, 3>(3 * i, 3 * q);
        if (l > 0 && b.norm() < el[static_cast<std::size_t>(l)] * ref(j)) col.middleRows<3>(3 * i) = b;
      }
      Wf.inverse(col);
      num2 += col.squaredNorm();
      double m = 0;
      for (std::int64_t i = 0; i < Wf.size(); ++i) m = std::max(m, col.middleRows<3>(3 * i).norm());
      worst = std::max(worst, m / ref(j));
    }
  });
  return {eps, den > 0 ? std::sqrt(num2) / den : 0.0, worst};
}

// The MAX error of the paper's rule at the ε where its RMS is R: bracket ε by doubling or halving,
// then bisect geometrically until the RMS is within 2% of R, and interpolate MAX log-log in RMS
// between the bracket's ends. If no ε reaches R (every non-level-0 block dropped is still below R),
// the MAX of dropping them all.
double paper_max_at(const SurfaceWaveletTransform& Wf, const BlockColumnSource& wxi,
                    const Eigen::Ref<const Eigen::VectorXd>& ref, const std::vector<bool>& free_column, double den,
                    double R, double* eps_out) {
  Eigen::MatrixXd col;
  auto at = [&](double e) { return paper_point(Wf, wxi, ref, free_column, den, e, col); };
  PaperPoint lo{0, 0, 0}, hi = at(R);
  if (hi.rms <= R) {
    lo = hi;
    for (int k = 0; k < 24 && hi.rms <= R; ++k) {
      lo = hi;
      hi = at(2 * hi.eps);
    }
    if (hi.rms <= R) {  // the RMS saturates below R: no ε reaches it
      if (eps_out) *eps_out = 0;
      return hi.max;
    }
  } else {
    for (int k = 0; k < 40 && lo.eps == 0; ++k) {
      const PaperPoint p = at(hi.eps / 2);
      (p.rms <= R ? lo : hi) = p;
    }
  }
  for (int k = 0; k < 16 && std::abs(hi.rms - R) > 0.02 * R && std::abs(lo.rms - R) > 0.02 * R; ++k) {
    const PaperPoint p = at(std::sqrt(lo.eps * hi.eps));
    (p.rms <= R ? lo : hi) = p;
  }
  if (eps_out) *eps_out = std::abs(hi.rms - R) < std::abs(lo.rms - R) ? hi.eps : lo.eps;
  if (!(lo.rms > 0 && lo.max > 0 && hi.rms > lo.rms)) return hi.max;
  const double f = (std::log(R) - std::log(lo.rms)) / (std::log(hi.rms) - std::log(lo.rms));
  return std::exp(std::log(lo.max) + f * (std::log(hi.max) - std::log(lo.max)));
}
}  // namespace

SparseGreens select_budget(const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wxi,
                           const Eigen::Ref<const Eigen::MatrixXd>& reference_max, const std::vector<bool>& free_column,
                           const BudgetOptions& options, BudgetSearch* search) {
  if (wxi.cols() % 3 != 0) throw Error(fmt::format("selection: {} GF columns are not block columns of 3", wxi.cols()));
  return select_budget(W, MatrixBlockColumns(wxi), reference_max, free_column, options, search);
}

SparseGreens select_budget(const DomainWavelets& W, const BlockColumnSource& wxi,
                           const Eigen::Ref<const Eigen::MatrixXd>& reference_max, const std::vector<bool>& free_column,
                           const BudgetOptions& options, BudgetSearch* search) {
  check_rms_target(options.rms_target);
  if (wxi.rows() != W.rows())
    throw Error(
        fmt::format("selection: {} rows, but the domains have {} vertices (3 rows each)", wxi.rows(), W.rows() / 3));
  const Eigen::Index c = wxi.block_cols();
  if (reference_max.rows() != c || reference_max.cols() != 2 || static_cast<Eigen::Index>(free_column.size()) != c)
    throw Error(fmt::format("selection: {} GF columns with {} x {} reference maxima and {} column flags", 3 * c,
                            reference_max.rows(), reference_max.cols(), free_column.size()));
  const SurfaceWaveletTransform& Wf = W.free();
  const Eigen::Index nf = 3 * W.num_free(), nx = 3 * W.num_fixed();
  const std::vector<double> wf = synthesis_norms(Wf), wx = synthesis_norms(W.fixed());
  const double R = options.rms_target;
  // Every pass below visits the columns in ascending order, a batch at a time (one batch: the whole
  // matrix in memory), so the sums run in the same order whatever the batches.
  auto each_column = [&](auto&& f) {
    wxi.for_each([&](Eigen::Index j0, const Eigen::Ref<const Eigen::MatrixXd>& X) {
      for (Eigen::Index q = 0; q < X.cols() / 3; ++q) f(j0 + q, X.middleCols(3 * q, 3));
    });
  };
  // G: the largest reference of the free columns (the global scale of the cut t).
  double G = 0;
  for (Eigen::Index j = 0; j < c; ++j)
    if (free_column[static_cast<std::size_t>(j)]) G = std::max(G, reference_max(j, 0));
  double Gx = 0;
  for (Eigen::Index j = 0; j < c; ++j) Gx = std::max(Gx, reference_max(j, 1));

  // ||Ξ_ff||_F², the denominator of eq. 70.
  double den2 = 0;
  Eigen::MatrixXd col;
  each_column([&](Eigen::Index j, const auto& x) {
    if (!free_column[static_cast<std::size_t>(j)]) return;
    col = x.topRows(nf);
    Wf.inverse(col);
    den2 += col.squaredNorm();
  });
  const double den = std::sqrt(den2);
  // The per-column cap M of eq. 71: budget_max_ratio times the paper's MAX at the same RMS.
  double paper_eps = 0;
  const double cap =
      R > 0 && den > 0 ? budget_max_ratio * paper_max_at(Wf, wxi, reference_max.col(0), free_column, den, R, &paper_eps)
                       : 0.0;
  if (R > 0 && paper_eps > 0)
    detail("budget R {}: the paper's rule reaches it at eps {:.4g}; MAX cap {:.4g}", R, paper_eps, cap);
  if (R > 0 && !(paper_eps > 0))
    detail("budget R {}: the paper's rule stays below it at every eps (level 0 kept whole); MAX cap {:.4g}", R, cap);
  std::vector<double> cap_f = R > 0 ? domain_caps(Wf, wxi, 0, wf, reference_max.col(0), cap)
                                    : std::vector<double>(static_cast<std::size_t>(c), 0.0);
  std::vector<double> cap_x = R > 0 ? domain_caps(W.fixed(), wxi, nf, wx, reference_max.col(1), cap)
                                    : std::vector<double>(static_cast<std::size_t>(c), 0.0);
  auto cut_f = [&](double t, Eigen::Index j) { return std::min(t * G, cap_f[static_cast<std::size_t>(j)]); };
  auto cut_x = [&](double t, Eigen::Index j) { return std::min(t * Gx, cap_x[static_cast<std::size_t>(j)]); };
  // The predicted error of every cut t: Σ a² over the blocks below their column's cap whose a < t G.
  PredictedError predicted;
  double t_max = 0;  // beyond it every column is at its cap
  each_column([&](Eigen::Index j, const auto& x) {
    if (!free_column[static_cast<std::size_t>(j)]) return;
    const double cj = cap_f[static_cast<std::size_t>(j)];
    double amax = 0;
    for (std::int64_t i = 0; i < Wf.size(); ++i) {
      const double a = wf[static_cast<std::size_t>(i)] * x.template middleRows<3>(3 * i).norm();
      amax = std::max(amax, a);
      if (a < cj) predicted.add(a / G, a * a);
    }
    // The cut that takes this column to its cap (all of it, when the cap allows dropping everything).
    t_max = std::max(t_max, std::min(cj, std::nextafter(amax, std::numeric_limits<double>::infinity())) / G);
  });
  predicted.finish();

  // The free-free RMS error at cut t, by reconstruction of the dropped blocks.
  int reconstructions = 0;
  auto measure = [&](double t) {
    ++reconstructions;
    double num2 = 0;
    each_column([&](Eigen::Index j, const auto& x) {
      if (!free_column[static_cast<std::size_t>(j)]) return;
      col.setZero(nf, 3);
      const double cut = cut_f(t, j);
      bool any = false;
      for (std::int64_t i = 0; i < Wf.size(); ++i) {
        const auto blk = x.template middleRows<3>(3 * i);
        if (wf[static_cast<std::size_t>(i)] * blk.norm() < cut) {
          col.middleRows<3>(3 * i) = blk;
          any = true;
        }
      }
      if (!any) return;
      Wf.inverse(col);
      num2 += col.squaredNorm();
    });
    const double r = den > 0 ? std::sqrt(num2) / den : 0.0;
    detail("budget R {}: cut {:.6g} gives RMS {:.6g} (predicted {:.6g})", R, t, r,
           den > 0 ? std::sqrt(predicted.at(t)) / den : 0.0);
    return r;
  };
  auto predicted_rms = [&](double t) { return den > 0 ? std::sqrt(predicted.at(t)) / den : 0.0; };

  double lo = 0, lo_r = 0, hi = std::numeric_limits<double>::infinity();
  if (R > 0 && den > 0 && G > 0) {
    const double r_max = measure(t_max);
    if (r_max <= R) {
      lo = t_max;  // every column at its cap: the RMS stays below R
      lo_r = r_max;
    } else {
      hi = t_max;
      double t = std::min(predicted.inverse(R * R * den2), t_max);
      while (reconstructions < options.max_reconstructions && t > 0) {
        const double r = measure(t);
        if (r <= R) {
          lo = t;
          lo_r = r;
          if (r >= (1 - options.tolerance) * R) break;
        } else {
          hi = t;
        }
        if (hi <= lo * (1 + 1e-6)) break;
        // Correct the prediction by the measured ratio, then keep the next cut inside the bracket.
        const double p = predicted_rms(t);
        // A step moves the cut by 2% at least (the RMS jumps where a large block goes, and the ratio
        // alone would creep along such a plateau); every other step bisects a two-sided bracket.
        double next = p > 0 && r > 0 ? predicted.inverse(std::pow(R * p / r, 2) * den2) : 2 * t;
        next = r > R ? std::min(next, 0.98 * t) : std::max(next, 1.02 * t);
        const bool bisect = lo > 0 && reconstructions % 2 == 0;
        if (bisect || !(next > lo && next < hi)) next = lo > 0 ? std::sqrt(lo * hi) : hi / 2;
        t = next;
      }
    }
  }

  // The cap was verified for the blocks below it; a column cut lower by t G drops fewer, which may
  // cancel less: verify those columns again and lower their cut until eq. 71's bound holds.
  if (lo > 0) {
    std::vector<std::pair<double, std::int64_t>> order;
    each_column([&](Eigen::Index j, const auto& x) {
      double& cf = cap_f[static_cast<std::size_t>(j)];
      if (lo * G < cf)  // below its verified cap
        cf = column_cap(Wf, x.topRows(nf), wf, reference_max(j, 0), cap, col, order, lo * G);
      double& cx = cap_x[static_cast<std::size_t>(j)];
      if (lo * Gx < cx) cx = column_cap(W.fixed(), x.bottomRows(nx), wx, reference_max(j, 1), cap, col, order, lo * Gx);
    });
    lo_r = measure(lo);
  }

  SparseGreens S;
  S.scheme = W.scheme();
  S.selection = Selection::budget;
  S.epsilon = lo;
  S.rms_target = R;
  S.free.block_rows = W.num_free();
  S.fixed.block_rows = W.num_fixed();
  S.free_stats.resize(W.levels());
  S.fixed_stats.resize(W.levels());
  each_column([&](Eigen::Index j, const auto& x) {
    threshold_weighted_append(Wf, x.topRows(nf), wf, cut_f(lo, j), S.free, &S.free_stats);
    threshold_weighted_append(W.fixed(), x.bottomRows(nx), wx, cut_x(lo, j), S.fixed, &S.fixed_stats);
  });
  if (search) *search = BudgetSearch{lo, lo_r, reconstructions, predicted_rms(lo), cap, paper_eps};
  return S;
}

namespace {
// eq. 70-71 of one domain's rows against the dense columns W^-1 Ξ~ recomputed from the transformed
// ones (`wrows`, 3|D| x 3c), in the order of compare_with_dense's accumulation.
void errors_from_wavelets(const SurfaceWaveletTransform& W, const SparseBlockColumns& S,
                          const Eigen::Ref<const Eigen::MatrixXd>& wrows, const std::vector<bool>& free_column,
                          BlockFigures& f) {
  ColumnErrorSums sums;
  Eigen::MatrixXd x, col;
  for (std::int64_t j = 0; j < S.block_cols(); ++j) {
    if (!free_column[static_cast<std::size_t>(j)]) continue;
    x = wrows.middleCols<3>(3 * j);
    W.inverse(x);
    col = S.column_dense(j);
    W.inverse(col);
    sums.add(x, col);
  }
  f.rms_error = sums.rms();
  f.max_error = sums.max();
}
}  // namespace

namespace {
// The sweep's values, checked before any work: ε >= 0 and finite, R as select_budget checks it.
void check_sweep_values(const std::vector<double>& epsilons, const std::vector<double>& rms_targets) {
  for (double e : epsilons)
    if (!(e >= 0) || !std::isfinite(e))
      throw UsageError(fmt::format("--epsilon values must be finite numbers >= 0, not {}", e));
  for (double r : rms_targets) check_rms_target(r);
}

// One sweep row of selection S (its counts and the errors `figures` already in `r.figures`).
SweepRow sweep_row(WaveletScheme s, const SparseGreens& S, GreensFigures figures, double rms_target) {
  SweepRow r{s, S.epsilon, std::move(figures)};
  r.selection = S.selection;
  r.rms_target = rms_target;
  const std::int64_t nnz = S.free.nnz() + S.fixed.nnz();
  r.stored_bytes_float32 = nnz * (36 + 4) + (S.free.block_cols() + 1) * 8;
  return r;
}

// The rows of one scheme, shared by both sweeps: the paper's rule at each ε, then for each R the
// budget and, when the paper's rule is swept too, the paper's rule at the ε where its RMS is R
// (BudgetSearch::paper_epsilon, within the search's 2% of R; the row's rms_target says which R;
// none where no ε reaches R, the paper's rule keeping level 0 whole):
// the comparison at equal RMS then reads both rules near every R instead of interpolating the
// paper's curve across a wide gap of ε. `figures(S)` measures a selection against the dense Ξ.
template <class Figures>
void sweep_scheme(WaveletScheme s, const DomainWavelets& W, const Eigen::Ref<const Eigen::MatrixXd>& wxi,
                  const Eigen::MatrixXd& ref, const std::vector<bool>& fc, const std::vector<double>& epsilons,
                  const std::vector<double>& rms_targets, Figures&& figures, std::vector<SweepRow>& rows) {
  for (double e : epsilons) {
    const SparseGreens S = threshold_greens(W, wxi, ref, e);
    rows.push_back(sweep_row(s, S, figures(S), 0.0));
  }
  for (double R : rms_targets) {
    BudgetSearch search;
    const SparseGreens B = select_budget(W, wxi, ref, fc, BudgetOptions{.rms_target = R}, &search);
    rows.push_back(sweep_row(s, B, figures(B), R));
    if (epsilons.empty() || !(search.paper_epsilon > 0)) continue;  // R = 0, or no ε reaches R
    const SparseGreens S = threshold_greens(W, wxi, ref, search.paper_epsilon);
    rows.push_back(sweep_row(s, S, figures(S), R));
  }
}
}  // namespace

std::vector<SweepRow> sweep_selections_in_place(const MultiresMesh& mesh, const Support& support, Eigen::MatrixXd& xi,
                                                const std::vector<std::int32_t>& column_vertices,
                                                const std::vector<WaveletScheme>& schemes,
                                                const std::vector<double>& epsilons,
                                                const std::vector<double>& rms_targets) {
  check_sweep_values(epsilons, rms_targets);
  const std::vector<bool> fc = free_columns(column_vertices, support);
  const Eigen::MatrixXd ref = domain_reference_maxima(xi, support.num_free());
  std::vector<SweepRow> rows;
  const Eigen::Index nf = 3 * support.num_free();
  for (WaveletScheme s : schemes) {
    const DomainWavelets W(mesh, support, s);
    W.forward(xi);  // xi holds W Ξ until the inverse below
    sweep_scheme(
        s, W, xi, ref, fc, epsilons, rms_targets,
        [&](const SparseGreens& S) {
          GreensFigures g = count_figures(W, S, fc);
          errors_from_wavelets(W.free(), S.free, xi.topRows(nf), fc, g.free_free);
          errors_from_wavelets(W.fixed(), S.fixed, xi.bottomRows(xi.rows() - nf), fc, g.fixed_rows);
          g.has_errors = true;
          return g;
        },
        rows);
    W.inverse(xi);
  }
  return rows;
}

std::vector<SweepRow> sweep_selections(const MultiresMesh& mesh, const Support& support,
                                       const Eigen::Ref<const Eigen::MatrixXd>& xi,
                                       const std::vector<std::int32_t>& column_vertices,
                                       const std::vector<WaveletScheme>& schemes, const std::vector<double>& epsilons,
                                       const std::vector<double>& rms_targets) {
  check_sweep_values(epsilons, rms_targets);
  const std::vector<bool> fc = free_columns(column_vertices, support);
  const Eigen::MatrixXd ref = domain_reference_maxima(xi, support.num_free());
  std::vector<SweepRow> rows;
  for (WaveletScheme s : schemes) {
    const DomainWavelets W(mesh, support, s);
    Eigen::MatrixXd wxi = xi;
    W.forward(wxi);
    sweep_scheme(
        s, W, wxi, ref, fc, epsilons, rms_targets,
        [&](const SparseGreens& S) { return compare_with_dense(W, S, xi, fc); }, rows);
  }
  return rows;
}

}  // namespace gf
