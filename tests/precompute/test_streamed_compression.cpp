// The streamed compression (gf/precompute/precompute.h precompute_compressed): the compressed model
// written without the dense GFs equals, bit for bit, what precompute() | wavelet_transform_model() |
// threshold_wavelet_model() make of the same mesh (the pipeline's files are float64), for either
// selection rule, quantized or not, in any batch size; and its refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "error_message.h"
#include "formats/greens_file.h"
#include "formats/hdf5_file.h"
#include "formats/mesh_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/core/error.h"
#include "gf/models/compressed_models.h"
#include "gf/models/hierarchical_model.h"
#include "gf/precompute/compressed_part.h"
#include "gf/precompute/precompute.h"
#include "gf/studies/model_stats.h"
#include "sphere_models.h"

using namespace gf;

namespace {

formats::MeshFile sphere_mesh() { return formats::read_mesh_file(test::sphere_mesh_file(2)); }

PrecomputeOptions quiet_options() {
  PrecomputeOptions o;
  o.name = "sphere";
  return o;
}

formats::SparseGreensFile pipeline(WaveletScheme scheme, const SparseModelOptions& sparse) {
  PrecomputeResult dense = precompute(sphere_mesh(), quiet_options());
  const formats::WaveletGreensFile w = wavelet_transform_model(std::move(dense.greens), {.scheme = scheme});
  return threshold_wavelet_model(w, sparse);
}

formats::SparseGreensFile streamed(WaveletScheme scheme, const SparseModelOptions& sparse, std::int64_t batch) {
  StreamedCompressionOptions c;
  c.model.scheme = scheme;
  c.model.sparse = sparse;
  c.model.scratch_directory = test::scratch_dir();
  c.model.read_batch = 11;
  c.batch_columns = batch;
  return precompute_compressed(sphere_mesh(), quiet_options(), c).sparse;
}

void expect_same_blocks(const SparseBlockColumns& a, const SparseBlockColumns& b) {
  EXPECT_EQ(a.block_rows, b.block_rows);
  EXPECT_EQ(a.col_ptr, b.col_ptr);
  EXPECT_EQ(a.row, b.row);
  EXPECT_EQ(a.blocks, b.blocks);
}

void expect_same_model(const formats::SparseGreensFile& a, const formats::SparseGreensFile& b) {
  EXPECT_EQ(a.scheme, b.scheme);
  EXPECT_EQ(a.sparse.selection, b.sparse.selection);
  EXPECT_EQ(a.sparse.epsilon, b.sparse.epsilon);
  EXPECT_EQ(a.sparse.rms_target, b.sparse.rms_target);
  expect_same_blocks(a.sparse.free, b.sparse.free);
  expect_same_blocks(a.sparse.fixed, b.sparse.fixed);
  EXPECT_EQ(a.sparse.free_stats.kept, b.sparse.free_stats.kept);
  EXPECT_EQ(a.sparse.free_stats.total, b.sparse.free_stats.total);
  EXPECT_EQ(a.sparse.fixed_stats.kept, b.sparse.fixed_stats.kept);
  EXPECT_EQ(a.quantize_bits, b.quantize_bits);
  if (a.quantize_bits) {
    EXPECT_EQ(a.quantized.free.values, b.quantized.free.values);
    EXPECT_EQ(a.quantized.free.scale, b.quantized.free.scale);
    EXPECT_EQ(a.quantized.fixed.values, b.quantized.fixed.values);
  }
  EXPECT_TRUE((a.error_model.column_error.array() == b.error_model.column_error.array()).all());
  EXPECT_EQ(a.error_model.rms_error, b.error_model.rms_error);
  EXPECT_EQ(a.error_model.max_error, b.error_model.max_error);
  EXPECT_EQ(a.error_model.near_field_blocks, b.error_model.near_field_blocks);
  EXPECT_EQ(a.counts.free_free.kept_blocks, b.counts.free_free.kept_blocks);
  EXPECT_TRUE((a.greens.body_force.array() == b.greens.body_force.array()).all());
  EXPECT_EQ(a.greens.column_vertices, b.greens.column_vertices);
  EXPECT_EQ(a.greens.row_vertices, b.greens.row_vertices);
  // dgecon's estimate can differ in its last bits between the first LAPACK calls of a process and
  // later ones (seen here, where the pipeline's run comes first); the tools make one per process.
  EXPECT_NEAR(a.greens.rcond_1, b.greens.rcond_1, 1e-12 * a.greens.rcond_1);
  EXPECT_EQ(a.greens.rim_change, b.greens.rim_change);  // rounded to 3 digits in both
  EXPECT_EQ(a.greens.discretisation, b.greens.discretisation);
  ASSERT_EQ(a.greens.error_estimate.has_value(), b.greens.error_estimate.has_value());
  if (a.greens.error_estimate) {
    EXPECT_EQ(a.greens.error_estimate->free_free, b.greens.error_estimate->free_free);
  }
  EXPECT_EQ(b.greens.xi.size(), 0);
  EXPECT_EQ(b.greens.responses.size(), 0);
}

}  // namespace

