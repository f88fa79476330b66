#include "gf/core/log.h"

#include <unistd.h>

#include <cstdio>

namespace gf {
namespace {
Verbosity g_verbosity = Verbosity::normal;
}

void set_verbosity(Verbosity v) { g_verbosity = v; }
Verbosity verbosity() { return g_verbosity; }

void notice_str(const std::string& message) { fmt::print(stderr, "{}\n", message); }
void detail_str(const std::string& message) { fmt::print(stderr, "{}\n", message); }

Progress::Progress(std::string label, std::size_t total)
    : label_(std::move(label)),
      total_(total),
      active_(g_verbosity >= Verbosity::normal && isatty(STDERR_FILENO) && total > 0) {}

Progress::~Progress() { finish(); }

void Progress::update(std::size_t done) {
  if (!active_) return;
  const int percent = static_cast<int>(100.0 * static_cast<double>(done) / static_cast<double>(total_));
  if (percent == last_percent_) return;
  last_percent_ = percent;
  const int width = 40;
  const int filled = percent * width / 100;
  fmt::print(stderr, "\r{} [{:=<{}}{: <{}}] {:3d}%", label_, "", filled, "", width - filled, percent);
  std::fflush(stderr);
}

void Progress::finish() {
  if (!active_) return;
  update(total_);
  fmt::print(stderr, "\n");
  active_ = false;
}

}  // namespace gf
