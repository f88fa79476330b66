#include "formats/hier_greens_file.h"

#include <cmath>

#include <fmt/core.h>

#include "gf/error.h"

namespace gf::formats {

const HierLevel& HierGreensFile::at(int l) const {
  if (l < 0 || l >= static_cast<int>(levels.size()))
    throw Error(fmt::format("hierarchical GFs: level {} is outside 0..{} (the levels stored)", l, static_cast<int>(levels.size()) - 1));
  return levels[static_cast<std::size_t>(l)];
}

Eigen::MatrixXd free_level_columns(const GreensFile& g, const std::string& name) {
  const int L = g.mesh.mesh.levels;
  const int level = g.level < 0 ? L : g.level;
  if (g.column_vertices.empty() || g.xi.size() == 0)
    throw Error(fmt::format("{}: holds no GF columns (gf-precompute --columns none?); the hierarchy needs the free vertices' columns", name));
  if (level < L) return g.xi;  // the reader checked: the columns are K(level) ∩ Λp ascending
  const std::vector<std::int32_t> free = g.mesh.support->free_domain();
  std::vector<std::int32_t> column_of(static_cast<std::size_t>(g.mesh.mesh.num_vertices()), -1);
  for (std::size_t q = 0; q < g.column_vertices.size(); ++q) column_of[static_cast<std::size_t>(g.column_vertices[q])] = static_cast<std::int32_t>(q);
  Eigen::MatrixXd out(g.xi.rows(), 3 * static_cast<Eigen::Index>(free.size()));
  for (std::size_t k = 0; k < free.size(); ++k) {
    const std::int32_t q = column_of[static_cast<std::size_t>(free[k])];
    if (q < 0)
      throw Error(fmt::format("{}: has no GF column for free vertex {} (the hierarchy needs every free vertex's column: "
                              "gf-precompute --columns free or all)", name, free[k]));
    out.middleCols<3>(3 * static_cast<Eigen::Index>(k)) = g.xi.middleCols<3>(3 * static_cast<Eigen::Index>(q));
  }
  return out;
}

DomainWavelets domain_wavelets(const HierGreensFile& h) {
  return DomainWavelets(h.greens.mesh.mesh, *h.greens.mesh.support, h.scheme, h.integrals);
}

HierarchicalBasis hierarchical_basis(const HierGreensFile& h) {
  return HierarchicalBasis(h.greens.mesh.mesh, *h.greens.mesh.support, h.filter);
}

HierGreensFile make_hier_greens_file(GreensFile g, const std::string& name, WaveletScheme scheme, HierarchicalFilter filter,
                                     double epsilon, int quantize_bits, bool dense) {
  if (!(epsilon >= 0) || !std::isfinite(epsilon))
    throw UsageError(fmt::format("--epsilon must be a finite number >= 0, not {}", epsilon));
  if (quantize_bits != 0 && quantize_bits != 8 && quantize_bits != 16)
    throw UsageError(fmt::format("--quantize must be 8 or 16, not {}", quantize_bits));
  if (!g.mesh.support) throw Error(fmt::format("{}: no support", name));
  HierGreensFile h;
  h.scheme = scheme;
  h.integrals = LiftingIntegrals::refinable;
  h.filter = filter;
  h.dense = dense;
  h.epsilon = dense ? 0.0 : epsilon;
  h.quantize_bits = dense ? 0 : quantize_bits;
  const int L = g.mesh.mesh.levels;
  h.top_level = g.level < 0 ? L : g.level;
  if (h.top_level < L && g.filter != filter)
    throw Error(fmt::format("{}: holds level-{} hierarchical GFs of the {} filter; coarsening them with the {} filter would mix two bases",
                            name, h.top_level, to_string(g.filter), to_string(filter)));
  Eigen::MatrixXd cur = free_level_columns(g, name);
  g.xi.resize(0, 0);

  const HierarchicalBasis H(g.mesh.mesh, *g.mesh.support, filter);
  const DomainWavelets W(g.mesh.mesh, *g.mesh.support, scheme, h.integrals);
  h.levels.resize(static_cast<std::size_t>(h.top_level) + 1);
  for (int l = h.top_level; l >= 0; --l) {
    HierLevel& lev = h.levels[static_cast<std::size_t>(l)];
    lev.level = l;
    lev.column_vertices = H.level_vertices(l);
    lev.phi_integral = H.integrals(l, g.nodal_area);
    Eigen::MatrixXd next;
    if (l > 0) next = H.coarsen(cur, l - 1);  // Ξ[l-1] = Ξ[l] H_{l-1}, before cur is transformed
    if (dense) {
      lev.xi = std::move(cur);
    } else {
      const Eigen::MatrixXd ref = domain_reference_maxima(cur, g.num_free);
      W.forward(cur);
      lev.sparse = threshold_greens(W, cur, ref, epsilon);
      if (quantize_bits) {
        lev.quantised = quantise_greens(lev.sparse, quantize_bits);
        dequantise_greens(lev.quantised, lev.sparse);
      }
      lev.counts = count_figures(W, lev.sparse, std::vector<bool>(lev.column_vertices.size(), true));
    }
    cur = std::move(next);
  }
  g.responses.resize(0, 0);
  if (g.body_force.size() > 0) W.forward(g.body_force);
  g.float32 = false;
  g.column_vertices = h.levels.back().column_vertices;
  g.level = h.top_level;
  g.columns = h.top_level < L ? "hierarchical" : "free";
  g.filter = filter;
  h.greens = std::move(g);
  return h;
}

SparseGreensFile level_sparse_file(const HierGreensFile& h, int l) {
  const HierLevel& lev = h.at(l);
  if (h.dense) throw Error(fmt::format("hierarchical GFs: level {} is stored dense (gf-hier --dense), not as sparse blocks", l));
  SparseGreensFile s;
  s.greens = h.greens;
  s.greens.column_vertices = lev.column_vertices;
  s.greens.level = l;
  s.greens.columns = l < h.greens.mesh.mesh.levels ? "hierarchical" : "free";
  s.scheme = h.scheme;
  s.integrals = h.integrals;
  s.sparse = lev.sparse;
  s.quantize_bits = h.quantize_bits;
  s.quantised = lev.quantised;
  s.counts = lev.counts;
  return s;
}

GreensFile level_greens_file(const HierGreensFile& h, int l) {
  const HierLevel& lev = h.at(l);
  if (!h.dense) throw Error(fmt::format("hierarchical GFs: level {} is stored as thresholded sparse blocks, not dense (gf-hier --dense)", l));
  GreensFile g = h.greens;
  g.column_vertices = lev.column_vertices;
  g.level = l;
  g.columns = l < h.greens.mesh.mesh.levels ? "hierarchical" : "free";
  g.xi = lev.xi;
  if (g.body_force.size() > 0) domain_wavelets(h).inverse(g.body_force);
  return g;
}

namespace {
// Counts of a dense block of c columns over a domain: every block kept.
BlockFigures dense_counts(const std::vector<std::int64_t>& level_counts, std::int64_t columns) {
  BlockFigures b;
  for (std::size_t l = 0; l < level_counts.size(); ++l) {
    const std::int64_t nw = level_counts[l] - (l ? level_counts[l - 1] : 0);
    b.kept_per_level.push_back(nw * columns);
    b.total_per_level.push_back(nw * columns);
  }
  b.dense_blocks = b.kept_blocks = level_counts.back() * columns;
  return b;
}
}  // namespace

std::vector<GreensFigures> hierarchy_figures(const HierGreensFile& h, const GreensFile* against, const std::string& against_name) {
  const MultiresMesh& mesh = h.greens.mesh.mesh;
  const Support& support = *h.greens.mesh.support;
  std::vector<GreensFigures> out(h.levels.size());
  const DomainWavelets W = domain_wavelets(h);
  for (std::size_t l = 0; l < h.levels.size(); ++l) {
    const HierLevel& lev = h.levels[l];
    if (h.dense) {
      out[l].free_free = dense_counts(support.level_counts(mesh, false), static_cast<std::int64_t>(lev.column_vertices.size()));
      out[l].fixed_rows = dense_counts(support.level_counts(mesh, true), static_cast<std::int64_t>(lev.column_vertices.size()));
    } else {
      out[l] = lev.counts;
    }
  }
  if (!against) return out;
  if (against->row_vertices != h.greens.row_vertices || against->mesh.mesh.V != mesh.V ||
      against->mesh.mesh.level_count != mesh.level_count)
    throw Error(fmt::format("{}: not the Green's functions of the same model (different mesh or support)", against_name));
  const int a_level = against->level < 0 ? mesh.levels : against->level;
  if (a_level < mesh.levels && against->filter != h.filter)
    throw Error(fmt::format("{}: holds level-{} hierarchical GFs of the {} filter, the hierarchy uses {}", against_name, a_level,
                            to_string(against->filter), to_string(h.filter)));
  if (a_level < h.top_level)
    throw Error(fmt::format("{}: holds level-{} columns, coarser than the hierarchy's top level {}", against_name, a_level, h.top_level));
  const HierarchicalBasis H = hierarchical_basis(h);
  Eigen::MatrixXd cur = H.coarsen(free_level_columns(*against, against_name), a_level, h.top_level);
  const Eigen::Index nf = 3 * h.greens.num_free;
  for (int l = h.top_level; l >= 0; --l) {
    const HierLevel& lev = h.levels[static_cast<std::size_t>(l)];
    const std::vector<bool> all(lev.column_vertices.size(), true);
    GreensFigures& f = out[static_cast<std::size_t>(l)];
    if (h.dense) {
      f.free_free.rms_error = rms_error(cur.topRows(nf), lev.xi.topRows(nf));
      f.free_free.max_error = max_error(cur.topRows(nf), lev.xi.topRows(nf));
      f.fixed_rows.rms_error = rms_error(cur.bottomRows(cur.rows() - nf), lev.xi.bottomRows(cur.rows() - nf));
      f.fixed_rows.max_error = max_error(cur.bottomRows(cur.rows() - nf), lev.xi.bottomRows(cur.rows() - nf));
      f.has_errors = true;
    } else {
      f = compare_with_dense(W, lev.sparse, cur, all);
    }
    if (l > 0) cur = H.coarsen(cur, l - 1);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Files.

namespace {
std::string level_group(int l) { return fmt::format("/hierarchy/level_{}", l); }

const char* storage_name(const HierGreensFile& h) {
  if (h.dense) return "dense-float64";
  return h.quantize_bits == 0 ? "float32" : h.quantize_bits == 8 ? "quantised-8" : "quantised-16";
}

// The /sparse layout of gf-sparse-greens, written under `group` (the same datasets and attributes).
void write_blocks(h5::Writer& w, const std::string& group, const HierLevel& lev, int quantize_bits, int L) {
  const SparseBlockColumns all = merge_domains(lev.sparse.free, lev.sparse.fixed);
  w.attr(group, "epsilon", lev.sparse.epsilon);
  w.attr(group, "level_epsilons", level_epsilons(L, lev.sparse.epsilon));
  w.attr(group, "block_rows", all.block_rows);
  w.attr(group, "block_cols", all.block_cols());
  w.attr(group, "nnz", all.nnz());
  w.attr(group, "kept_free_per_level", lev.sparse.free_stats.kept);
  w.attr(group, "total_free_per_level", lev.sparse.free_stats.total);
  w.attr(group, "kept_fixed_per_level", lev.sparse.fixed_stats.kept);
  w.attr(group, "total_fixed_per_level", lev.sparse.fixed_stats.total);
  w.attr(group, "free_free_kept_blocks", lev.counts.free_free.kept_blocks);
  w.attr(group, "free_free_dense_blocks", lev.counts.free_free.dense_blocks);
  w.attr(group, "free_free_compression", lev.counts.free_free.compression());
  w.attr(group, "fixed_rows_kept_blocks", lev.counts.fixed_rows.kept_blocks);
  w.attr(group, "fixed_rows_dense_blocks", lev.counts.fixed_rows.dense_blocks);
  w.write(group + "/col_ptr", all.col_ptr);
  w.write(group + "/row", all.row);
  const h5::Dims bdims{static_cast<std::uint64_t>(all.nnz()), 3, 3};
  if (quantize_bits == 0) {
    w.write(group + "/blocks", all.blocks.data(), bdims);
    return;
  }
  // Offset-binary integers u = q + 2^(bits-1), merged into domain-row order column by column.
  const QuantisedGreens& Q = lev.quantised;
  std::vector<std::int16_t> q;
  q.reserve(Q.free.values.size() + Q.fixed.values.size());
  for (std::int64_t j = 0; j < Q.free.block_cols(); ++j) {
    q.insert(q.end(), Q.free.values.begin() + 9 * Q.free.col_ptr[j], Q.free.values.begin() + 9 * Q.free.col_ptr[j + 1]);
    q.insert(q.end(), Q.fixed.values.begin() + 9 * Q.fixed.col_ptr[j], Q.fixed.values.begin() + 9 * Q.fixed.col_ptr[j + 1]);
  }
  h5::DatasetOptions opt;
  opt.compress = true;
  const int off = 1 << (quantize_bits - 1);
  if (quantize_bits == 8) {
    std::vector<std::uint8_t> v(q.size());
    for (std::size_t k = 0; k < q.size(); ++k) v[k] = static_cast<std::uint8_t>(q[k] + off);
    w.write(group + "/quantised_blocks", v.data(), bdims, opt);
  } else {
    std::vector<std::uint16_t> v(q.size());
    for (std::size_t k = 0; k < q.size(); ++k) v[k] = static_cast<std::uint16_t>(q[k] + off);
    w.write(group + "/quantised_blocks", v.data(), bdims, opt);
  }
  Eigen::MatrixXf scale(all.block_cols(), 2);
  for (std::int64_t j = 0; j < all.block_cols(); ++j) {
    scale(j, 0) = Q.free.scale[static_cast<std::size_t>(j)];
    scale(j, 1) = Q.fixed.scale[static_cast<std::size_t>(j)];
  }
  w.write_matrix(group + "/scale", scale);
}

void read_blocks(const h5::Reader& r, const std::string& group, std::int64_t n, std::int64_t nf, std::int64_t c, int L,
                 int quantize_bits, double epsilon, HierLevel& lev) {
  const std::string& path = r.name();
  auto stat = [&](const char* name) {
    auto v = r.attr_ints(group, name);
    if (static_cast<int>(v.size()) != L + 1) throw Error(fmt::format("{}: {} {} must have {} entries", path, group, name, L + 1));
    return v;
  };
  lev.sparse.epsilon = r.attr_double(group, "epsilon");
  if (lev.sparse.epsilon != epsilon) throw Error(fmt::format("{}: {} epsilon {} is not /hierarchy's {}", path, group, lev.sparse.epsilon, epsilon));
  lev.sparse.free_stats.kept = stat("kept_free_per_level");
  lev.sparse.free_stats.total = stat("total_free_per_level");
  lev.sparse.fixed_stats.kept = stat("kept_fixed_per_level");
  lev.sparse.fixed_stats.total = stat("total_fixed_per_level");
  SparseBlockColumns all;
  all.block_rows = n;
  all.col_ptr = r.read_shape<std::int64_t>(group + "/col_ptr", {static_cast<std::uint64_t>(c + 1)});
  if (all.col_ptr.front() != 0) throw Error(fmt::format("{}: {}/col_ptr must start at 0", path, group));
  for (std::int64_t j = 0; j < c; ++j)
    if (all.col_ptr[j + 1] < all.col_ptr[j]) throw Error(fmt::format("{}: {}/col_ptr decreases at column {}", path, group, j));
  const std::uint64_t nnz = static_cast<std::uint64_t>(all.col_ptr.back());
  all.row = r.read_shape<std::int32_t>(group + "/row", {nnz});
  for (std::int64_t j = 0; j < c; ++j)
    for (std::int64_t k = all.col_ptr[j]; k < all.col_ptr[j + 1]; ++k) {
      if (all.row[k] < 0 || all.row[k] >= n) throw Error(fmt::format("{}: {}/row holds row block {} of {}", path, group, all.row[k], n));
      if (k > all.col_ptr[j] && all.row[k] <= all.row[k - 1])
        throw Error(fmt::format("{}: {}/row is not ascending in column {}", path, group, j));
    }
  if (quantize_bits == 0) {
    all.blocks = r.read_shape<float>(group + "/blocks", {nnz, 3, 3});
    for (float v : all.blocks)
      if (!std::isfinite(v)) throw Error(fmt::format("{}: {}/blocks holds a value that is not finite", path, group));
    split_domains(all, nf, lev.sparse.free, lev.sparse.fixed);
    return;
  }
  std::vector<std::int16_t> q(static_cast<std::size_t>(9 * nnz));
  const int off = 1 << (quantize_bits - 1), qmax = off - 1;
  if (quantize_bits == 8) {
    const auto v = r.read_shape<std::uint8_t>(group + "/quantised_blocks", {nnz, 3, 3});
    for (std::size_t k = 0; k < v.size(); ++k) q[k] = static_cast<std::int16_t>(static_cast<int>(v[k]) - off);
  } else {
    const auto v = r.read_shape<std::uint16_t>(group + "/quantised_blocks", {nnz, 3, 3});
    for (std::size_t k = 0; k < v.size(); ++k) q[k] = static_cast<std::int16_t>(static_cast<int>(v[k]) - off);
  }
  for (auto x : q)
    if (x < -qmax || x > qmax) throw Error(fmt::format("{}: {}/quantised_blocks holds {} beyond +-{}", path, group, x, qmax));
  const auto scale = r.read_shape<float>(group + "/scale", {static_cast<std::uint64_t>(c), 2});
  for (float v : scale)
    if (!std::isfinite(v) || v < 0) throw Error(fmt::format("{}: {}/scale holds {}", path, group, v));
  QuantisedBlockColumns* d[2] = {&lev.quantised.free, &lev.quantised.fixed};
  for (int k = 0; k < 2; ++k) {
    *d[k] = QuantisedBlockColumns{};
    d[k]->bits = quantize_bits;
    d[k]->block_rows = k == 0 ? nf : n - nf;
    d[k]->scale.resize(static_cast<std::size_t>(c));
  }
  for (std::int64_t j = 0; j < c; ++j) {
    for (std::int64_t k = all.col_ptr[j]; k < all.col_ptr[j + 1]; ++k) {
      const bool is_free = all.row[k] < nf;
      QuantisedBlockColumns& t = *d[is_free ? 0 : 1];
      t.row.push_back(static_cast<std::int32_t>(is_free ? all.row[k] : all.row[k] - nf));
      t.values.insert(t.values.end(), q.begin() + 9 * k, q.begin() + 9 * (k + 1));
    }
    for (int k = 0; k < 2; ++k) {
      d[k]->col_ptr.push_back(static_cast<std::int64_t>(d[k]->row.size()));
      d[k]->scale[static_cast<std::size_t>(j)] = scale[static_cast<std::size_t>(2 * j + k)];
    }
  }
  dequantise_greens(lev.quantised, lev.sparse);
}
}  // namespace

void write_hier_greens_file(const std::string& path, const HierGreensFile& h, h5::Provenance provenance) {
  provenance.format = hier_greens_format;
  provenance.version = hier_greens_format_version;
  h5::Writer w(path);
  w.write_provenance(provenance);
  write_greens_groups(w, h.greens, false, false);
  w.create_group("/wavelet");
  w.attr("/wavelet", "scheme", std::string(to_string(h.scheme)));
  w.attr("/wavelet", "lifting_integrals", std::string(to_string(h.integrals)));
  w.attr("/wavelet", "transformed",
         std::string(h.dense ? "/greens/body_force (W B); the dense levels' xi are NOT transformed"
                             : "/hierarchy/level_*/ (the kept blocks of W Xi[l]), /greens/body_force (W B)"));
  const int L = h.greens.mesh.mesh.levels;
  w.create_group("/hierarchy");
  w.attr("/hierarchy", "filter", std::string(to_string(h.filter)));
  w.attr("/hierarchy", "top_level", static_cast<std::int64_t>(h.top_level));
  w.attr("/hierarchy", "num_levels", static_cast<std::int64_t>(h.levels.size()));
  w.attr("/hierarchy", "storage", std::string(storage_name(h)));
  w.attr("/hierarchy", "epsilon", h.epsilon);
  w.attr("/hierarchy", "quantize_bits", static_cast<std::int64_t>(h.quantize_bits));
  for (const HierLevel& lev : h.levels) {
    const std::string g = level_group(lev.level);
    w.create_group(g);
    w.attr(g, "level", static_cast<std::int64_t>(lev.level));
    w.attr(g, "num_columns", static_cast<std::int64_t>(lev.column_vertices.size()));
    w.write(g + "/column_vertices", lev.column_vertices);
    w.write(g + "/phi_integral", lev.phi_integral.data(), h5::Dims{static_cast<std::uint64_t>(lev.phi_integral.size())});
    if (h.dense) {
      w.write(g + "/xi", lev.xi.data(), h5::Dims{static_cast<std::uint64_t>(lev.xi.cols()), static_cast<std::uint64_t>(lev.xi.rows())});
    } else {
      write_blocks(w, g, lev, h.quantize_bits, L);
    }
  }
  w.commit();
}

HierGreensFile read_hier_greens_file(const std::string& path) {
  h5::Reader r(path);
  return read_hier_greens(r);
}

HierGreensFile read_hier_greens(const h5::Reader& r) {
  const std::string& path = r.name();
  const std::string kind = r.format();
  if (kind != hier_greens_format)
    throw Error(fmt::format("{}: is a '{}' file, not a '{}' file: it holds no hierarchy of Green's functions (make one with gf-hier)",
                            path, kind, hier_greens_format));
  r.require_format(hier_greens_format, hier_greens_format_version);
  if (!r.exists("/hierarchy")) throw Error(fmt::format("{}: no /hierarchy group: the file holds no hierarchy (make one with gf-hier)", path));
  HierGreensFile h;
  h.greens = read_greens_groups(r, false, false);
  if (!r.exists("/wavelet")) throw Error(fmt::format("{}: no /wavelet group", path));
  try {
    h.scheme = wavelet_scheme_from_string(r.attr_string("/wavelet", "scheme"));
    h.integrals = lifting_integrals_from_string(r.attr_string("/wavelet", "lifting_integrals"));
    h.filter = hierarchical_filter_from_string(r.attr_string("/hierarchy", "filter"));
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", path, e.what()));
  }
  const int L = h.greens.mesh.mesh.levels;
  const std::int64_t top = r.attr_int("/hierarchy", "top_level"), num = r.attr_int("/hierarchy", "num_levels");
  if (top < 0 || top > L || num != top + 1 || top != h.greens.level)
    throw Error(fmt::format("{}: /hierarchy top_level {} and num_levels {} do not fit a mesh of {} levels (/greens level {})", path, top,
                            num, L, h.greens.level));
  h.top_level = static_cast<int>(top);
  const std::string storage = r.attr_string("/hierarchy", "storage");
  h.dense = storage == "dense-float64";
  h.epsilon = r.attr_double("/hierarchy", "epsilon");
  if (!(h.epsilon >= 0) || !std::isfinite(h.epsilon)) throw Error(fmt::format("{}: /hierarchy epsilon is {}", path, h.epsilon));
  h.quantize_bits = static_cast<int>(r.attr_int("/hierarchy", "quantize_bits"));
  const char* expected = h.dense ? "dense-float64"
                         : h.quantize_bits == 0 ? "float32"
                         : h.quantize_bits == 8 ? "quantised-8"
                         : h.quantize_bits == 16 ? "quantised-16"
                                                 : "";
  if (storage != expected || (h.dense && h.quantize_bits != 0))
    throw Error(fmt::format("{}: /hierarchy storage '{}' with quantize_bits {}", path, storage, h.quantize_bits));

  const HierarchicalBasis H = hierarchical_basis(h);
  const DomainWavelets W = domain_wavelets(h);
  const std::int64_t n = h.greens.mesh.mesh.num_vertices(), nf = h.greens.num_free;
  h.levels.resize(static_cast<std::size_t>(top) + 1);
  for (int l = 0; l <= h.top_level; ++l) {
    HierLevel& lev = h.levels[static_cast<std::size_t>(l)];
    lev.level = l;
    const std::string g = level_group(l);
    if (!r.exists(g)) throw Error(fmt::format("{}: no {} group (the hierarchy must hold levels 0..{})", path, g, top));
    lev.column_vertices = r.read<std::int32_t>(g + "/column_vertices");
    if (lev.column_vertices != H.level_vertices(l))
      throw Error(fmt::format("{}: {}/column_vertices are not the {} free vertices of level {}", path, g, H.count(l), l));
    const std::int64_t c = static_cast<std::int64_t>(lev.column_vertices.size());
    const auto a = r.read_shape<double>(g + "/phi_integral", {static_cast<std::uint64_t>(c)});
    lev.phi_integral = Eigen::Map<const Eigen::VectorXd>(a.data(), c);
    const Eigen::VectorXd expect = H.integrals(l, h.greens.nodal_area);
    if (!lev.phi_integral.allFinite() || (lev.phi_integral - expect).cwiseAbs().maxCoeff() > 1e-9 * expect.cwiseAbs().maxCoeff())
      throw Error(fmt::format("{}: {}/phi_integral are not the integrals of the {} hierarchical basis", path, g, to_string(h.filter)));
    if (h.dense) {
      const std::vector<double> v = r.read_shape<double>(g + "/xi", {static_cast<std::uint64_t>(3 * c), static_cast<std::uint64_t>(3 * n)});
      lev.xi = Eigen::Map<const Eigen::MatrixXd>(v.data(), 3 * n, 3 * c);
      if (!lev.xi.allFinite()) throw Error(fmt::format("{}: {}/xi holds a value that is not finite", path, g));
    } else {
      lev.sparse.scheme = h.scheme;
      read_blocks(r, g, n, nf, c, L, h.quantize_bits, h.epsilon, lev);
      lev.counts = count_figures(W, lev.sparse, std::vector<bool>(static_cast<std::size_t>(c), true));
    }
  }
  return h;
}

}  // namespace gf::formats
