// The field accumulator alone (temporal coherence, paper eq. 11-12): after any sequence of
// syncs, the kept sum equals a plain sum of the current terms, on dense and on wavelet storage;
// it adds only what changed, and its rebuild rule clears the sum after 4 |terms| + 64 additions.
#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <vector>

#include "formats/greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/bem/bem_greens_functions.h"
#include "gf/core/error.h"
#include "gf/mesh/loop_subdivide.h"
#include "gf/mesh/shapes.h"
#include "gf/models/compressed_models.h"
#include "gf/runtime/field_accumulator.h"
#include "gf/runtime/greens_operator.h"
#include "sphere_models.h"

using namespace gf;

namespace {

struct Model {
  std::shared_ptr<formats::GreensFile> greens;
  std::shared_ptr<const DenseGreensOperator> dense;
  std::shared_ptr<const WaveletGreensOperator> wavelet;
};

const Model& small_model() {  // the icosphere at level 2 (162 vertices), its lowest fifth fixed
  static const Model m = [] {
    Model out;
    out.greens = test::sphere_model(2, {3.0, 0.28}).greens;
    out.dense = std::make_shared<DenseGreensOperator>(out.greens);
    out.wavelet = std::make_shared<WaveletGreensOperator>(
        wavelet_transform_model(*out.greens, {.scheme = WaveletScheme::lifted_linear}));
    return out;
  }();
  return m;
}

// The plain sum: every term added once to a fresh accumulator, in E-scaled units.
Eigen::MatrixXd plain_sum(const GreensOperator& op, const std::vector<FieldTerm>& terms, const Eigen::Vector3d& body) {
  std::unique_ptr<GreensAccumulator> acc = op.accumulator();
  const double E = op.youngs_modulus();
  for (const FieldTerm& t : terms) acc->add(t.vertex, t.w / E, t.level);
  if (body.squaredNorm() > 0) acc->add_body_force(body / E);
  Eigen::MatrixXd out(op.num_vertices(), 3);
  acc->all(out);
  return out;
}

Eigen::MatrixXd all_of(FieldAccumulator& acc, const GreensOperator& op) {
  Eigen::MatrixXd out(op.num_vertices(), 3);
  acc.all(out);
  return out;
}

double relative(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

// A term set that changes from step to step: some weights kept, some changed, some dropped, new
// ones, and a repeated column now and then.
std::vector<FieldTerm> random_terms(const GreensOperator& op, std::mt19937& rng, std::vector<FieldTerm> previous) {
  const std::vector<std::int32_t> free = op.support().free_domain();
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<FieldTerm> next;
  for (const FieldTerm& t : previous) {
    const double r = 0.5 * (u(rng) + 1);
    if (r < 0.2) continue;  // dropped
    next.push_back(r < 0.5 ? FieldTerm{t.vertex, t.level, Eigen::Vector3d(u(rng), u(rng), u(rng))}
                           : t);  // changed or kept
  }
  const int fresh = 1 + static_cast<int>(rng() % 6);
  for (int i = 0; i < fresh; ++i)
    next.push_back(FieldTerm{free[rng() % free.size()], op.top_level(), Eigen::Vector3d(u(rng), u(rng), u(rng))});
  if (!next.empty() && rng() % 3 == 0) next.push_back(next.front());  // a column twice: the weights add
  return next;
}

void check_against_plain_sum(const GreensOperator& op, std::shared_ptr<const GreensOperator> shared) {
  FieldAccumulator acc(std::move(shared));
  std::mt19937 rng(11);
  std::vector<FieldTerm> terms;
  Eigen::Vector3d body = Eigen::Vector3d::Zero();
  for (int step = 0; step < 60; ++step) {
    terms = random_terms(op, rng, terms);
    if (step % 4 == 1) body = Eigen::Vector3d(0.01 * step, -0.02, -0.3);
    if (step % 9 == 8) body.setZero();
    acc.sync(terms, body);
    const Eigen::MatrixXd expected = plain_sum(op, terms, body);
    EXPECT_LT(relative(all_of(acc, op), expected), 1e-12) << "step " << step;
    for (std::int32_t v : {0, 17, 100, 161})
      EXPECT_LT((acc.row(v) - expected.row(v).transpose()).norm(), 1e-12 * expected.norm()) << v;
  }
  EXPECT_GT(acc.rebuilds(), 0);  // 60 steps of up to a dozen changes pass the rule's bound at least once
}

}  // namespace

TEST(FieldAccumulator, EqualsAPlainSumOnDenseStorage) {
  check_against_plain_sum(*small_model().dense, small_model().dense);
}

TEST(FieldAccumulator, EqualsAPlainSumOnWaveletStorage) {
  check_against_plain_sum(*small_model().wavelet, small_model().wavelet);
}

// Unchanged terms cost nothing; a changed weight, a dropped term, a new one and a new body force
// cost one addition each.
TEST(FieldAccumulator, AddsOnlyWhatChanged) {
  const Model& m = small_model();
  const std::vector<std::int32_t> free = m.dense->support().free_domain();
  const int top = m.dense->top_level();
  FieldAccumulator acc(m.dense);
  std::vector<FieldTerm> terms = {{free[0], top, Eigen::Vector3d(1, 0, 0)}, {free[5], top, Eigen::Vector3d(0, 1, 0)}};
  acc.sync(terms, Eigen::Vector3d::Zero());
  EXPECT_EQ(acc.additions(), 2);
  EXPECT_EQ(acc.columns(), 2u);
  acc.sync(terms, Eigen::Vector3d::Zero());
  EXPECT_EQ(acc.additions(), 2);
  terms[1].w = Eigen::Vector3d(0, 2, 0);
  acc.sync(terms, Eigen::Vector3d::Zero());
  EXPECT_EQ(acc.additions(), 3);
  terms.erase(terms.begin());
  acc.sync(terms, Eigen::Vector3d::Zero());
  EXPECT_EQ(acc.additions(), 4);
  EXPECT_EQ(acc.columns(), 1u);
  terms.push_back({free[9], top, Eigen::Vector3d(0, 0, 1)});
  acc.sync(terms, Eigen::Vector3d(0, 0, -1));
  EXPECT_EQ(acc.additions(), 6);
  acc.sync(terms, Eigen::Vector3d(0, 0, -1));
  EXPECT_EQ(acc.additions(), 6);
  EXPECT_EQ(acc.rebuilds(), 0);
  EXPECT_LT(relative(all_of(acc, *m.dense), plain_sum(*m.dense, terms, Eigen::Vector3d(0, 0, -1))), 1e-13);
}

// One term whose weight changes at every sync: one addition each, until the additions exceed
// 4 * 1 + 64 = 68; the next sync then starts again from a clean sum.
TEST(FieldAccumulator, RebuildsAfterManyIncrementalAdditions) {
  const Model& m = small_model();
  const std::int32_t v = m.dense->support().free_domain()[3];
  FieldAccumulator acc(m.dense);
  std::vector<FieldTerm> terms = {{v, m.dense->top_level(), Eigen::Vector3d::Zero()}};
  for (int step = 1; step <= 69; ++step) {
    terms[0].w = Eigen::Vector3d(step, 0, 0);
    acc.sync(terms, Eigen::Vector3d::Zero());
  }
  EXPECT_EQ(acc.additions(), 69);
  EXPECT_EQ(acc.rebuilds(), 0);
  terms[0].w = Eigen::Vector3d(70, 0, 0);
  acc.sync(terms, Eigen::Vector3d::Zero());
  EXPECT_EQ(acc.rebuilds(), 1);
  EXPECT_EQ(acc.additions(), 1);
  EXPECT_LT(relative(all_of(acc, *m.dense), plain_sum(*m.dense, terms, Eigen::Vector3d::Zero())), 1e-15);
}

// Two sums sharing one scratch (as the simulator's do) stay independent.
TEST(FieldAccumulator, SumsSharingAScratchStayIndependent) {
  const Model& m = small_model();
  auto scratch = std::make_shared<FieldAccumulator::Scratch>();
  FieldAccumulator a(m.dense, scratch), b(m.dense, scratch);
  std::mt19937 rng(5);
  std::vector<FieldTerm> ta, tb;
  for (int step = 0; step < 20; ++step) {
    ta = random_terms(*m.dense, rng, ta);
    tb = random_terms(*m.dense, rng, tb);
    a.sync(ta, Eigen::Vector3d::Zero());
    b.sync(tb, Eigen::Vector3d(0, 0, -0.1));
    EXPECT_LT(relative(all_of(a, *m.dense), plain_sum(*m.dense, ta, Eigen::Vector3d::Zero())), 1e-12);
    EXPECT_LT(relative(all_of(b, *m.dense), plain_sum(*m.dense, tb, Eigen::Vector3d(0, 0, -0.1))), 1e-12);
  }
}

// A column the model does not store is the accumulator's gf::Error.
TEST(FieldAccumulator, ThrowsForATermWithoutAColumn) {
  const Model& m = small_model();
  const std::int32_t fixed = m.dense->support().fixed_domain().front();
  FieldAccumulator acc(m.dense);
  EXPECT_THROW(acc.sync({{fixed, m.dense->top_level(), Eigen::Vector3d(1, 0, 0)}}, Eigen::Vector3d::Zero()), Error);
}
