#include "gf/wavelets/selective_reconstruction.h"

#include <algorithm>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

SelectiveReconstruction::SelectiveReconstruction(const SurfaceWaveletTransform& W)
    : W_(W), lifted_(is_lifted(W.scheme())), L_(W.levels()) {
  const std::int64_t n = W.size();
  slot0_.resize(static_cast<std::size_t>(n) + 1);
  std::int64_t slots = 0;
  for (std::int64_t j = 0; j < n; ++j) {
    slot0_[j] = slots;
    slots += lifted_ ? L_ - W.level(j) + 1 : 1;
  }
  slot0_[n] = slots;
  stamp_.assign(static_cast<std::size_t>(slots), 0);
  // Transpose the update stencils: odd m of level l updates parent a with σ_am; undoing it is
  // part of a's state at level l, i.e. of slot (a, l).
  child_ptr_.assign(static_cast<std::size_t>(slots) + 1, 0);
  if (lifted_) {
    for (std::int64_t m = W.level_counts()[0]; m < n; ++m) {
      const StencilRow u = W.update(m);
      for (int k = 0; k < u.size; ++k) ++child_ptr_[slot0_[u.index[k]] + W.level(m) - W.level(u.index[k]) + 1];
    }
    for (std::int64_t s = 0; s < slots; ++s) child_ptr_[s + 1] += child_ptr_[s];
    child_idx_.resize(static_cast<std::size_t>(child_ptr_.back()));
    child_w_.resize(child_idx_.size());
    std::vector<std::int64_t> fill(child_ptr_.begin(), child_ptr_.end() - 1);
    for (std::int64_t m = W.level_counts()[0]; m < n; ++m) {
      const StencilRow u = W.update(m);
      for (int k = 0; k < u.size; ++k) {
        const std::int64_t at = fill[slot0_[u.index[k]] + W.level(m) - W.level(u.index[k])]++;
        child_idx_[at] = static_cast<std::int32_t>(m);
        child_w_[at] = u.weight[k];
      }
    }
  }
}

void SelectiveReconstruction::forget() {
  evaluated_ = 0;
  if (++generation_ == 0) {
    std::fill(stamp_.begin(), stamp_.end(), 0u);
    generation_ = 1;
  }
}

void SelectiveReconstruction::set_coefficients(const double* x, int columns, std::int64_t stride, int vertex_stride) {
  if (columns < 1) throw Error(fmt::format("selective reconstruction: {} columns", columns));
  if (vertex_stride < 3) throw Error(fmt::format("selective reconstruction: vertex stride {}", vertex_stride));
  data_ = x;
  vertex_stride_ = vertex_stride;
  stride_ = stride ? stride : W_.rows();
  if (columns != columns_) {
    columns_ = columns;
    memo_.assign(static_cast<std::size_t>(slot0_.back() * 3 * columns_), 0.0);
  }
  forget();
}

void SelectiveReconstruction::set_coefficients(const Eigen::MatrixXd& X) {
  if (X.rows() != W_.rows())
    throw Error(fmt::format("selective reconstruction: {} rows for a domain of {} vertices (3 per vertex)", X.rows(),
                            W_.size()));
  set_coefficients(X.data(), static_cast<int>(X.cols()), X.rows());
}

void SelectiveReconstruction::set_column(const SparseBlockColumns& S, std::int64_t j) {
  if (S.block_rows != W_.size())
    throw Error(
        fmt::format("selective reconstruction: {} block rows for a domain of {} vertices", S.block_rows, W_.size()));
  if (j < 0 || j >= S.block_cols())
    throw Error(fmt::format("selective reconstruction: column {} of {}", j, S.block_cols()));
  const std::int64_t rows = W_.rows();
  if (buffer_.empty()) buffer_.assign(static_cast<std::size_t>(3 * rows), 0.0);
  for (std::int32_t i : buffer_rows_)
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) buffer_[3 * static_cast<std::int64_t>(i) + r + c * rows] = 0;
  buffer_rows_.clear();
  for (std::int64_t k = S.col_ptr[j]; k < S.col_ptr[j + 1]; ++k) {
    const std::int32_t i = S.row[k];
    buffer_rows_.push_back(i);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        buffer_[3 * static_cast<std::int64_t>(i) + r + c * rows] = S.blocks[9 * k + 3 * r + c];
  }
  set_coefficients(buffer_.data(), 3, rows);
}

const double* SelectiveReconstruction::eval(std::int32_t j, int l) {
  const int lv = W_.level(j);
  const std::int64_t s = slot0_[j] + (lifted_ ? l - lv : 0);
  const int nc = 3 * columns_;
  double* out = memo_.data() + s * nc;
  if (stamp_[s] == generation_) return out;
  if (!lifted_ || l == lv) {
    for (int c = 0; c < columns_; ++c)
      for (int r = 0; r < 3; ++r) out[3 * c + r] = coeff(j, r, c);
    const StencilRow p = W_.prediction(j);  // empty for base vertices
    for (int k = 0; k < p.size; ++k) {
      const double* v = eval(p.index[k], lv);
      const double w = p.weight[k];
      for (int t = 0; t < nc; ++t) out[t] += w * v[t];
    }
  } else {
    const double* prev = eval(j, l - 1);
    std::copy(prev, prev + nc, out);
    for (std::int64_t k = child_ptr_[s]; k < child_ptr_[s + 1]; ++k) {
      const std::int32_t m = child_idx_[k];
      const double w = child_w_[k];
      for (int c = 0; c < columns_; ++c)
        for (int r = 0; r < 3; ++r) out[3 * c + r] -= w * coeff(m, r, c);
    }
  }
  stamp_[s] = generation_;
  ++evaluated_;
  return out;
}

void SelectiveReconstruction::value(std::int64_t local, double* out) {
  if (!data_) throw Error("selective reconstruction: no coefficients set");
  if (local < 0 || local >= W_.size())
    throw Error(fmt::format("selective reconstruction: vertex {} of a {}-vertex domain", local, W_.size()));
  const double* v = eval(static_cast<std::int32_t>(local), lifted_ ? L_ : W_.level(local));
  std::copy(v, v + 3 * columns_, out);
}

Eigen::MatrixXd SelectiveReconstruction::value(std::int64_t local) {
  Eigen::MatrixXd v(3, columns_);
  value(local, v.data());
  return v;
}

Eigen::Matrix3d SelectiveReconstruction::block(std::int64_t local) {
  if (columns_ != 3)
    throw Error(fmt::format("selective reconstruction: a 3x3 block needs 3 columns, not {}", columns_));
  Eigen::Matrix3d b;
  value(local, b.data());
  return b;
}

Eigen::MatrixXd SelectiveReconstruction::values(const std::vector<std::int32_t>& locals) {
  Eigen::MatrixXd V(3 * static_cast<Eigen::Index>(locals.size()), columns_);
  Eigen::MatrixXd v(3, columns_);
  for (std::size_t i = 0; i < locals.size(); ++i) {
    value(locals[i], v.data());
    V.middleRows<3>(3 * static_cast<Eigen::Index>(i)) = v;
  }
  return V;
}

}  // namespace gf
