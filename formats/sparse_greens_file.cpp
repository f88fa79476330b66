#include "formats/sparse_greens_file.h"

#include <cmath>

#include <fmt/core.h>

#include "gf/error.h"

namespace gf::formats {

SparseGreensFile make_sparse_greens_file(const WaveletGreensFile& w, double epsilon, int quantize_bits) {
  if (quantize_bits != 0 && quantize_bits != 8 && quantize_bits != 16)
    throw UsageError(fmt::format("--quantize must be 8 or 16, not {}", quantize_bits));
  SparseGreensFile s;
  s.scheme = w.scheme;
  s.integrals = w.integrals;
  const DomainWavelets W = domain_wavelets(w);
  s.sparse = threshold_greens(W, w.greens.xi, w.reference_max, epsilon);
  s.quantize_bits = quantize_bits;
  if (quantize_bits) {
    s.quantised = quantise_greens(s.sparse, quantize_bits);
    dequantise_greens(s.quantised, s.sparse);
  }
  s.greens = w.greens;
  s.greens.xi.resize(0, 0);
  s.greens.responses.resize(0, 0);
  s.greens.float32 = false;
  s.counts = count_figures(W, s.sparse, free_columns(s.greens.column_vertices, *s.greens.mesh.support));
  return s;
}

DomainWavelets domain_wavelets(const SparseGreensFile& s) {
  return DomainWavelets(s.greens.mesh.mesh, *s.greens.mesh.support, s.scheme, s.integrals);
}

namespace {
// Quantised values are stored offset-binary: stored = q + 2^(bits-1) (HDF5 unsigned 8 or 16 bits).
template <class U>
std::vector<U> offset_values(const std::vector<std::int16_t>& q, int bits) {
  std::vector<U> out(q.size());
  const int off = 1 << (bits - 1);
  for (std::size_t k = 0; k < q.size(); ++k) out[k] = static_cast<U>(q[k] + off);
  return out;
}

// Merges the per-domain quantised blocks into domain-row order, column by column.
std::vector<std::int16_t> merge_quantised(const QuantisedGreens& Q) {
  std::vector<std::int16_t> v;
  v.reserve(Q.free.values.size() + Q.fixed.values.size());
  for (std::int64_t j = 0; j < Q.free.block_cols(); ++j) {
    v.insert(v.end(), Q.free.values.begin() + 9 * Q.free.col_ptr[j], Q.free.values.begin() + 9 * Q.free.col_ptr[j + 1]);
    v.insert(v.end(), Q.fixed.values.begin() + 9 * Q.fixed.col_ptr[j], Q.fixed.values.begin() + 9 * Q.fixed.col_ptr[j + 1]);
  }
  return v;
}
}  // namespace

void write_sparse_greens_file(const std::string& path, const SparseGreensFile& s, h5::Provenance provenance) {
  provenance.format = sparse_greens_format;
  provenance.version = sparse_greens_format_version;
  h5::Writer w(path);
  w.write_provenance(provenance);
  write_greens_groups(w, s.greens, false, false);
  w.create_group("/wavelet");
  w.attr("/wavelet", "scheme", std::string(to_string(s.scheme)));
  w.attr("/wavelet", "lifting_integrals", std::string(to_string(s.integrals)));
  w.attr("/wavelet", "transformed", std::string("/sparse (the kept blocks of W Xi), /greens/body_force (W B)"));

  const SparseBlockColumns all = merge_domains(s.sparse.free, s.sparse.fixed);
  const int L = s.greens.mesh.mesh.levels;
  w.create_group("/sparse");
  w.attr("/sparse", "epsilon", s.sparse.epsilon);
  w.attr("/sparse", "level_epsilons", level_epsilons(L, s.sparse.epsilon));
  w.attr("/sparse", "storage", std::string(s.quantize_bits == 0 ? "float32" : s.quantize_bits == 8 ? "quantised-8" : "quantised-16"));
  w.attr("/sparse", "quantize_bits", static_cast<std::int64_t>(s.quantize_bits));
  w.attr("/sparse", "block_rows", all.block_rows);
  w.attr("/sparse", "block_cols", all.block_cols());
  w.attr("/sparse", "nnz", all.nnz());
  w.attr("/sparse", "kept_free_per_level", s.sparse.free_stats.kept);
  w.attr("/sparse", "total_free_per_level", s.sparse.free_stats.total);
  w.attr("/sparse", "kept_fixed_per_level", s.sparse.fixed_stats.kept);
  w.attr("/sparse", "total_fixed_per_level", s.sparse.fixed_stats.total);
  w.attr("/sparse", "free_free_kept_blocks", s.counts.free_free.kept_blocks);
  w.attr("/sparse", "free_free_dense_blocks", s.counts.free_free.dense_blocks);
  w.attr("/sparse", "free_free_compression", s.counts.free_free.compression());
  w.attr("/sparse", "fixed_rows_kept_blocks", s.counts.fixed_rows.kept_blocks);
  w.attr("/sparse", "fixed_rows_dense_blocks", s.counts.fixed_rows.dense_blocks);
  w.write("/sparse/col_ptr", all.col_ptr);
  w.write("/sparse/row", all.row);
  const h5::Dims bdims{static_cast<std::uint64_t>(all.nnz()), 3, 3};
  if (s.quantize_bits == 0) {
    w.write("/sparse/blocks", all.blocks.data(), bdims);
  } else {
    h5::DatasetOptions opt;
    opt.compress = true;
    const std::vector<std::int16_t> q = merge_quantised(s.quantised);
    if (s.quantize_bits == 8) {
      const auto v = offset_values<std::uint8_t>(q, 8);
      w.write("/sparse/quantised_blocks", v.data(), bdims, opt);
    } else {
      const auto v = offset_values<std::uint16_t>(q, 16);
      w.write("/sparse/quantised_blocks", v.data(), bdims, opt);
    }
    Eigen::MatrixXf scale(all.block_cols(), 2);
    for (std::int64_t j = 0; j < all.block_cols(); ++j) {
      scale(j, 0) = s.quantised.free.scale[j];
      scale(j, 1) = s.quantised.fixed.scale[j];
    }
    w.write_matrix("/sparse/scale", scale);
  }
  w.commit();
}

SparseGreensFile read_sparse_greens_file(const std::string& path) {
  h5::Reader r(path);
  return read_sparse_greens(r);
}

SparseGreensFile read_sparse_greens(const h5::Reader& r) {
  const std::string& path = r.name();
  r.require_format(sparse_greens_format, sparse_greens_format_version);
  SparseGreensFile s;
  s.greens = read_greens_groups(r, false, false);
  if (!r.exists("/wavelet") || !r.exists("/sparse")) throw Error(fmt::format("{}: no /wavelet or /sparse group", path));
  try {
    s.scheme = wavelet_scheme_from_string(r.attr_string("/wavelet", "scheme"));
    s.integrals = lifting_integrals_from_string(r.attr_string("/wavelet", "lifting_integrals"));
  } catch (const Error& e) {
    throw Error(fmt::format("{}: /wavelet: {}", path, e.what()));
  }
  const std::int64_t n = s.greens.mesh.mesh.num_vertices(), nf = s.greens.num_free;
  const std::int64_t c = static_cast<std::int64_t>(s.greens.column_vertices.size());
  const int L = s.greens.mesh.mesh.levels;
  s.sparse.scheme = s.scheme;
  s.sparse.epsilon = r.attr_double("/sparse", "epsilon");
  if (!(s.sparse.epsilon >= 0) || !std::isfinite(s.sparse.epsilon))
    throw Error(fmt::format("{}: /sparse epsilon is {}", path, s.sparse.epsilon));
  s.quantize_bits = static_cast<int>(r.attr_int("/sparse", "quantize_bits"));
  if (s.quantize_bits != 0 && s.quantize_bits != 8 && s.quantize_bits != 16)
    throw Error(fmt::format("{}: /sparse quantize_bits is {} (0, 8 or 16)", path, s.quantize_bits));
  auto stat = [&](const char* name) {
    auto v = r.attr_ints("/sparse", name);
    if (static_cast<int>(v.size()) != L + 1) throw Error(fmt::format("{}: /sparse {} must have {} entries", path, name, L + 1));
    return v;
  };
  s.sparse.free_stats.kept = stat("kept_free_per_level");
  s.sparse.free_stats.total = stat("total_free_per_level");
  s.sparse.fixed_stats.kept = stat("kept_fixed_per_level");
  s.sparse.fixed_stats.total = stat("total_fixed_per_level");

  SparseBlockColumns all;
  all.block_rows = n;
  all.col_ptr = r.read_shape<std::int64_t>("/sparse/col_ptr", {static_cast<std::uint64_t>(c + 1)});
  if (all.col_ptr.front() != 0) throw Error(fmt::format("{}: /sparse/col_ptr must start at 0", path));
  for (std::int64_t j = 0; j < c; ++j)
    if (all.col_ptr[j + 1] < all.col_ptr[j]) throw Error(fmt::format("{}: /sparse/col_ptr decreases at column {}", path, j));
  const std::uint64_t nnz = static_cast<std::uint64_t>(all.col_ptr.back());
  all.row = r.read_shape<std::int32_t>("/sparse/row", {nnz});
  for (std::int64_t j = 0; j < c; ++j)
    for (std::int64_t k = all.col_ptr[j]; k < all.col_ptr[j + 1]; ++k) {
      if (all.row[k] < 0 || all.row[k] >= n)
        throw Error(fmt::format("{}: /sparse/row holds row block {} of {}", path, all.row[k], n));
      if (k > all.col_ptr[j] && all.row[k] <= all.row[k - 1])
        throw Error(fmt::format("{}: /sparse/row is not ascending in column {}", path, j));
    }
  if (s.quantize_bits == 0) {
    all.blocks = r.read_shape<float>("/sparse/blocks", {nnz, 3, 3});
    for (float v : all.blocks)
      if (!std::isfinite(v)) throw Error(fmt::format("{}: /sparse/blocks holds a value that is not finite", path));
    split_domains(all, nf, s.sparse.free, s.sparse.fixed);
  } else {
    std::vector<std::int16_t> q(static_cast<std::size_t>(9 * nnz));
    const int off = 1 << (s.quantize_bits - 1), qmax = off - 1;
    if (s.quantize_bits == 8) {
      const auto v = r.read_shape<std::uint8_t>("/sparse/quantised_blocks", {nnz, 3, 3});
      for (std::size_t k = 0; k < v.size(); ++k) q[k] = static_cast<std::int16_t>(static_cast<int>(v[k]) - off);
    } else {
      const auto v = r.read_shape<std::uint16_t>("/sparse/quantised_blocks", {nnz, 3, 3});
      for (std::size_t k = 0; k < v.size(); ++k) q[k] = static_cast<std::int16_t>(static_cast<int>(v[k]) - off);
    }
    for (auto x : q)
      if (x < -qmax || x > qmax) throw Error(fmt::format("{}: /sparse/quantised_blocks holds {} beyond +-{}", path, x, qmax));
    const auto scale = r.read_shape<float>("/sparse/scale", {static_cast<std::uint64_t>(c), 2});
    for (float v : scale)
      if (!std::isfinite(v) || v < 0) throw Error(fmt::format("{}: /sparse/scale holds {}", path, v));
    // Split by domain: the same walk as split_domains, carrying the integers.
    QuantisedBlockColumns* d[2] = {&s.quantised.free, &s.quantised.fixed};
    for (int k = 0; k < 2; ++k) {
      *d[k] = QuantisedBlockColumns{};
      d[k]->bits = s.quantize_bits;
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
        d[k]->scale[j] = scale[static_cast<std::size_t>(2 * j + k)];
      }
    }
    dequantise_greens(s.quantised, s.sparse);
  }
  // The counts follow from the blocks; they need the domains' levels.
  const DomainWavelets W = domain_wavelets(s);
  s.counts = count_figures(W, s.sparse, free_columns(s.greens.column_vertices, *s.greens.mesh.support));
  return s;
}

}  // namespace gf::formats
