#include "formats/sparse_block_group.h"

#include <cmath>
#include <vector>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf::formats {

const char* sparse_storage_name(int quantize_bits) {
  return quantize_bits == 0 ? "float32" : quantize_bits == 8 ? "quantised-8" : "quantised-16";
}

namespace {
// Quantized values are stored offset-binary: stored = q + 2^(bits-1) (HDF5 unsigned 8 or 16 bits).
template <class U>
std::vector<U> offset_values(const std::vector<std::int16_t>& q, int bits) {
  std::vector<U> out(q.size());
  const int off = 1 << (bits - 1);
  for (std::size_t k = 0; k < q.size(); ++k) out[k] = static_cast<U>(q[k] + off);
  return out;
}

// Merges the per-domain quantized blocks into domain-row order, column by column.
std::vector<std::int16_t> merge_quantized(const QuantizedGreens& Q) {
  std::vector<std::int16_t> v;
  v.reserve(Q.free.values.size() + Q.fixed.values.size());
  for (std::int64_t j = 0; j < Q.free.block_cols(); ++j) {
    v.insert(v.end(), Q.free.values.begin() + 9 * Q.free.col_ptr[j], Q.free.values.begin() + 9 * Q.free.col_ptr[j + 1]);
    v.insert(v.end(), Q.fixed.values.begin() + 9 * Q.fixed.col_ptr[j],
             Q.fixed.values.begin() + 9 * Q.fixed.col_ptr[j + 1]);
  }
  return v;
}

// The integers offset-binary, and the scales as a c x 2 float32 matrix (column 0: free rows).
void write_quantized(h5::Writer& w, const std::string& group, const QuantizedGreens& quantized, int quantize_bits,
                     const h5::Dims& bdims, std::int64_t block_cols) {
  h5::DatasetOptions opt;
  opt.compress = true;
  const std::vector<std::int16_t> q = merge_quantized(quantized);
  if (quantize_bits == 8) {
    const auto v = offset_values<std::uint8_t>(q, 8);
    w.write(group + "/quantised_blocks", v.data(), bdims, opt);
  } else {
    const auto v = offset_values<std::uint16_t>(q, 16);
    w.write(group + "/quantised_blocks", v.data(), bdims, opt);
  }
  Eigen::MatrixXf scale(block_cols, 2);
  for (std::int64_t j = 0; j < block_cols; ++j) {
    scale(j, 0) = quantized.free.scale[static_cast<std::size_t>(j)];
    scale(j, 1) = quantized.fixed.scale[static_cast<std::size_t>(j)];
  }
  w.write_matrix(group + "/scale", scale);
}

// The column pointers and rows of the merged matrix, checked: pointers from 0, never decreasing;
// rows in range and ascending within each column.
SparseBlockColumns read_block_structure(const h5::Reader& r, const std::string& group, const SparseBlockShape& shape) {
  const std::string& path = r.name();
  const std::int64_t n = shape.block_rows, c = shape.block_cols;
  SparseBlockColumns all;
  all.block_rows = n;
  all.col_ptr = r.read_shape<std::int64_t>(group + "/col_ptr", {static_cast<std::uint64_t>(c + 1)});
  if (all.col_ptr.front() != 0) throw Error(fmt::format("{}: {}/col_ptr must start at 0", path, group));
  for (std::int64_t j = 0; j < c; ++j)
    if (all.col_ptr[j + 1] < all.col_ptr[j])
      throw Error(fmt::format("{}: {}/col_ptr decreases at column {}", path, group, j));
  const std::uint64_t nnz = static_cast<std::uint64_t>(all.col_ptr.back());
  all.row = r.read_shape<std::int32_t>(group + "/row", {nnz});
  for (std::int64_t j = 0; j < c; ++j)
    for (std::int64_t k = all.col_ptr[j]; k < all.col_ptr[j + 1]; ++k) {
      if (all.row[k] < 0 || all.row[k] >= n)
        throw Error(fmt::format("{}: {}/row holds row block {} of {}", path, group, all.row[k], n));
      if (k > all.col_ptr[j] && all.row[k] <= all.row[k - 1])
        throw Error(fmt::format("{}: {}/row is not ascending in column {}", path, group, j));
    }
  return all;
}

// The offset-binary integers of `group`, as signed q in [-qmax, qmax] (9 per block).
std::vector<std::int16_t> read_quantized_values(const h5::Reader& r, const std::string& group, std::uint64_t nnz,
                                                int quantize_bits) {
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
    if (x < -qmax || x > qmax)
      throw Error(fmt::format("{}: {}/quantised_blocks holds {} beyond +-{}", r.name(), group, x, qmax));
  return q;
}

// Splits the merged integers by domain: the same walk as split_domains, carrying the integers
// and the per-column, per-domain scales (`scale`: c x 2, row-major).
void split_quantized(const SparseBlockColumns& all, const std::vector<std::int16_t>& q, const std::vector<float>& scale,
                     std::int64_t num_free, int quantize_bits, QuantizedGreens& quantized) {
  const std::int64_t n = all.block_rows, c = all.block_cols(), nf = num_free;
  QuantizedBlockColumns* d[2] = {&quantized.free, &quantized.fixed};
  for (int k = 0; k < 2; ++k) {
    *d[k] = QuantizedBlockColumns{};
    d[k]->bits = quantize_bits;
    d[k]->block_rows = k == 0 ? nf : n - nf;
    d[k]->scale.resize(static_cast<std::size_t>(c));
  }
  for (std::int64_t j = 0; j < c; ++j) {
    for (std::int64_t k = all.col_ptr[j]; k < all.col_ptr[j + 1]; ++k) {
      const bool is_free = all.row[k] < nf;
      QuantizedBlockColumns& t = *d[is_free ? 0 : 1];
      t.row.push_back(static_cast<std::int32_t>(is_free ? all.row[k] : all.row[k] - nf));
      t.values.insert(t.values.end(), q.begin() + 9 * k, q.begin() + 9 * (k + 1));
    }
    for (int k = 0; k < 2; ++k) {
      d[k]->col_ptr.push_back(static_cast<std::int64_t>(d[k]->row.size()));
      d[k]->scale[static_cast<std::size_t>(j)] = scale[static_cast<std::size_t>(2 * j + k)];
    }
  }
}
}  // namespace

