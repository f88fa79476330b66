// A sum of Green's function columns kept up to date between evaluations by adding only what
// changed (temporal coherence, paper eq. 11-12): the simulator's Ξ p̄ + B β (the load part of
// D^T v0, eq. 20) and its whole field u = Ξ (p̄ + D g_S) + B β are two of these.
//
// A caller states the terms the sum should hold (FieldTerm: a GF column (level, vertex) with a
// traction weight, plus one body force); sync() compares them with the terms already inside the
// GreensAccumulator and adds the differences only: a term whose weight is unchanged costs nothing,
// a new one costs one column, a dropped one one column with the opposite weight. Rebuild rule:
// when the additions since the last clean sum exceed 4 |terms| + 64, the sum is cleared and built
// again from the terms, which bounds the round-off incremental updates accumulate (and, for dense
// storage, the accumulator's pending list).
//
// Units: weights in, physical (a traction in the material's pressure unit, a body force per
// volume); the GFs are E-scaled (greens_operator.h), so sync() adds weight / E. Values out as the
// accumulator's: displacements at free rows, tractions / E at fixed rows (n x 3 by vertex).
// Errors: sync() throws gf::Error (from GreensAccumulator::add) for a term without a GF column or
// a body force on a model without B; the sum is then partly updated and must not be trusted.
#pragma once
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "gf/runtime/greens_operator.h"

namespace gf {

struct FieldTerm {  // one GF column of a field with its traction weight (physical)
  std::int32_t vertex;
  int level;  // the column's constraint level (a resolved level, not -1)
  Eigen::Vector3d w;
};

class FieldAccumulator {
 public:
  // The scratch sync() gathers the asked weights in: dense by key (level * n + vertex), so that a
  // sync allocates nothing once sized (at the first sync, or reserve). Sums may share one (it is
  // only used inside sync), as Simulator's two do; the order terms are added in is the order the
  // caller gives them (then the order they entered the sum), so the round-off is deterministic.
  struct Scratch {
    std::vector<Eigen::Vector3d> goal;  // by key
    std::vector<char> state;            // by key: 0 not asked, 1 asked, 2 asked and already in the sum
    std::vector<std::int64_t> keys;     // the keys asked, in the order first asked
  };

  // An empty sum over `model`'s GFs (non-null); `scratch` shared with other sums, or a new one.
  explicit FieldAccumulator(std::shared_ptr<const GreensOperator> model, std::shared_ptr<Scratch> scratch = nullptr);

  // Makes the sum Σ_t ξ[t.level, t.vertex] t.w / E + B body_force / E, adding only the
  // differences to what it holds (repeated terms add up). Throws gf::Error as above.
  void sync(const std::vector<FieldTerm>& terms, const Eigen::Vector3d& body_force);

  // The sum at one vertex, at every vertex (out: n x 3) or at the level-l vertices (out: n_l x 3),
  // as of the last sync (GreensAccumulator's row, all and up_to_level).
  Eigen::Vector3d row(std::int32_t vertex) { return sum_->row(vertex); }
  void all(Eigen::Ref<Eigen::MatrixXd> out) { sum_->all(out); }
  void up_to_level(int level, Eigen::Ref<Eigen::MatrixXd> out) { sum_->up_to_level(level, out); }

  // Sizes the scratch and the list of columns held for up to `terms` distinct columns, so that
  // later syncs of at most that many allocate nothing.
  void reserve(std::size_t terms);

  std::int64_t additions() const { return adds_; }         // column (and body force) additions since the last rebuild
  std::int64_t rebuilds() const { return rebuilds_; }      // times the rebuild rule cleared the sum
  std::size_t columns() const { return applied_.size(); }  // (level, vertex) columns tracked (the last sync's terms)

 private:
  std::shared_ptr<const GreensOperator> model_;
  std::unique_ptr<GreensAccumulator> sum_;
  void size_scratch();
  std::shared_ptr<Scratch> target_;                                // the weights asked, by key (sync's scratch)
  std::vector<std::pair<std::int64_t, Eigen::Vector3d>> applied_;  // (key, E-scaled weight inside)
  Eigen::Vector3d applied_body_ = Eigen::Vector3d::Zero();         // E-scaled body force inside
  std::int64_t adds_ = 0;
  std::int64_t rebuilds_ = 0;
};

}  // namespace gf