TEST(StreamedCompression, PaperRuleEqualsThePipelineBitForBitInAnyBatches) {
  const SparseModelOptions paper{.selection = Selection::paper, .epsilon = 0.05};
  const formats::SparseGreensFile expect = pipeline(WaveletScheme::lifted_linear, paper);
  for (std::int64_t batch : {1, 6, 1000}) {
    SCOPED_TRACE(batch);
    expect_same_model(expect, streamed(WaveletScheme::lifted_linear, paper, batch));
  }
}

TEST(StreamedCompression, BudgetEqualsThePipelineBitForBitThroughItsScratchFile) {
  const SparseModelOptions budget{.selection = Selection::budget, .rms_target = 0.05};
  const formats::SparseGreensFile expect = pipeline(WaveletScheme::lifted_linear, budget);
  EXPECT_GT(expect.sparse.epsilon, 0);
  for (std::int64_t batch : {7, 1000}) {
    SCOPED_TRACE(batch);
    expect_same_model(expect, streamed(WaveletScheme::lifted_linear, budget, batch));
  }
}

TEST(StreamedCompression, QuantizedButterflyModelsEqualThePipelineToo) {
  const SparseModelOptions q{.selection = Selection::budget, .rms_target = 0.02, .quantize_bits = 8};
  expect_same_model(pipeline(WaveletScheme::lifted_butterfly, q), streamed(WaveletScheme::lifted_butterfly, q, 9));
  const SparseModelOptions p{.selection = Selection::paper, .epsilon = 0.2, .quantize_bits = 16, .near_field_rings = 0};
  expect_same_model(pipeline(WaveletScheme::linear, p), streamed(WaveletScheme::linear, p, 13));
}

TEST(StreamedCompression, RefusesWhatItCannotStreamNamingWhy) {
  StreamedCompressionOptions c;
  c.model.sparse = {.selection = Selection::paper, .epsilon = 0.05};
  c.batch_columns = 0;
  EXPECT_NE(test::error_message([&] {
              precompute_compressed(sphere_mesh(), quiet_options(), c);
            }).find("at least one GF block column"),
            std::string::npos);
  c.batch_columns = 16;
  PrecomputeOptions fem = quiet_options();
  fem.method = PrecomputeMethod::fem;
  EXPECT_NE(test::error_message([&] { precompute_compressed(sphere_mesh(), fem, c); }).find("BEM only"),
            std::string::npos);
  PrecomputeOptions level = quiet_options();
  level.level = 1;
  EXPECT_NE(test::error_message([&] { precompute_compressed(sphere_mesh(), level, c); }).find("--level 1"),
            std::string::npos);
  c.model.sparse = {.selection = Selection::budget, .rms_target = 0.05};
  c.model.scratch_directory = test::scratch("no_such_directory");
  EXPECT_NE(test::error_message([&] {
              precompute_compressed(sphere_mesh(), quiet_options(), c);
            }).find(c.model.scratch_directory),
            std::string::npos);
  c.model.scratch_directory = test::scratch_dir();
  c.model.sparse.rms_target = 1.5;
  EXPECT_THROW(precompute_compressed(sphere_mesh(), quiet_options(), c), UsageError);
}

namespace {
formats::HierGreensFile hierarchy_pipeline(const HierarchicalModelOptions& options) {
  return build_hierarchical_model(precompute(sphere_mesh(), quiet_options()).greens, "sphere", options);
}
formats::HierGreensFile hierarchy_streamed(const SparseModelOptions& sparse, HierarchicalFilter filter,
                                           std::int64_t batch) {
  StreamedCompressionOptions c;
  c.model.sparse = sparse;
  c.model.scratch_directory = test::scratch_dir();
  c.batch_columns = batch;
  PrecomputeOptions o = quiet_options();
  o.filter = filter;
  return precompute_compressed_hierarchy(sphere_mesh(), o, c).hierarchy;
}
}  // namespace

