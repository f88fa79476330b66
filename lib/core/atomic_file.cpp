#include "gf/core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <mutex>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {
namespace {

// Temporary paths to remove if a signal ends the process. Fixed storage: the handler may only
// call async-signal-safe functions (unlink), so it reads plain char arrays.
constexpr int kSlots = 16;
constexpr std::size_t kPathMax = 4096;
std::array<std::array<char, kPathMax>, kSlots> g_paths{};
std::array<std::atomic<bool>, kSlots> g_used{};
std::mutex g_mutex;
std::once_flag g_handlers_once;

extern "C" void remove_temps_and_reraise(int sig) {
  for (int i = 0; i < kSlots; ++i)
    if (g_used[i].load()) ::unlink(g_paths[i].data());
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

void install_handlers() {
  for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGPIPE}) {
    struct sigaction old {};
    sigaction(sig, nullptr, &old);
    if (old.sa_handler == SIG_IGN) continue;  // respect nohup and the like
    struct sigaction sa {};
    sa.sa_handler = remove_temps_and_reraise;
    sigemptyset(&sa.sa_mask);
    sigaction(sig, &sa, nullptr);
  }
}

int register_temp(const std::string& path) {
  std::call_once(g_handlers_once, install_handlers);
  std::lock_guard lock(g_mutex);
  if (path.size() + 1 > kPathMax) return -1;
  for (int i = 0; i < kSlots; ++i) {
    if (!g_used[i].load()) {
      std::memcpy(g_paths[i].data(), path.c_str(), path.size() + 1);
      g_used[i].store(true);
      return i;
    }
  }
  return -1;
}

void unregister_temp(int slot) {
  if (slot < 0) return;
  std::lock_guard lock(g_mutex);
  g_used[slot].store(false);
}

std::string errno_text() { return std::strerror(errno); }

}  // namespace

TempOutput::TempOutput(std::string target) : target_(std::move(target)) {
  namespace fs = std::filesystem;
  const fs::path t(target_);
  const fs::path dir = t.has_parent_path() ? t.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw Error(fmt::format("{}: cannot write: folder {} does not exist", target_, dir.string()));
  temp_ = (dir / fmt::format(".{}.tmp.{}", t.filename().string(), ::getpid())).string();
  slot_ = register_temp(temp_);
}

TempOutput::~TempOutput() { discard(); }

void TempOutput::discard() {
  if (done_) return;
  ::unlink(temp_.c_str());
  unregister_temp(slot_);
  done_ = true;
}

void TempOutput::commit() {
  if (done_) throw Error(fmt::format("{}: output already committed or discarded", target_));
  const int fd = ::open(temp_.c_str(), O_RDONLY);
  if (fd < 0) {
    const std::string why = errno_text();
    discard();
    throw Error(fmt::format("{}: cannot reopen temporary output: {}", target_, why));
  }
  const int rc = ::fsync(fd);
  const std::string why = errno_text();
  ::close(fd);
  if (rc != 0) {
    discard();
    throw Error(fmt::format("{}: cannot flush output: {}", target_, why));
  }
  if (std::rename(temp_.c_str(), target_.c_str()) != 0) {
    const std::string why2 = errno_text();
    discard();
    throw Error(fmt::format("{}: cannot rename output into place: {}", target_, why2));
  }
  unregister_temp(slot_);
  done_ = true;
}

PendingOutput::PendingOutput(std::string path) : path_(std::move(path)) {
  if (path_ != "-") slot_ = register_temp(path_);
}

PendingOutput::~PendingOutput() {
  if (kept_ || path_ == "-") return;
  unregister_temp(slot_);
  ::unlink(path_.c_str());
}

void PendingOutput::keep() {
  unregister_temp(slot_);
  kept_ = true;
}

void write_stdout(std::string_view bytes) {
  std::size_t off = 0;
  std::fflush(stdout);
  while (off < bytes.size()) {
    const ssize_t n = ::write(STDOUT_FILENO, bytes.data() + off, bytes.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw Error(fmt::format("-: cannot write to standard output: {}", errno_text()));
    }
    off += static_cast<std::size_t>(n);
  }
}

void write_file_atomic(const std::string& path, std::string_view bytes) {
  if (path == "-") {
    write_stdout(bytes);
    return;
  }
  TempOutput out(path);
  {
    const int fd = ::open(out.temp_path().c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0) throw Error(fmt::format("{}: cannot create output: {}", path, errno_text()));
    std::size_t off = 0;
    while (off < bytes.size()) {
      const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
      if (n < 0) {
        if (errno == EINTR) continue;
        const std::string why = errno_text();
        ::close(fd);
        throw Error(fmt::format("{}: cannot write output: {}", path, why));
      }
      off += static_cast<std::size_t>(n);
    }
    if (::close(fd) != 0) throw Error(fmt::format("{}: cannot write output: {}", path, errno_text()));
  }
  out.commit();
}

std::string read_file_bytes(const std::string& path) {
  if (path == "-") {
    std::string data((std::istreambuf_iterator<char>(std::cin)), std::istreambuf_iterator<char>());
    if (std::cin.bad()) throw Error("-: read error on standard input");
    return data;
  }
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw Error(fmt::format("{}: is a folder, not a file", path));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("{}: cannot open: {}", path, errno_text()));
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw Error(fmt::format("{}: read error", path));
  return data;
}

}  // namespace gf
