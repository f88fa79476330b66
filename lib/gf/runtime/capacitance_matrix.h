// The capacitance matrix of a constraint set and its inverse, kept up to date as the set changes
// (paper §3.2, eq. 19, §5.4 step 2; docs/algorithms.md §5).
//
// A constraint acts on one free vertex v: either its whole displacement (3 scalar constraints,
// directions e_x, e_y, e_z) or only its normal component n·u_v (1 scalar constraint, frictionless
// contact). With D the 3n x m matrix of those directions (E of eq. 13 when every constraint is
// full), C = -D^T Ξ D (m x m, E-scaled; eq. 19). The class keeps
//   - the node blocks X = Ξ_SS (3s x 3s) read once per vertex pair, so that changing a normal
//     costs no GF access (set() copies the blocks of the vertices that stay, also when it
//     refactors),
//   - the explicit inverse C^-1, so that a solve is one m x m product and
//   - adding constraints borders C^-1 (a k x k Schur complement, O(m^2 k)), removing them
//     downdates it (O(m^2 k)) instead of refactoring (O(m^3)); set() makes all the removals and
//     all the additions of one change one downdating and one bordering (rank k, in blocks of at
//     most kMaxBlock scalars; thin_products.h streams C^-1 once per product); after
//     `refactor_after` updates the next change refactors, to bound the round-off updates
//     accumulate; each update checks a
//     lower bound of cond_1 (||C||_1 ||S^-1||_1, S the new Schur complement: S^-1 is a block of
//     the new inverse) in O(m), a refactorisation the exact cond_1;
//   - a cache of whole factorisations keyed by the constraint set, bounded in bytes (least
//     recently used out first), for sets that come back (a probe that lifts and lands again).
// Singular or ill-conditioned sets (a repeated vertex, more constraints than the model can hold,
// nearly dependent normals) are refused with gf::Error: cond_1(C) is known exactly from C and
// C^-1 and must stay below `max_condition`.
#pragma once
#include <cstdint>
#include <list>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "gf/runtime/greens_operator.h"

namespace gf {

struct Constraint {
  std::int32_t vertex = -1;
  bool normal_only = false;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit, normal_only only
  // Constraint level (hierarchical constraints, docs/algorithms.md §10): the traction acts as the
  // level-l basis function φ[l, vertex]; -1 = the model's finest level.
  int level = -1;
  int size() const { return normal_only ? 1 : 3; }
  bool same_as(const Constraint& o) const {
    return vertex == o.vertex && level == o.level && normal_only == o.normal_only &&
           (!normal_only || normal == o.normal);
  }
};

struct CapacitanceOptions {
  std::int64_t cache_bytes = 256ll << 20;  // factorisations kept for sets that come back
  int refactor_after = 64;                 // updates before the next change refactors
  double max_condition = 1e12;             // cond_1(C) above this: refused as singular
};

struct CapacitanceCounters {
  std::int64_t factorisations = 0, additions = 0, removals = 0, cache_hits = 0;
};

class CapacitanceMatrix {
 public:
  explicit CapacitanceMatrix(const GreensOperator& op, CapacitanceOptions options = {});

  // Makes the constraint set `set` current (any order, no vertex twice) by the cheapest route: no
  // change, the cache, border/downdate updates or a refactorisation. Throws gf::Error (the current
  // set is then unchanged) for a fixed or out-of-range vertex, one without a GF column, a repeat,
  // a non-unit normal, or an ill-conditioned C.
  void set(const std::vector<Constraint>& set);
  // The same from scratch, bypassing the cache and updates (the reference of the update tests).
  void refactor(const std::vector<Constraint>& set);
  // One constraint more / fewer, by bordering / downdating (O(m^2 k)).
  void add(const Constraint& c);
  void remove(std::int32_t vertex);
  // Real-time use: reserves storage and every scratch for up to `nodes` constrained vertices and
  // `scalars` scalar constraints (LAPACK's pivots and workspace among them), and from then on
  // refactors in place in C^-1's storage, so that set(), add() and remove()
  // allocate nothing for sets within the capacity when the cache is off (cache_bytes = 0). A set
  // beyond it throws gf::CapacityError (the current set is then unchanged).
  void reserve_capacity(std::int64_t nodes, std::int64_t scalars);
  // Back to the state of construction once the set is empty again: no cached factorisations, the
  // counters as constructed (one factorisation: the empty set) and no updates since it, so that
  // every later set takes the route and the round-off a new matrix would; the storage and scratch
  // grown so far are kept (Simulator's warm-up). Throws gf::Error when the set is not empty.
  void reset_to_empty();

  // The current set in C's order: as added, except that remove() moves the last constraint into
  // the removed one's place when both have as many scalar rows (O(m k) instead of O(m^2) moves).
  const std::vector<Constraint>& constraints() const { return constraints_; }
  std::int64_t scalar_size() const { return m_; }  // m
  // Scalar offset of constraint i in C's rows (constraints()[i] owns rows offset .. offset+size-1).
  std::int64_t offset(std::size_t i) const { return offset_[i]; }
  // C^-1 rhs (m x k).
  Eigen::MatrixXd solve(const Eigen::Ref<const Eigen::MatrixXd>& rhs) const { return inverse() * rhs; }
  Eigen::Block<const Eigen::MatrixXd> inverse() const { return inv_.topLeftCorner(m_, m_); }  // C^-1
  Eigen::Block<const Eigen::MatrixXd> matrix() const { return C_.topLeftCorner(m_, m_); }     // C
  double condition_1() const;  // ||C||_1 ||C^-1||_1, exact (O(m^2))
  const CapacitanceCounters& counters() const { return counters_; }
  // Changes whenever C or C^-1 may have changed (any set, update or restore), for caches of
  // quantities derived from them (SolutionErrorModel).
  std::uint64_t version() const { return version_; }
  std::int64_t cached_bytes() const { return cached_bytes_; }