// The hierarchy streamed level by level equals gf-hier's of the dense GFs: the finest level bit for
// bit; the coarser ones (solved directly from their traction fields, not coarsened: equal to about
// 1e-9, tests/tools/test_gf_hier.cpp) keep the same blocks under the paper's rule, with values equal
// to float32 round-off.
TEST(StreamedCompression, HierarchyEqualsGfHierOfTheDenseGfs) {
  for (HierarchicalFilter filter : {HierarchicalFilter::linear, HierarchicalFilter::butterfly}) {
    SCOPED_TRACE(to_string(filter));
    const formats::HierGreensFile a =
        hierarchy_pipeline({.filter = filter, .selection = Selection::paper, .epsilon = 0.05});
    const formats::HierGreensFile b = hierarchy_streamed(
        {.selection = Selection::paper, .epsilon = 0.05, .near_field_rings = 4}, filter, 5);  // rings: not used
    ASSERT_EQ(a.levels.size(), b.levels.size());
    EXPECT_EQ(a.top_level, b.top_level);
    EXPECT_EQ(a.filter, b.filter);
    EXPECT_EQ(a.epsilon, b.epsilon);
    for (std::size_t l = 0; l < a.levels.size(); ++l) {
      SCOPED_TRACE(l);
      const formats::HierLevel &x = a.levels[l], &y = b.levels[l];
      EXPECT_EQ(x.column_vertices, y.column_vertices);
      EXPECT_TRUE(((x.phi_integral - y.phi_integral).array().abs() <= 1e-15).all());
      EXPECT_EQ(x.sparse.free.col_ptr, y.sparse.free.col_ptr);
      EXPECT_EQ(x.sparse.free.row, y.sparse.free.row);
      EXPECT_EQ(x.sparse.fixed.row, y.sparse.fixed.row);
      EXPECT_EQ(x.counts.free_free.kept_blocks, y.counts.free_free.kept_blocks);
      ASSERT_EQ(x.sparse.free.blocks.size(), y.sparse.free.blocks.size());
      float worst = 0, largest = 0;
      for (std::size_t q = 0; q < x.sparse.free.blocks.size(); ++q) {
        worst = std::max(worst, std::abs(x.sparse.free.blocks[q] - y.sparse.free.blocks[q]));
        largest = std::max(largest, std::abs(x.sparse.free.blocks[q]));
      }
      EXPECT_LE(worst, 1e-6f * largest);
      if (l + 1 == a.levels.size()) expect_same_blocks(x.sparse.free, y.sparse.free);  // level L: the same solves
    }
    EXPECT_TRUE(
        ((a.greens.body_force - b.greens.body_force).array().abs() <= 1e-12 * a.greens.body_force.cwiseAbs().maxCoeff())
            .all());
    EXPECT_EQ(a.greens.column_vertices, b.greens.column_vertices);
    EXPECT_EQ(a.greens.level, b.greens.level);
  }
}

// Under the budget each level meets its RMS target against the dense GFs (the same check as
// gf-hier's, eq. 70 within [0.98 R, R] up to float32 storage: 1e-5), with as many blocks as gf-hier's
// within 2% (their cuts come from the same search on columns equal to 1e-9).
TEST(StreamedCompression, HierarchyUnderTheBudgetMeetsEveryLevelsTarget) {
  const double R = 0.05;
  const formats::HierGreensFile a =
      hierarchy_pipeline({.filter = HierarchicalFilter::linear, .selection = Selection::budget, .rms_target = R});
  const formats::HierGreensFile b =
      hierarchy_streamed({.selection = Selection::budget, .rms_target = R}, HierarchicalFilter::linear, 8);
  const formats::GreensFile dense = precompute(sphere_mesh(), quiet_options()).greens;
  const std::vector<GreensFigures> fa = hierarchy_figures(a, &dense, "dense"),
                                   fb = hierarchy_figures(b, &dense, "dense");
  ASSERT_EQ(fa.size(), fb.size());
  for (std::size_t l = 0; l < fa.size(); ++l) {
    SCOPED_TRACE(l);
    EXPECT_LE(fb[l].free_free.rms_error, R * (1 + 1e-5));
    EXPECT_GE(fb[l].free_free.rms_error, 0.98 * R * (1 - 1e-5));
    EXPECT_NEAR(static_cast<double>(fb[l].free_free.kept_blocks), static_cast<double>(fa[l].free_free.kept_blocks),
                0.02 * static_cast<double>(fa[l].free_free.kept_blocks));
  }
}

