#include "gf/precompute/compressed_part.h"

#include <cstdint>
#include <cstring>
#include <type_traits>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

namespace {

constexpr char kMagic[8] = {'g', 'f', '-', 'p', 'a', 'r', 't', '1'};

class Writer {
 public:
  void magic() {
    for (char c : kMagic) value(c);
  }
  template <class T>
  void value(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const std::byte*>(&v);
    out_.insert(out_.end(), p, p + sizeof(T));
  }
  void index(const Eigen::Index& v) { value(static_cast<std::int64_t>(v)); }
  template <class E>
  void enumeration(const E& e, E) {
    value(static_cast<int>(e));
  }
  void flag(const bool& b) { value(static_cast<std::uint8_t>(b)); }
  template <class T>
  void vector(const std::vector<T>& v) {
    value(static_cast<std::int64_t>(v.size()));
    const auto* p = reinterpret_cast<const std::byte*>(v.data());
    out_.insert(out_.end(), p, p + v.size() * sizeof(T));
  }
  template <class M>
  void matrix(const M& m) {
    value(static_cast<std::int64_t>(m.rows()));
    value(static_cast<std::int64_t>(m.cols()));
    const auto* p = reinterpret_cast<const std::byte*>(m.data());
    out_.insert(out_.end(), p, p + static_cast<std::size_t>(m.size()) * sizeof(double));
  }
  void column(const Eigen::VectorXd& v) { matrix(v); }
  void matrices(const std::vector<Eigen::MatrixXd>& ms) {
    value(static_cast<std::int64_t>(ms.size()));
    for (const Eigen::MatrixXd& m : ms) matrix(m);
  }
  void blocks(const SparseBlockColumns& s) {
    value(s.block_rows);
    vector(s.col_ptr);
    vector(s.row);
    vector(s.blocks);
  }
  void blocks(const QuantizedBlockColumns& q) {
    value(q.bits);
    value(q.block_rows);
    vector(q.col_ptr);
    vector(q.row);
    vector(q.values);
    vector(q.scale);
  }
  void stats(const ThresholdStats& s) {
    vector(s.kept);
    vector(s.total);
  }
  std::vector<std::byte> take() { return std::move(out_); }

 private:
  std::vector<std::byte> out_;
};

class Reader {
 public:
  Reader(const std::vector<std::byte>& in, const std::string& from) : in_(in), from_(from) {}
  void magic() {
    for (char c : kMagic) {
      char got = 0;
      value(got);
      if (got != c) fail("no part's magic");
    }
  }
  template <class T>
  void value(T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    std::memcpy(&v, take(sizeof(T)), sizeof(T));
  }
  void index(Eigen::Index& v) {
    std::int64_t i = 0;
    value(i);
    v = static_cast<Eigen::Index>(i);
  }
  template <class E>
  void enumeration(E& e, E last) {
    int i = 0;
    value(i);
    if (i < 0 || i > static_cast<int>(last)) fail(fmt::format("an enumerator {} beyond {}", i, static_cast<int>(last)));
    e = static_cast<E>(i);
  }
  void flag(bool& b) {
    std::uint8_t u = 0;
    value(u);
    b = u != 0;
  }
  template <class T>
  void vector(std::vector<T>& v) {
    const std::int64_t n = count(sizeof(T));
    v.resize(static_cast<std::size_t>(n));
    if (n > 0)
      std::memcpy(v.data(), take(static_cast<std::size_t>(n) * sizeof(T)), static_cast<std::size_t>(n) * sizeof(T));
  }
  void matrix(Eigen::MatrixXd& m) {
    std::int64_t rows = 0, cols = 0;
    value(rows);
    value(cols);
    if (rows < 0 || cols < 0 || (cols > 0 && rows > static_cast<std::int64_t>(left() / sizeof(double)) / cols))
      fail(fmt::format("a {} x {} matrix", rows, cols));
    m.resize(rows, cols);
    if (m.size() > 0)
      std::memcpy(m.data(), take(static_cast<std::size_t>(m.size()) * sizeof(double)),
                  static_cast<std::size_t>(m.size()) * sizeof(double));
  }
  void column(Eigen::VectorXd& v) {
    Eigen::MatrixXd m;
    matrix(m);
    if (m.cols() != 1) fail(fmt::format("a {} x {} matrix for a column", m.rows(), m.cols()));
    v = m.col(0);
  }
  void matrices(std::vector<Eigen::MatrixXd>& ms) {
    const std::int64_t n = count(16);  // each at least its two sizes
    ms.resize(static_cast<std::size_t>(n));
    for (Eigen::MatrixXd& m : ms) matrix(m);
  }
  void blocks(SparseBlockColumns& s) {
    value(s.block_rows);
    vector(s.col_ptr);
    vector(s.row);
    vector(s.blocks);
    if (s.col_ptr.empty() || s.col_ptr.front() != 0 || s.col_ptr.back() != static_cast<std::int64_t>(s.row.size()) ||
        s.blocks.size() != 9 * s.row.size())
      fail("kept blocks whose column pointers, rows and values disagree");
  }
  void blocks(QuantizedBlockColumns& q) {
    value(q.bits);
    value(q.block_rows);
    vector(q.col_ptr);
    vector(q.row);
    vector(q.values);
    vector(q.scale);
    if (q.col_ptr.empty() || q.col_ptr.front() != 0 || q.col_ptr.back() != static_cast<std::int64_t>(q.row.size()) ||
        q.values.size() != 9 * q.row.size())
      fail("quantized blocks whose column pointers, rows and values disagree");
  }
  void stats(ThresholdStats& s) {
    vector(s.kept);
    vector(s.total);
  }
  std::size_t left() const { return in_.size() - at_; }
  [[noreturn]] void fail(const std::string& what) const {
    throw Error(
        fmt::format("{}: its part of the model is not whole ({} at byte {} of {})", from_, what, at_, in_.size()));
  }

