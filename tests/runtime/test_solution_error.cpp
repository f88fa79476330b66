// The error model of solves on thresholded GFs (gf/runtime/solution_error.h) and the near field
// that keeps adjacent constraints solvable (gf/wavelets/near_field.h), on the 642-vertex sphere.
//
// "Right" and "wrong" are measured, not assumed: every case is solved on the thresholded GFs and on
// the dense ones, and the force error between the two is compared with what the model predicted
// and with the threshold the reply uses (3x the GFs' RMS error, eq. 70).
// GCC 12 reports false "may be used uninitialized" warnings inside Eigen's AVX-512 reductions.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <queue>
#include <set>
#include <string>
#include <vector>

#include "formats/sparse_greens_file.h"
#include "gf/core/error.h"
#include "gf/models/compressed_models.h"
#include "gf/runtime/command_language.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/simulator.h"
#include "sphere_models.h"

using namespace gf;

namespace {

const test::SphereModel& sphere() { return test::sphere_model(3); }

const formats::WaveletGreensFile& wavelet() {
  static const formats::WaveletGreensFile w =
      wavelet_transform_model(*sphere().greens, {.scheme = WaveletScheme::lifted_linear});
  return w;
}

// `count` free vertices adjacent on the finest mesh, breadth-first from the highest free vertex.
std::vector<std::int32_t> adjacent_patch(std::size_t count) {
  const MultiresMesh& mm = sphere().mesh.mesh;
  const Support& s = *sphere().mesh.support;
  std::vector<std::set<std::int32_t>> adj(static_cast<std::size_t>(mm.num_vertices()));
  const MatrixX3i& F = mm.faces.back();
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int a = 0; a < 3; ++a) {
      adj[F(f, a)].insert(F(f, (a + 1) % 3));
      adj[F(f, (a + 1) % 3)].insert(F(f, a));
    }
  std::int32_t seed = -1;
  for (std::int32_t v = 0; v < mm.num_vertices(); ++v)
    if (!s.fixed[v] && (seed < 0 || mm.V(v, 2) > mm.V(seed, 2))) seed = v;
  std::vector<std::int32_t> patch;
  std::vector<char> seen(adj.size(), 0);
  std::queue<std::int32_t> q;
  q.push(seed);
  seen[seed] = 1;
  while (!q.empty() && patch.size() < count) {
    const std::int32_t v = q.front();
    q.pop();
    patch.push_back(v);
    for (std::int32_t w : adj[v])
      if (!seen[w] && !s.fixed[w]) {
        seen[w] = 1;
        q.push(w);
      }
  }
  return patch;
}

struct Outcome {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  SolveReport report;
  std::string error;  // the refusal, if any
};

// The patch pushed in along each vertex's normal by 1% of the radius (normal-only constraints, as
// contact), solved on `op`.
Outcome push(const std::shared_ptr<const GreensOperator>& op, const std::vector<std::int32_t>& patch,
             double refuse = SimulatorOptions{}.refuse_predicted_error) {
  SimulatorOptions options;
  options.refuse_predicted_error = refuse;
  Simulator sim(op, options);
  for (std::int32_t v : patch) sim.constrain_normal(v, -0.007);
  Outcome o;
  try {
    o.report = sim.solve();
    o.force = o.report.force;
  } catch (const Error& e) {
    o.error = e.what();
  }
  return o;
}

std::shared_ptr<const GreensOperator> thresholded(double eps, int rings) {
  const formats::SparseGreensFile s = threshold_wavelet_model(wavelet(), {.epsilon = eps, .near_field_rings = rings});
  return std::make_shared<WaveletGreensOperator>(s);
}

}  // namespace

// Dense and untruncated storage are exact: no error model, nothing predicted, nothing flagged.
TEST(SolutionError, ExactGFsPredictNoErrorAndNeverFlag) {
  const auto dense = std::make_shared<DenseGreensOperator>(sphere().greens);
  EXPECT_FALSE(dense->has_error_model());
  const Outcome o = push(dense, adjacent_patch(30));
  ASSERT_TRUE(o.error.empty()) << o.error;
  EXPECT_EQ(o.report.predicted_error, 0.0);
  EXPECT_FALSE(o.report.inaccurate);
}