  // Flops of the ways to reach a set (a multiply-add counts 2, docs/algorithms.md §0).
  static double factor_flops(double m) { return 2.0 * m * m * m; }  // LU (2/3 m^3), inverse from it (4/3 m^3)
  static double update_flops(double m, double k) { return 6.0 * m * m * k; }

 private:
  struct State {
    std::vector<Constraint> constraints;
    Eigen::MatrixXd blocks;   // X = Ξ_SS, 3s x 3s, node order of `constraints`
    Eigen::MatrixXd matrix;   // C, m x m
    Eigen::MatrixXd inverse;  // C^-1, m x m
    std::int64_t bytes() const {
      return (blocks.size() + matrix.size() + inverse.size()) * 8 + static_cast<std::int64_t>(constraints.size()) * 48;
    }
  };
  void validate(const std::vector<Constraint>& set) const;
  void validate_one(const Constraint& c) const;  // c alone: vertex, column, normal
  void refactor_in_place(const std::vector<Constraint>& set);
  void invert_in_place(std::int64_t m);  // inv_ = C^-1 of the active m x m corner; throws if singular
  void recompute_offsets();
  void reserve(std::int64_t nodes, std::int64_t scalars);  // capacity, keeping the active corners
  // C entries of constraints a (rows) and b (columns) from their node block X_ab, into out (k_a x k_b).
  template <class Out>
  void project(const Constraint& a, const Constraint& b, const Eigen::Ref<const Eigen::Matrix3d>& Xab, Out&& out) const;
  void update_column_norms();
  void check_condition(const char* what);
  void store_in_cache();
  void restore(const State& st);
  static std::string key_of(std::vector<Constraint> set);

  const GreensOperator& op_;
  CapacitanceOptions options_;
  std::vector<Constraint> constraints_;
  std::vector<std::int64_t> offset_;
  // Storage with spare capacity: the active parts are the top-left corners (3s x 3s of X, m x m
  // of C and C^-1), so bordering writes in place and nothing is reallocated per update.
  Eigen::MatrixXd X_, C_, inv_;
  std::int64_t s_ = 0, m_ = 0;
  Eigen::VectorXd column_norm_;  // Σ_i |C_ij| per active column (||C||_1 = max), kept per update
  int updates_since_factor_ = 0;
  std::uint64_t version_ = 0;
  CapacitanceCounters counters_;
  // LRU cache: most recent at the front.
  std::list<std::pair<std::string, std::shared_ptr<const State>>> lru_;
  std::unordered_map<std::string, decltype(lru_)::iterator> cache_;
  std::int64_t cached_bytes_ = 0;

  // Scratch (sized by reserve_capacity, or grown as needed without it).
  // The most scalar constraints one bordering or downdating takes (set() splits larger changes):
  // its k x k Schur complement lives on the stack, so updates allocate nothing.
  static constexpr int kMaxBlock = 24;
  using Block = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxBlock, kMaxBlock>;
  mutable std::vector<char> seen_;     // by vertex, all 0 between calls
  std::vector<std::int32_t> current_;  // by vertex: index into constraints_, -1 between calls
  std::vector<char> keep_;
  std::vector<Constraint> additions_, previous_;
  std::vector<std::int32_t> removals_, vertices_, one_row_;
  std::vector<std::size_t> positions_;           // one downdating's constraints (set())
  Eigen::MatrixXd U_, W_, US_, CT_, row_block_;  // bordering / downdating workspace
  std::vector<int> ipiv_;                        // refactoring (dense_lu.h invert_in_place)
  std::vector<double> work_;
  void grow_workspace(std::int64_t rows);  // U_, W_, US_, CT_ for m = rows (no reserve_capacity)
  // One bordering for `count` constraints (validated, at most kMaxBlock scalars together), and one
  // downdating for the constraints at `positions` (distinct, at most kMaxBlock scalars; sorted
  // here): a rank-k update each, O(m^2 k) flops in two passes / one pass over C^-1.
  void border(const Constraint* added, std::size_t count);
  void downdate(std::size_t* positions, std::size_t count);
  std::int64_t capacity_nodes_ = 0, capacity_scalars_ = 0;  // reserve_capacity's, 0: none
  bool restoring_ = false;
  // The last set's node blocks, kept across one set(): a constraint that comes
  // back with another normal (a probe re-aims every contact normal each round) or stays takes its
  // X entries from here instead of the GFs (bit-identical: the same blocks, copied).
  void gather_block(std::int32_t row, std::int32_t column, int level, Eigen::Ref<Eigen::MatrixXd> out);
  bool reuse_ = false;
  Eigen::MatrixXd Xold_;
  std::vector<Constraint> old_;
  std::vector<std::int32_t> old_index_;                    // by vertex: index into old_, -1 between calls
  std::unique_ptr<GreensOperator::ColumnScratch> gather_;  // this matrix's own (thread confinement)
};

}  // namespace gf
