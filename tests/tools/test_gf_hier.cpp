// gf-hier, gf-precompute --level and gf-stats on hierarchies, as users run them, and the
// gf-hier-greens format (formats/hier_greens_file.h): the direct hierarchical precomputation equals
// the refinement relation, round trips, per-level figures against direct computation,
// determinism, refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include <fmt/core.h>

#include "formats/greens_file.h"
#include "formats/hier_greens_file.h"
#include "formats/sparse_greens_file.h"
#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/core/sha256.h"
#include "gf/mesh/mesh_io.h"
#include "gf/mesh/shapes.h"
#include "gf/models/hierarchical_model.h"
#include "gf/wavelets/hierarchical_greens.h"
#include "sphere_models.h"
#include "test_support.h"

using namespace gf;
using gf::test::run;
using gf::test::scratch;
using gf::test::tool;

namespace {
const std::string hier = tool("gf-hier");
const std::string pre = tool("gf-precompute");
const std::string stats = tool("gf-stats");

// A 162-vertex Loop sphere (L = 2) standing on its lowest 20%: its mesh and its dense GFs.
const std::string& mesh_file() { return test::sphere_mesh_file(2); }
const std::string& greens_file() { return test::sphere_greens_file(2); }

std::string make(const std::string& name, const std::string& args, const std::string& input = "") {
  const std::string out = scratch(name);
  if (!test::file_exists(out)) {
    const auto r = run(hier + " " + (input.empty() ? greens_file() : input) + " " + args + " -q -o " + out);
    EXPECT_EQ(r.exit_code, 0) << args << "\n" << r.err;
  }
  return out;
}

double rel_max(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

// The first value of "key" in `json` after position `from`.
double json_number(const std::string& json, const std::string& key, std::size_t from = 0) {
  const auto p = json.find("\"" + key + "\": ", from);
  if (p == std::string::npos) {
    ADD_FAILURE() << "no key " << key << " in " << json;
    return NAN;
  }
  return std::strtod(json.c_str() + p + key.size() + 4, nullptr);
}
// Positions of each level's object in gf-stats --json's "hierarchy" levels array.
std::vector<std::size_t> level_objects(const std::string& json) {
  std::vector<std::size_t> at;
  for (auto p = json.find("{\"level\": "); p != std::string::npos; p = json.find("{\"level\": ", p + 1))
    at.push_back(p);
  return at;
}

void expect_refusal(const std::string& cmd, int code, const std::string& what, const std::string& output) {
  const auto r = run(cmd);
  EXPECT_EQ(r.exit_code, code) << cmd << "\n" << r.err;
  EXPECT_NE(r.err.find(what), std::string::npos) << cmd << "\n" << r.err;
  EXPECT_TRUE(r.out.empty()) << "no data on stdout on failure";
  EXPECT_FALSE(test::file_exists(output)) << output;
}
}  // namespace

TEST(GfHier, DirectLevelPrecomputationEqualsTheRefinementRelation) {
  const auto dense = formats::read_greens_file(greens_file());
  for (const char* filter : {"linear", "butterfly"}) {
    const auto h = formats::read_hier_greens_file(
        make(fmt::format("dense_{}.h5", filter), fmt::format("--dense --filter {}", filter)));
    ASSERT_TRUE(h.dense);
    ASSERT_EQ(h.top_level, 2);
    ASSERT_EQ(h.levels.size(), 3u);
    const HierarchicalBasis H(dense.mesh.mesh, *dense.mesh.support, hierarchical_filter_from_string(filter));
    // The stored levels are the refinement relation applied to the dense file (the same arithmetic).
    for (int l = 0; l <= 2; ++l)
      EXPECT_LT(rel_max(h.levels[l].xi, H.coarsen(dense.xi, 2, l)), 1e-15) << filter << " " << l;
    EXPECT_EQ(h.levels[2].xi, dense.xi) << "the finest level is the input";
    for (int l = 0; l < 2; ++l) {
      const std::string out = scratch(fmt::format("level{}_{}.greens.h5", l, filter));
      const auto r = run(pre + " " + mesh_file() + fmt::format(" --level {} --filter {} -q -o ", l, filter) + out);
      ASSERT_EQ(r.exit_code, 0) << r.err;
      const auto g = formats::read_greens_file(out);
      EXPECT_EQ(g.level, l);
      EXPECT_EQ(to_string(g.filter), std::string(filter));
      EXPECT_EQ(g.columns, "hierarchical");
      EXPECT_EQ(g.column_vertices, H.level_vertices(l));
      ASSERT_EQ(g.xi.cols(), 3 * H.count(l));
      // Direct (3 |K(l) ∩ free| right-hand sides) = refinement relation, to round-off.
      EXPECT_LT(rel_max(g.xi, h.levels[l].xi), 1e-9) << filter << " level " << l;
      EXPECT_LT((g.body_force - dense.body_force).cwiseAbs().maxCoeff(),
                1e-12 * dense.body_force.cwiseAbs().maxCoeff());
      // A hierarchy built from the level-l file holds levels 0..l, equal to the full hierarchy's.
      const auto hl =
          formats::read_hier_greens_file(make(fmt::format("from_level{}_{}.h5", l, filter), "--dense", out));
      EXPECT_EQ(hl.top_level, l);
      EXPECT_EQ(hl.filter, hierarchical_filter_from_string(filter)) << "the level file's own filter";
      for (int m = 0; m <= l; ++m) EXPECT_LT(rel_max(hl.levels[m].xi, h.levels[m].xi), 1e-9);
    }
  }
}

TEST(GfHier, SparseLevelsRoundTripAndEqualGfThresholdAtTheFinestLevel) {
  const auto dense = formats::read_greens_file(greens_file());
  const std::string f = make("sparse_005.h5", "--epsilon 0.05");
  const auto h = formats::read_hier_greens_file(f);
  EXPECT_FALSE(h.dense);
  EXPECT_EQ(h.epsilon, 0.05);
  EXPECT_EQ(h.scheme, WaveletScheme::lifted_linear);
  EXPECT_EQ(h.filter, HierarchicalFilter::linear);
  // In-process from the same dense file: the same blocks, to the bit.
  const auto direct = build_hierarchical_model(dense, "dense", {.filter = HierarchicalFilter::linear, .epsilon = 0.05});
  const HierarchicalBasis H(dense.mesh.mesh, *dense.mesh.support, HierarchicalFilter::linear);
  for (int l = 0; l <= 2; ++l) {
    const auto& a = h.levels[l];
    const auto& b = direct.levels[l];
    EXPECT_EQ(a.column_vertices, H.level_vertices(l));
    EXPECT_EQ(a.phi_integral, H.integrals(l, dense.nodal_area));
    EXPECT_EQ(a.sparse.free.col_ptr, b.sparse.free.col_ptr);
    EXPECT_EQ(a.sparse.free.row, b.sparse.free.row);
    EXPECT_TRUE(a.sparse.free.blocks == b.sparse.free.blocks) << l;
    EXPECT_TRUE(a.sparse.fixed.blocks == b.sparse.fixed.blocks) << l;
    EXPECT_EQ(a.counts.free_free.kept_blocks, b.counts.free_free.kept_blocks);
    EXPECT_EQ(a.counts.free_free.dense_blocks, dense.num_free * H.count(l));
    EXPECT_GT(a.counts.free_free.compression(), 1.0) << l;
  }
  // The finest level is what gf-wavelet | gf-threshold make of the same file (without the near
  // field, which only gf-threshold adds).
  const std::string w = scratch("w.h5"), s = scratch("s.h5");
  ASSERT_EQ(run(tool("gf-wavelet") + " " + greens_file() + " -q -o " + w).exit_code, 0);
  ASSERT_EQ(run(tool("gf-threshold") + " " + w + " --epsilon 0.05 --near-field 0 -q -o " + s).exit_code, 0);
  const auto sp = formats::read_sparse_greens_file(s);
  EXPECT_EQ(sp.sparse.free.row, h.levels[2].sparse.free.row);
  EXPECT_TRUE(sp.sparse.free.blocks == h.levels[2].sparse.free.blocks);
  EXPECT_TRUE(sp.sparse.fixed.blocks == h.levels[2].sparse.fixed.blocks);
  EXPECT_LT((sp.greens.body_force - h.greens.body_force).cwiseAbs().maxCoeff(), 1e-15) << "B~ = W B";
  // From the wavelet file instead (inverted, float64): the same hierarchy to round-off.
  const auto hw = formats::read_hier_greens_file(make("from_wavelet.h5", "--dense", w));
  const auto hd = formats::read_hier_greens_file(make("dense_linear.h5", "--dense --filter linear"));
  for (int l = 0; l <= 2; ++l) EXPECT_LT(rel_max(hw.levels[l].xi, hd.levels[l].xi), 1e-12) << l;
  EXPECT_LT((level_greens_file(hd, 0).body_force - dense.body_force).cwiseAbs().maxCoeff(),
            1e-12 * dense.body_force.cwiseAbs().maxCoeff())
      << "B, untransformed, for the dense levels";
  // One level as a gf-sparse-greens file's content.
  const auto one = level_sparse_file(h, 1);
  EXPECT_EQ(one.greens.column_vertices, H.level_vertices(1));
  EXPECT_EQ(one.greens.level, 1);
  EXPECT_THROW(level_greens_file(h, 1), Error);
  EXPECT_THROW(h.at(3), Error);

  // Quantized: the dequantized blocks of the file are the in-process ones.
  const auto q = formats::read_hier_greens_file(make("q8.h5", "--epsilon 0.05 --quantize 8"));
  const auto qd = build_hierarchical_model(dense, "dense",
                                           {.filter = HierarchicalFilter::linear, .epsilon = 0.05, .quantize_bits = 8});
  for (int l = 0; l <= 2; ++l) {
    EXPECT_TRUE(q.levels[l].sparse.free.blocks == qd.levels[l].sparse.free.blocks) << l;
    EXPECT_EQ(q.levels[l].quantized.free.values, qd.levels[l].quantized.free.values) << l;
  }
}

TEST(GfHier, StatsPerLevelEqualDirectComputation) {
  const auto dense = formats::read_greens_file(greens_file());
  for (const char* eps : {"0", "0.05"}) {
    const std::string f = make(fmt::format("stats_{}.h5", eps), fmt::format("--epsilon {} --scheme butterfly", eps));
    const auto r = run(stats + " " + f + " --against " + greens_file() + " --json");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto at = level_objects(r.out);
    ASSERT_EQ(at.size(), 3u) << r.out;
    const auto h = formats::read_hier_greens_file(f);
    const auto figs = hierarchy_figures(h, &dense, "dense");
    for (int l = 0; l <= 2; ++l) {
      const BlockFigures& ff = figs[l].free_free;
      EXPECT_EQ(json_number(r.out, "level", at[l]), l);
      EXPECT_EQ(json_number(r.out, "columns", at[l]), static_cast<double>(h.levels[l].column_vertices.size()));
      EXPECT_NEAR(json_number(r.out, "rms_error", at[l]), ff.rms_error, 1e-14);
      EXPECT_NEAR(json_number(r.out, "compression", at[l]), ff.compression(), 1e-12 * ff.compression());
      EXPECT_EQ(json_number(r.out, "kept_blocks", at[l]), static_cast<double>(ff.kept_blocks));
      // eq. 70 by hand: W^-1 of the kept blocks against Ξ[l] by the refinement relation.
      const HierarchicalBasis H(dense.mesh.mesh, *dense.mesh.support, HierarchicalFilter::linear);
      const Eigen::MatrixXd xi = H.coarsen(dense.xi, 2, l);
      const DomainWavelets W = formats::domain_wavelets(h);
      const Eigen::MatrixXd hat = reconstruct(W.free(), h.levels[l].sparse.free);
      EXPECT_NEAR(ff.rms_error, rms_error(xi.topRows(3 * dense.num_free), hat), 1e-14);
      if (std::string(eps) == "0") {
        EXPECT_DOUBLE_EQ(ff.compression(), 1.0);
        EXPECT_LT(ff.rms_error, 1e-6) << "float32 storage only";
      } else {
        EXPECT_GT(ff.compression(), 1.2) << l;
        EXPECT_LT(ff.rms_error, 0.05) << l;
      }
      EXPECT_NEAR(json_number(r.out, "phi_integral_sum", at[l]), h.levels[l].phi_integral.sum(), 1e-12);
    }
    const auto t = run(stats + " " + f + " --against " + greens_file());
    ASSERT_EQ(t.exit_code, 0) << t.err;
    EXPECT_NE(t.out.find("hierarchy: levels 0..2, filter linear"), std::string::npos) << t.out;
  }
  // Dense storage: the errors are those of the stored float64 levels (round-off).
  const auto r =
      run(stats + " " + make("dense_linear.h5", "--dense --filter linear") + " --against " + greens_file() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (std::size_t p : level_objects(r.out)) {
    EXPECT_LT(json_number(r.out, "rms_error", p), 1e-15);
    EXPECT_EQ(json_number(r.out, "compression", p), 1.0);
  }
}

TEST(GfHier, DeterministicAndPipes) {
  // Same command line (the file records it), run twice: same bytes.
  const std::string a = scratch("det_a.h5"), b = scratch("det_b.h5"), o = scratch("det.h5");
  const std::string cmd = hier + " " + greens_file() + " --epsilon 0.1 --filter butterfly -q -o " + o;
  ASSERT_EQ(run(cmd + " && mv " + o + " " + a).exit_code, 0);
  ASSERT_EQ(run(cmd + " && mv " + o + " " + b).exit_code, 0);
  EXPECT_EQ(sha256_file_hex(a), sha256_file_hex(b));
  const std::string c = scratch("det_c.h5");
  const auto r = run("cat " + greens_file() + " | " + hier + " - --epsilon 0.1 --filter butterfly -o - > " + c);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto hc = formats::read_hier_greens_file(c), ha = formats::read_hier_greens_file(a);
  for (int l = 0; l <= 2; ++l) EXPECT_TRUE(hc.levels[l].sparse.free.blocks == ha.levels[l].sparse.free.blocks);
  // gf-precompute --level is deterministic too, and --level L is the normal run.
  const std::string p = scratch("det_p.h5"), q = scratch("det_q.h5"), o2 = scratch("det_l.h5");
  const std::string cmd2 = pre + " " + mesh_file() + " --level 1 -q -o " + o2;
  ASSERT_EQ(run(cmd2 + " && mv " + o2 + " " + p).exit_code, 0);
  ASSERT_EQ(run(cmd2 + " && mv " + o2 + " " + q).exit_code, 0);
  EXPECT_EQ(sha256_file_hex(p), sha256_file_hex(q));
  const std::string full = scratch("det_full.h5");
  ASSERT_EQ(run(pre + " " + mesh_file() + " --level 2 -q -o " + full).exit_code, 0);
  const auto g = formats::read_greens_file(full), d = formats::read_greens_file(greens_file());
  EXPECT_EQ(g.level, 2);
  EXPECT_EQ(g.columns, "free");
  EXPECT_EQ(g.xi, d.xi);
}

TEST(GfHier, BadInputGetsAClearErrorAndNoOutput) {
  const std::string out = scratch("bad.h5");
  expect_refusal(hier + " " + mesh_file() + " --epsilon 0.1 -o " + out, 1, "gf-hier needs dense Green's functions",
                 out);
  expect_refusal(hier + " " + greens_file() + " -o " + out, 2, "--epsilon is required", out);
  expect_refusal(hier + " " + greens_file() + " --dense --epsilon 0.1 -o " + out, 2, "--dense", out);
  expect_refusal(hier + " " + greens_file() + " --epsilon 0.1 --filter cubic -o " + out, 2, "filter", out);
  expect_refusal(hier + " " + scratch("missing.h5") + " --epsilon 0.1 -o " + out, 1, "missing.h5", out);
  // No columns to build a hierarchy from.
  const std::string none = scratch("none.greens.h5");
  ASSERT_EQ(run(pre + " " + mesh_file() + " --columns none -q -o " + none).exit_code, 0);
  expect_refusal(hier + " " + none + " --epsilon 0.1 -o " + out, 1, "holds no GF columns", out);
  // A level file's basis is fixed: another filter would mix two bases.
  const std::string l1 = scratch("level1_linear.greens.h5");
  if (!test::file_exists(l1)) {
    ASSERT_EQ(run(pre + " " + mesh_file() + " --level 1 -q -o " + l1).exit_code, 0);
  }
  expect_refusal(hier + " " + l1 + " --dense --filter butterfly -o " + out, 1, "mix two bases", out);

  // gf-precompute --level outside 0..L.
  expect_refusal(pre + " " + mesh_file() + " --level 3 -o " + out, 1, "--level 3", out);
  expect_refusal(pre + " " + mesh_file() + " --level=-1 -o " + out, 1, "--level -1", out);
  expect_refusal(pre + " " + mesh_file() + " --level 0 --columns all -o " + out, 2, "--columns", out);

  // A file without the hierarchy: the wrong kind, or the right kind with no /hierarchy group.
  const std::string sparse = scratch("bad_sparse.h5"), w = scratch("bad_w.h5");
  ASSERT_EQ(run(tool("gf-wavelet") + " " + greens_file() + " -q -o " + w).exit_code, 0);
  ASSERT_EQ(run(tool("gf-threshold") + " " + w + " --epsilon 0.1 -q -o " + sparse).exit_code, 0);
  try {
    formats::read_hier_greens_file(sparse);
    ADD_FAILURE() << "read a sparse file as a hierarchy";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("holds no hierarchy"), std::string::npos) << e.what();
  }
  const std::string empty = scratch("no_hierarchy.h5");
  {
    h5::Writer wr(empty);
    h5::Provenance prov;
    prov.format = formats::hier_greens_format;
    prov.version = formats::hier_greens_format_version;
    prov.writer = "test";
    wr.write_provenance(prov);
    formats::GreensFile g = formats::read_greens_file(greens_file());
    formats::write_greens_groups(wr, g, false, false);
    wr.commit();
  }
  const auto r = run(stats + " " + empty);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no /hierarchy group"), std::string::npos) << r.err;
  // --against a different model.
  const std::string other_mesh = scratch("ico2b.mesh.h5"), other = scratch("ico2b.greens.h5");
  ASSERT_EQ(
      run(tool("gf-subdivide") + " " + scratch("ico.obj") + " -l 2 --fix lowest:0.3 -q -o " + other_mesh).exit_code, 0);
  ASSERT_EQ(run(pre + " " + other_mesh + " -q -o " + other).exit_code, 0);
  const auto r2 = run(stats + " " + make("sparse_005.h5", "--epsilon 0.05") + " --against " + other);
  EXPECT_EQ(r2.exit_code, 1);
  EXPECT_NE(r2.err.find("not the Green's functions of the same model"), std::string::npos) << r2.err;
}