// ε = 0 keeps every block: the recorded errors are float32 round-off (blocks are stored in float32,
// unit round-off 6e-8, times the transform's modest norm), so the prediction is as small and quiet.
TEST(SolutionError, AtEpsilonZeroTheRecordedErrorsAreRoundOff) {
  const formats::SparseGreensFile s = threshold_wavelet_model(wavelet(), {.epsilon = 0});
  ASSERT_TRUE(s.error_model.present());
  EXPECT_LT(s.error_model.rms_error, 1e-6);
  EXPECT_LT(s.error_model.max_error, 1e-6);
  const Outcome o = push(std::make_shared<WaveletGreensOperator>(s), adjacent_patch(30));
  ASSERT_TRUE(o.error.empty()) << o.error;
  EXPECT_LT(o.report.predicted_error, 1e-5);
  EXPECT_FALSE(o.report.inaccurate);
}

// The recorded RMS and MAX errors are eq. 70-71 of the stored blocks: the same as gf-stats
// --against computes from the dense GFs (round-off apart: one is reconstructed from the float64
// wavelet columns, the other read as the dense float64 GFs).
TEST(SolutionError, TheRecordedErrorsAreThoseAgainstTheDenseGFs) {
  for (double eps : {0.02, 0.2}) {
    const formats::SparseGreensFile s = threshold_wavelet_model(wavelet(), {.epsilon = eps});
    const DomainWavelets W = formats::domain_wavelets(s);
    const GreensFigures g = compare_with_dense(W, s.sparse, sphere().greens->xi,
                                               free_columns(s.greens.column_vertices, *s.greens.mesh.support));
    EXPECT_NEAR(s.error_model.rms_error, g.free_free.rms_error, 1e-9 * g.free_free.rms_error + 1e-12) << eps;
    EXPECT_NEAR(s.error_model.max_error, g.free_free.max_error, 1e-9 * g.free_free.max_error + 1e-12) << eps;
  }
}

// The near field keeps every free-row block within its rings, exactly as the untruncated wavelet
// column holds it (rounded to float32), and only adds blocks.
TEST(NearField, KeepsEveryBlockWithinItsRings) {
  const formats::WaveletGreensFile& w = wavelet();
  const formats::SparseGreensFile bare = threshold_wavelet_model(w, {.epsilon = 0.5, .near_field_rings = 0});
  const formats::SparseGreensFile near = threshold_wavelet_model(w, {.epsilon = 0.5, .near_field_rings = 2});
  EXPECT_GT(near.error_model.near_field_blocks, 0);
  EXPECT_EQ(near.sparse.free.nnz(), bare.sparse.free.nnz() + near.error_model.near_field_blocks);
  EXPECT_EQ(near.sparse.fixed.nnz(), bare.sparse.fixed.nnz());
  const DomainWavelets W = formats::domain_wavelets(w);
  for (std::int64_t j = 0; j < near.sparse.free.block_cols(); j += 37) {
    const std::vector<std::int32_t> rows =
        near_field_rows(w.greens.mesh.mesh, W.free(), w.greens.column_vertices[static_cast<std::size_t>(j)], 2);
    EXPECT_GE(rows.size(), 7u);  // the vertex and at least its first ring
    const SparseBlockColumns& S = near.sparse.free;
    for (std::int32_t i : rows) {
      const auto begin = S.row.begin() + S.col_ptr[j], end = S.row.begin() + S.col_ptr[j + 1];
      const auto it = std::lower_bound(begin, end, i);
      ASSERT_TRUE(it != end && *it == i) << "column " << j << " lacks near row " << i;
      const Eigen::Matrix3d b = S.block(it - S.row.begin());
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          EXPECT_EQ(b(r, c), static_cast<double>(static_cast<float>(w.greens.xi(3 * i + r, 3 * j + c))));
    }
  }
  EXPECT_LE(near.error_model.rms_error, bare.error_model.rms_error);
}

