#include "gf/core/block_columns.h"

#include <fcntl.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/core/memory.h"

namespace gf {

std::int64_t available_disk_bytes(const std::string& directory) {
  struct statvfs st {};
  if (statvfs(directory.c_str(), &st) != 0) return -1;
  return static_cast<std::int64_t>(st.f_bavail) * static_cast<std::int64_t>(st.f_frsize);
}

ScratchBlockColumns::ScratchBlockColumns(const std::string& directory, Eigen::Index rows, Eigen::Index block_cols,
                                         Eigen::Index read_batch)
    : rows_(rows), block_cols_(block_cols), read_batch_(std::max<Eigen::Index>(read_batch, 1)) {
  const std::string dir = directory.empty() ? "." : directory;
  const std::int64_t need = bytes(rows, block_cols);
  const std::int64_t have = available_disk_bytes(dir);
  if (have >= 0 && need > have)
    throw Error(
        fmt::format("{}: the scratch file of the wavelet GF columns needs {}, but only {} is free there "
                    "(give another directory with --scratch, or the paper's rule, which needs none)",
                    dir, format_bytes(static_cast<double>(need)), format_bytes(static_cast<double>(have))));
  std::vector<char> name(dir.begin(), dir.end());
  const std::string tail = "/gf-scratch-XXXXXX";
  name.insert(name.end(), tail.begin(), tail.end());
  name.push_back('\0');
  fd_ = mkstemp(name.data());
  if (fd_ < 0) throw Error(fmt::format("{}: cannot make a scratch file: {}", dir, std::strerror(errno)));
  path_ = name.data();
  unlink(path_.c_str());  // gone from the directory now; the space is freed when fd_ closes
}

ScratchBlockColumns::~ScratchBlockColumns() {
  if (fd_ >= 0) close(fd_);
}

namespace {
void write_all(int fd, const double* data, std::size_t count, const std::string& path) {
  const char* p = reinterpret_cast<const char*>(data);
  std::size_t left = count * sizeof(double);
  while (left > 0) {
    const ssize_t w = write(fd, p, left);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0)
      throw Error(fmt::format("{}: writing the scratch file of the wavelet GF columns failed: {}", path,
                              w < 0 ? std::strerror(errno) : "no space written"));
    p += w;
    left -= static_cast<std::size_t>(w);
  }
}
}  // namespace

void ScratchBlockColumns::append(const Eigen::Ref<const Eigen::MatrixXd>& columns) {
  if (columns.rows() != rows_ || columns.cols() % 3 != 0)
    throw Error(
        fmt::format("{}: appending {} x {} to block columns of {} rows", path_, columns.rows(), columns.cols(), rows_));
  const Eigen::Index k = columns.cols() / 3;
  if (appended_ + k > block_cols_)
    throw Error(fmt::format("{}: {} block columns appended to {} of {}", path_, k, appended_, block_cols_));
  if (columns.outerStride() == rows_)
    write_all(fd_, columns.data(), static_cast<std::size_t>(rows_ * columns.cols()), path_);
  else
    for (Eigen::Index c = 0; c < columns.cols(); ++c)
      write_all(fd_, columns.col(c).data(), static_cast<std::size_t>(rows_), path_);
  appended_ += k;
}

void ScratchBlockColumns::for_each(const Visit& visit) const {
  if (appended_ != block_cols_)
    throw Error(fmt::format("{}: {} of {} block columns were written", path_, appended_, block_cols_));
  for (Eigen::Index first = 0; first < block_cols_; first += read_batch_) {
    const Eigen::Index k = std::min(read_batch_, block_cols_ - first);
    buffer_.resize(rows_, 3 * k);
    char* p = reinterpret_cast<char*>(buffer_.data());
    std::size_t left = static_cast<std::size_t>(rows_ * 3 * k) * sizeof(double);
    off_t at = static_cast<off_t>(rows_ * 3 * first) * static_cast<off_t>(sizeof(double));
    while (left > 0) {
      const ssize_t r = pread(fd_, p, left, at);
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0)
        throw Error(fmt::format("{}: reading the scratch file back failed: {}", path_,
                                r < 0 ? std::strerror(errno) : "it is shorter than written"));
      p += r;
      at += r;
      left -= static_cast<std::size_t>(r);
    }
    visit(first, buffer_);
  }
}

}  // namespace gf