// --sample-errors: the errors measured on the columns the run solves are gf-stats --sample's against
// the dense GFs of the same model (the same draw, the same columns to the bit: the figures are equal),
// and every column sampled is the exact figure.
TEST(StreamedCompression, SampledErrorsEqualGfStatsSampleAgainstTheDenseGfs) {
  const std::string dense_path = test::scratch("streamed_sample.greens.h5");
  formats::write_greens_file(dense_path, precompute(sphere_mesh(), quiet_options()).greens, {});
  const h5::Reader dense(dense_path);
  StreamedCompressionOptions c;
  c.model.sparse = {.selection = Selection::paper, .epsilon = 0.05};
  c.batch_columns = 7;  // drawn columns fall in several batches
  for (std::int64_t k : {25, 100000}) {
    SCOPED_TRACE(k);
    c.sample_columns = k;
    c.sample_seed = 4;
    const CompressedPrecomputeResult r = precompute_compressed(sphere_mesh(), quiet_options(), c);
    ASSERT_TRUE(r.sampled.has_value());
    const SampledErrors expect = sample_errors(r.sparse, dense, k, 4);
    EXPECT_EQ(r.sampled->columns, expect.columns);
    EXPECT_EQ(r.sampled->population, expect.population);
    EXPECT_EQ(r.sampled->rms_error, expect.rms_error);
    EXPECT_EQ(r.sampled->rms_low, expect.rms_low);
    EXPECT_EQ(r.sampled->rms_high, expect.rms_high);
    EXPECT_EQ(r.sampled->max_error, expect.max_error);
    if (k > expect.population) {  // the whole population: the model's own measured errors
      EXPECT_EQ(r.sampled->columns, r.sampled->population);
      EXPECT_NEAR(r.sampled->rms_error, r.sparse.error_model.rms_error, 1e-12);
      EXPECT_NEAR(r.sampled->max_error, r.sparse.error_model.max_error, 1e-12);
      EXPECT_EQ(r.sampled->rms_low, r.sampled->rms_high);
    }
  }
  c.sample_columns = 0;
  EXPECT_FALSE(precompute_compressed(sphere_mesh(), quiet_options(), c).sampled.has_value());
  c.sample_columns = -1;
  EXPECT_NE(test::error_message([&] { precompute_compressed(sphere_mesh(), quiet_options(), c); }).find("sample"),
            std::string::npos);
}

// --hierarchy --finest-output: one factorisation, one set of solves, both models. The finest model
// equals precompute_compressed()'s bit for bit, and the hierarchy is the one made without it.
TEST(StreamedCompression, HierarchyAlsoGivesTheFinestModelOfTheSameSolves) {
  StreamedCompressionOptions c;
  c.model.sparse = {.selection = Selection::paper, .epsilon = 0.05};
  c.batch_columns = 6;
  const formats::SparseGreensFile alone = precompute_compressed(sphere_mesh(), quiet_options(), c).sparse;
  const formats::HierGreensFile hierarchy =
      precompute_compressed_hierarchy(sphere_mesh(), quiet_options(), c).hierarchy;
  c.finest_model = true;
  c.sample_columns = 10;
  const CompressedHierarchyResult both = precompute_compressed_hierarchy(sphere_mesh(), quiet_options(), c);
  ASSERT_TRUE(both.finest.has_value());
  expect_same_model(alone, both.finest->sparse);
  ASSERT_TRUE(both.finest->sampled.has_value());
  EXPECT_EQ(both.finest->sampled->columns, 10);
  EXPECT_GT(both.finest->sampled->rms_error, 0);
  ASSERT_EQ(hierarchy.levels.size(), both.hierarchy.levels.size());
  for (std::size_t l = 0; l < hierarchy.levels.size(); ++l) {
    SCOPED_TRACE(l);
    expect_same_blocks(hierarchy.levels[l].sparse.free, both.hierarchy.levels[l].sparse.free);
    expect_same_blocks(hierarchy.levels[l].sparse.fixed, both.hierarchy.levels[l].sparse.fixed);
  }
  EXPECT_TRUE((hierarchy.greens.body_force.array() == both.hierarchy.greens.body_force.array()).all());
  c.finest_model = false;  // a sample measures the finest model: refused without it
  EXPECT_NE(test::error_message([&] {
              precompute_compressed_hierarchy(sphere_mesh(), quiet_options(), c);
            }).find("finest level"),
            std::string::npos);
}