// Firing and quiet, measured. The wrong case: ε = 0.5 without the near field, 10 adjacent normal
// constraints: the GFs cannot tell the vertices apart. By default the solve is refused with the
// error model's reason; with the refusal off it is solved, its force is wrong by more than 3x the
// GFs' RMS error, and the report says inaccurate. The right case: ε = 0.02 with the near field and
// 40 adjacent constraints: the force is within 3x the RMS error of the dense solve, and quiet.
TEST(SolutionError, FlagsTheWrongAnswerAndStaysQuietOnTheRightOne) {
  const auto dense = std::make_shared<DenseGreensOperator>(sphere().greens);
  {
    const std::vector<std::int32_t> patch = adjacent_patch(10);
    const Outcome exact = push(dense, patch);
    const auto op = thresholded(0.5, 0);
    const Outcome refused = push(op, patch);
    EXPECT_NE(refused.error.find("predicts a force error"), std::string::npos) << refused.error;
    const Outcome o = push(op, patch, 0.0);
    ASSERT_TRUE(o.error.empty()) << o.error;
    const double truth = (o.force - exact.force).norm() / exact.force.norm(), rms = op->threshold_rms_error();
    std::printf("[ figures  ] wrong: RMS %.3g, force error %.3g, predicted %.3g\n", rms, truth,
                o.report.predicted_error);
    EXPECT_GT(truth, 3 * rms) << "the case lost its point";
    EXPECT_TRUE(o.report.inaccurate);
  }
  {
    const std::vector<std::int32_t> patch = adjacent_patch(40);
    const Outcome exact = push(dense, patch);
    const auto op = thresholded(0.02, 2);
    const Outcome o = push(op, patch);
    ASSERT_TRUE(o.error.empty()) << o.error;
    const double truth = (o.force - exact.force).norm() / exact.force.norm(), rms = op->threshold_rms_error();
    std::printf("[ figures  ] right: RMS %.3g, force error %.3g, predicted %.3g\n", rms, truth,
                o.report.predicted_error);
    EXPECT_LT(truth, 3 * rms);
    EXPECT_FALSE(o.report.inaccurate);
    EXPECT_GT(o.report.predicted_error, 0.0);
  }
}

// Through the stream: the refusal is an `error` reply naming the error model, the session goes on,
// and a solve on fewer constraints is answered.
TEST(SolutionError, TheStreamRefusesAnUnresolvableSetAndGoesOn) {
  const auto op = thresholded(0.5, 0);
  Simulator sim(op);
  CommandInterpreter interp(sim);
  std::string reply;
  std::int64_t line = 0;
  const std::vector<std::int32_t> patch = adjacent_patch(10);
  for (std::int32_t v : patch) interp.execute_line("normal " + std::to_string(v) + " -0.007", ++line, reply);
  reply.clear();
  interp.execute_line("solve", ++line, reply);
  EXPECT_EQ(reply.rfind("error", 0), 0u) << reply;
  EXPECT_NE(reply.find("predicts a force error"), std::string::npos) << reply;
  for (std::size_t i = 1; i < patch.size(); ++i)
    interp.execute_line("release " + std::to_string(patch[i]), ++line, reply);
  reply.clear();
  interp.execute_line("solve", ++line, reply);
  EXPECT_EQ(reply.rfind("ok force", 0), 0u) << reply;
}

// A refused solve leaves nothing behind: a traction applied afterwards on a vertex of the refused set
// acts in full, as on a simulator that never saw the refusal (the refusal once left that vertex
// marked as constrained, so its traction lost its normal part).
TEST(SolutionError, ARefusedSolveLeavesNoConstraintBehind) {
  const auto op = thresholded(0.5, 0);
  const std::vector<std::int32_t> patch = adjacent_patch(10);
  const Eigen::Vector3d traction(0.3, -0.2, -1.0);
  Simulator sim(op);
  for (std::int32_t v : patch) sim.constrain_normal(v, -0.007);
  EXPECT_THROW(sim.solve(), Error);
  for (std::size_t i = 1; i < patch.size(); ++i) sim.release(patch[i]);
  sim.set_traction(patch[1], traction);
  const SolveReport after = sim.solve();

  Simulator fresh(op);
  fresh.constrain_normal(patch[0], -0.007);
  fresh.set_traction(patch[1], traction);
  const SolveReport expected = fresh.solve();
  EXPECT_LT((after.force - expected.force).norm(), 1e-12 * expected.force.norm())
      << after.force.transpose() << " against " << expected.force.transpose();
}

// The word itself: `inaccurate E` ends the reply of a solve the model flags (refusal off).
TEST(SolutionError, TheSolveReplyCarriesTheWord) {
  SimulatorOptions options;
  options.refuse_predicted_error = 0;
  Simulator sim(thresholded(0.5, 0), options);
  CommandInterpreter interp(sim);
  std::string reply;
  std::int64_t line = 0;
  for (std::int32_t v : adjacent_patch(10))
    interp.execute_line("normal " + std::to_string(v) + " -0.007", ++line, reply);
  reply.clear();
  interp.execute_line("solve", ++line, reply);
  EXPECT_NE(reply.find(" inaccurate "), std::string::npos) << reply;
}

// Bad input: a negative near field is a usage error.
TEST(NearField, ANegativeRingCountIsAUsageError) {
  EXPECT_THROW(threshold_wavelet_model(wavelet(), {.epsilon = 0.05, .near_field_rings = -1}), UsageError);
}