void write_sparse_block_group(h5::Writer& w, const std::string& group, const SparseGreens& sparse, int quantize_bits,
                              const QuantizedGreens& quantized, const GreensFigures& counts, int levels,
                              StorageAttributes storage) {
  const SparseBlockColumns all = merge_domains(sparse.free, sparse.fixed);
  w.attr(group, "epsilon", sparse.epsilon);
  w.attr(group, "level_epsilons", level_epsilons(levels, sparse.epsilon));
  if (sparse.selection != Selection::paper) {  // the paper's files stay as they were: no attribute means paper
    w.attr(group, "selection", std::string(to_string(sparse.selection)));
    w.attr(group, "rms_target", sparse.rms_target);
  }
  if (storage == StorageAttributes::in_group) {
    w.attr(group, "storage", std::string(sparse_storage_name(quantize_bits)));
    w.attr(group, "quantize_bits", static_cast<std::int64_t>(quantize_bits));
  }
  w.attr(group, "block_rows", all.block_rows);
  w.attr(group, "block_cols", all.block_cols());
  w.attr(group, "nnz", all.nnz());
  w.attr(group, "kept_free_per_level", sparse.free_stats.kept);
  w.attr(group, "total_free_per_level", sparse.free_stats.total);
  w.attr(group, "kept_fixed_per_level", sparse.fixed_stats.kept);
  w.attr(group, "total_fixed_per_level", sparse.fixed_stats.total);
  w.attr(group, "free_free_kept_blocks", counts.free_free.kept_blocks);
  w.attr(group, "free_free_dense_blocks", counts.free_free.dense_blocks);
  w.attr(group, "free_free_compression", counts.free_free.compression());
  w.attr(group, "fixed_rows_kept_blocks", counts.fixed_rows.kept_blocks);
  w.attr(group, "fixed_rows_dense_blocks", counts.fixed_rows.dense_blocks);
  w.write(group + "/col_ptr", all.col_ptr);
  w.write(group + "/row", all.row);
  const h5::Dims bdims{static_cast<std::uint64_t>(all.nnz()), 3, 3};
  if (quantize_bits == 0)
    w.write(group + "/blocks", all.blocks.data(), bdims);
  else
    write_quantized(w, group, quantized, quantize_bits, bdims, all.block_cols());
}

void read_sparse_block_group(const h5::Reader& r, const std::string& group, const SparseBlockShape& shape,
                             int quantize_bits, SparseGreens& sparse, QuantizedGreens& quantized) {
  const std::string& path = r.name();
  auto stat = [&](const char* name) {
    auto v = r.attr_ints(group, name);
    if (static_cast<int>(v.size()) != shape.levels + 1)
      throw Error(fmt::format("{}: {} {} must have {} entries", path, group, name, shape.levels + 1));
    return v;
  };
  sparse.selection = Selection::paper;
  sparse.rms_target = 0;
  if (r.has_attr(group, "selection")) {
    const std::string sel = r.attr_string(group, "selection");
    if (sel != "paper" && sel != "budget")
      throw Error(fmt::format("{}: {} selection '{}' (paper or budget)", path, group, sel));
    sparse.selection = sel == "paper" ? Selection::paper : Selection::budget;
    sparse.rms_target = r.attr_double(group, "rms_target");
    if (!(sparse.rms_target >= 0 && sparse.rms_target < 1))
      throw Error(fmt::format("{}: {} rms_target {} is not in [0, 1)", path, group, sparse.rms_target));
  }
  sparse.free_stats.kept = stat("kept_free_per_level");
  sparse.free_stats.total = stat("total_free_per_level");
  sparse.fixed_stats.kept = stat("kept_fixed_per_level");
  sparse.fixed_stats.total = stat("total_fixed_per_level");
  SparseBlockColumns all = read_block_structure(r, group, shape);
  const std::uint64_t nnz = static_cast<std::uint64_t>(all.nnz());
  if (quantize_bits == 0) {
    all.blocks = r.read_shape<float>(group + "/blocks", {nnz, 3, 3});
    for (float v : all.blocks)
      if (!std::isfinite(v)) throw Error(fmt::format("{}: {}/blocks holds a value that is not finite", path, group));
    split_domains(all, shape.num_free, sparse.free, sparse.fixed);
    return;
  }
  const std::vector<std::int16_t> q = read_quantized_values(r, group, nnz, quantize_bits);
  const auto scale = r.read_shape<float>(group + "/scale", {static_cast<std::uint64_t>(shape.block_cols), 2});
  for (float v : scale)
    if (!std::isfinite(v) || v < 0) throw Error(fmt::format("{}: {}/scale holds {}", path, group, v));
  split_quantized(all, q, scale, shape.num_free, quantize_bits, quantized);
  dequantize_greens(quantized, sparse);
}

}  // namespace gf::formats