// A run shared among processes (gf-precompute under mpirun): each rank solves and compresses its own
// contiguous block columns, rank 0 absorbs the others' parts in order. Here the ranks run one after
// another in this process, the parts handed over as the bytes an MPI message carries (encode_part):
// the model is the one-process run's, bit for bit, quantized or not, with ranks that have no columns
// at all; its sampled errors too.
TEST(StreamedCompression, ColumnsSharedAmongRanksGiveTheOneProcessModelBitForBit) {
  for (const SparseModelOptions& sparse :
       {SparseModelOptions{.selection = Selection::paper, .epsilon = 0.05},
        SparseModelOptions{.selection = Selection::paper, .epsilon = 0.1, .quantize_bits = 8}}) {
    StreamedCompressionOptions c;
    c.model.sparse = sparse;
    c.batch_columns = 9;
    c.sample_columns = 12;
    const CompressedPrecomputeResult one = precompute_compressed(sphere_mesh(), quiet_options(), c);
    const Eigen::Index columns = one.sparse.sparse.free.block_cols();
    for (int ranks : {2, 3, static_cast<int>(columns) + 2}) {
      SCOPED_TRACE(ranks);
      std::vector<std::vector<std::byte>> parts(static_cast<std::size_t>(ranks));
      for (int r = ranks - 1; r >= 0; --r) {
        ProcessShare share;
        share.rank = r;
        share.ranks = ranks;
        share.send = [&](CompressedPart&& p) { parts[static_cast<std::size_t>(r)] = encode_part(p); };
        share.receive = [&](int from) { return decode_part(parts[static_cast<std::size_t>(from)], "rank"); };
        c.share = &share;
        CompressedPrecomputeResult shared = precompute_compressed(sphere_mesh(), quiet_options(), c);
        c.share = nullptr;
        if (r > 0) {
          const ColumnRange range = share_of(columns, r, ranks, c.batch_columns);
          const CompressedPart part = decode_part(parts[static_cast<std::size_t>(r)], "rank");
          EXPECT_EQ(part.model.first, range.first);
          EXPECT_EQ(part.model.count, range.count);
          EXPECT_EQ(part.solves.solved_columns, range.count);
          continue;
        }
        expect_same_model(one.sparse, shared.sparse);
        ASSERT_TRUE(shared.sampled.has_value());
        EXPECT_EQ(shared.sampled->rms_error, one.sampled->rms_error);
        EXPECT_EQ(shared.sampled->max_error, one.sampled->max_error);
        EXPECT_EQ(shared.sampled->columns, one.sampled->columns);
      }
    }
  }
}