 private:
  const std::byte* take(std::size_t n) {
    if (n > left()) fail(fmt::format("{} bytes wanted, {} left", n, left()));
    const std::byte* p = in_.data() + at_;
    at_ += n;
    return p;
  }
  std::int64_t count(std::size_t element) {
    std::int64_t n = 0;
    value(n);
    if (n < 0 || static_cast<std::uint64_t>(n) > left() / element) fail(fmt::format("a count of {}", n));
    return n;
  }
  const std::vector<std::byte>& in_;
  const std::string& from_;
  std::size_t at_ = 0;
};

// Every field of a part in the one order of the layout: the writer and the reader both walk it, so
// that they cannot disagree. A reader's methods check what they read; a writer's append.
template <class Io, class Part>
void walk(Io& io, Part& part) {
  auto& m = part.model;
  io.magic();
  io.index(m.first);
  io.index(m.count);
  io.enumeration(m.sparse.scheme, WaveletScheme::lifted_butterfly);
  io.enumeration(m.sparse.selection, Selection::budget);
  io.value(m.sparse.epsilon);
  io.value(m.sparse.rms_target);
  io.blocks(m.sparse.free);
  io.blocks(m.sparse.fixed);
  io.stats(m.sparse.free_stats);
  io.stats(m.sparse.fixed_stats);
  io.blocks(m.quantized.free);
  io.blocks(m.quantized.fixed);
  io.vector(m.error_terms);
  io.column(m.column_error);
  io.value(m.near_field_blocks);
  io.value(part.solves.rim.change);
  io.value(part.solves.rim.base);
  io.flag(part.solves.rim.any_load);
  io.index(part.solves.solved_columns);
  io.value(part.solves.right_hand_sides);
  io.value(part.solves.hmatrix_max_residual);
  io.matrices(part.sampled);
}

}  // namespace

std::vector<std::byte> encode_part(const CompressedPart& part) {
  Writer w;
  walk(w, part);
  return w.take();
}

CompressedPart decode_part(const std::vector<std::byte>& bytes, const std::string& from) {
  Reader r(bytes, from);
  CompressedPart part;
  walk(r, part);
  if (r.left() != 0) r.fail(fmt::format("{} bytes after the part", r.left()));
  const StreamedModelPart& m = part.model;
  if (m.count < 0 || m.sparse.free.block_cols() != m.count || m.sparse.fixed.block_cols() != m.count ||
      m.column_error.size() != m.count)
    r.fail(fmt::format("{} block columns announced, {} and {} sent", m.count, m.sparse.free.block_cols(),
                       m.sparse.fixed.block_cols()));
  return part;
}

}  // namespace gf
