// Block columns (three scalar columns each) of a tall matrix, visited in order one batch at a time:
// what the budget selection (gf/wavelets/coefficient_selection.h) and the streamed compression
// (gf/models/compressed_models.h) pass over, so that a matrix larger than memory can live in a
// scratch file while only a batch of it is in memory.
//
// Values are whatever the matrix holds (wavelet GF columns: E-scaled, formats/gf-greens.md).
#pragma once
#include <cstdint>
#include <functional>
#include <string>

#include <Eigen/Core>

namespace gf {

class BlockColumnSource {
 public:
  // visit(first, X): X (rows() x 3k) holds block columns [first, first + k).
  using Visit = std::function<void(Eigen::Index first, const Eigen::Ref<const Eigen::MatrixXd>& columns)>;
  virtual ~BlockColumnSource() = default;
  virtual Eigen::Index rows() const = 0;
  virtual Eigen::Index block_cols() const = 0;
  // Calls visit for consecutive batches covering every block column, in ascending order.
  virtual void for_each(const Visit& visit) const = 0;
};

// A matrix in memory (rows x 3c): one batch, the matrix itself (no copy).
class MatrixBlockColumns final : public BlockColumnSource {
 public:
  explicit MatrixBlockColumns(const Eigen::Ref<const Eigen::MatrixXd>& m) : m_(m) {}
  Eigen::Index rows() const override { return m_.rows(); }
  Eigen::Index block_cols() const override { return m_.cols() / 3; }
  void for_each(const Visit& visit) const override { visit(0, m_); }

 private:
  Eigen::Ref<const Eigen::MatrixXd> m_;
};

// A scratch file of `block_cols` block columns of `rows` doubles each (column-major float64), written
// in order by append() and read back by for_each() in batches of `read_batch` block columns.
// The file is unlinked as soon as it is made: nothing is left on disk after the object goes, whatever
// ends the process. Throws gf::Error naming the directory when it cannot hold the file (the space is
// checked before anything is written), and naming the file when a write or read fails (a disk that
// fills). Not thread-safe.
class ScratchBlockColumns final : public BlockColumnSource {
 public:
  ScratchBlockColumns(const std::string& directory, Eigen::Index rows, Eigen::Index block_cols,
                      Eigen::Index read_batch);
  ~ScratchBlockColumns() override;
  ScratchBlockColumns(const ScratchBlockColumns&) = delete;
  ScratchBlockColumns& operator=(const ScratchBlockColumns&) = delete;

  // Appends the next block columns (rows() x 3k). Throws gf::Error past block_cols() or on a short write.
  void append(const Eigen::Ref<const Eigen::MatrixXd>& columns);
  Eigen::Index appended() const { return appended_; }

  Eigen::Index rows() const override { return rows_; }
  Eigen::Index block_cols() const override { return block_cols_; }
  // Throws gf::Error unless every block column was appended.
  void for_each(const Visit& visit) const override;

  static std::int64_t bytes(Eigen::Index rows, Eigen::Index block_cols) {
    return static_cast<std::int64_t>(rows) * 3 * block_cols * 8;
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
  Eigen::Index rows_, block_cols_, read_batch_, appended_ = 0;
  mutable Eigen::MatrixXd buffer_;
};

// Bytes free for an unprivileged writer on the file system of `directory`; -1 when unknown.
std::int64_t available_disk_bytes(const std::string& directory);

}  // namespace gf