// The hierarchy shared among ranks (each sends level L, the finest model, levels L - 1 .. 0 and its
// solves, in that order): every level, the finest model and its sampled errors are the one-process
// run's, bit for bit.
TEST(StreamedCompression, HierarchySharedAmongRanksGivesTheOneProcessModelsBitForBit) {
  StreamedCompressionOptions c;
  c.model.sparse = {.selection = Selection::paper, .epsilon = 0.05};
  c.batch_columns = 8;
  c.finest_model = true;
  c.sample_columns = 10;
  const CompressedHierarchyResult one = precompute_compressed_hierarchy(sphere_mesh(), quiet_options(), c);
  for (int ranks : {2, 3}) {
    SCOPED_TRACE(ranks);
    std::vector<std::vector<std::vector<std::byte>>> sent(static_cast<std::size_t>(ranks));
    std::vector<std::size_t> read(static_cast<std::size_t>(ranks), 0);
    for (int r = ranks - 1; r >= 0; --r) {
      ProcessShare share;
      share.rank = r;
      share.ranks = ranks;
      share.send = [&](CompressedPart&& p) { sent[static_cast<std::size_t>(r)].push_back(encode_part(p)); };
      share.receive = [&](int from) {
        auto& queue = sent[static_cast<std::size_t>(from)];
        return decode_part(queue.at(read[static_cast<std::size_t>(from)]++), "rank");
      };
      c.share = &share;
      const CompressedHierarchyResult shared = precompute_compressed_hierarchy(sphere_mesh(), quiet_options(), c);
      c.share = nullptr;
      if (r > 0) {
        // one part per level, the finest model's, and the solves'
        EXPECT_EQ(sent[static_cast<std::size_t>(r)].size(), one.hierarchy.levels.size() + 2);
        continue;
      }
      for (int from = 1; from < ranks; ++from)
        EXPECT_EQ(read[static_cast<std::size_t>(from)], sent[static_cast<std::size_t>(from)].size());
      ASSERT_TRUE(shared.finest.has_value());
      expect_same_model(one.finest->sparse, shared.finest->sparse);
      EXPECT_EQ(shared.finest->sampled->rms_error, one.finest->sampled->rms_error);
      EXPECT_EQ(shared.finest->sampled->max_error, one.finest->sampled->max_error);
      ASSERT_EQ(shared.hierarchy.levels.size(), one.hierarchy.levels.size());
      for (std::size_t l = 0; l < one.hierarchy.levels.size(); ++l) {
        SCOPED_TRACE(l);
        expect_same_blocks(one.hierarchy.levels[l].sparse.free, shared.hierarchy.levels[l].sparse.free);
        expect_same_blocks(one.hierarchy.levels[l].sparse.fixed, shared.hierarchy.levels[l].sparse.fixed);
        EXPECT_EQ(one.hierarchy.levels[l].counts.free_free.kept_blocks,
                  shared.hierarchy.levels[l].counts.free_free.kept_blocks);
      }
      EXPECT_EQ(shared.hierarchy.greens.rim_change, one.hierarchy.greens.rim_change);
      ASSERT_EQ(shared.hmatrix.has_value(), one.hmatrix.has_value());
    }
  }
}

TEST(StreamedCompression, SharedRunsRefuseTheBudgetAndRanksOutsideTheirCount) {
  StreamedCompressionOptions c;
  c.model.sparse = {.selection = Selection::budget, .rms_target = 0.05};
  ProcessShare share;
  share.rank = 0;
  share.ranks = 2;
  c.share = &share;
  EXPECT_NE(test::error_message([&] {
              precompute_compressed(sphere_mesh(), quiet_options(), c);
            }).find("the budget selection (--rms-target) needs every column at once"),
            std::string::npos);
  c.model.sparse = {.selection = Selection::paper, .epsilon = 0.05};
  share.rank = 2;
  EXPECT_NE(test::error_message([&] {
              precompute_compressed(sphere_mesh(), quiet_options(), c);
            }).find("rank 2 of 2 processes"),
            std::string::npos);
  EXPECT_EQ(share_of(10, 0, 3).count, 4);
  // A message that is not a whole part names its sender.
  ProcessShare two;
  two.rank = 1;
  two.ranks = 2;
  std::vector<std::byte> bytes;
  two.send = [&](CompressedPart&& p) { bytes = encode_part(p); };
  c.share = &two;
  precompute_compressed(sphere_mesh(), quiet_options(), c);
  ASSERT_GT(bytes.size(), 100u);
  EXPECT_NO_THROW(decode_part(bytes, "rank 1"));
  bytes.resize(bytes.size() - 5);
  EXPECT_NE(
      test::error_message([&] { decode_part(bytes, "rank 1"); }).find("rank 1: its part of the model is not whole"),
      std::string::npos);
  bytes[0] = std::byte{'x'};
  EXPECT_NE(test::error_message([&] { decode_part(bytes, "rank 1"); }).find("magic"), std::string::npos);
  EXPECT_EQ(share_of(10, 2, 3).first, 7);
  EXPECT_EQ(share_of(10, 0, 2, 4).count, 8);  // whole batches: [0, 8) and [8, 10)
  EXPECT_EQ(share_of(10, 1, 2, 4).first, 8);
  EXPECT_EQ(share_of(10, 1, 2, 4).count, 2);
  EXPECT_EQ(share_of(3, 2, 3, 4).count, 0);
  EXPECT_THROW(share_of(10, 0, 0), Error);
}
