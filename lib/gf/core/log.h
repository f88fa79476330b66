// Messages on stderr: notices (what a tool changed or decided for the user) and progress bars.
// Data never goes to stderr and messages never go to stdout.
#pragma once
#include <fmt/core.h>
#include <cstddef>
#include <string>

namespace gf {

enum class Verbosity { quiet = 0, normal = 1, verbose = 2 };
void set_verbosity(Verbosity v);
Verbosity verbosity();

void notice_str(const std::string& message);
void detail_str(const std::string& message);

// A notice: shown unless --quiet.
template <class... Args>
void notice(fmt::format_string<Args...> f, Args&&... args) {
  if (verbosity() >= Verbosity::normal) notice_str(fmt::format(f, std::forward<Args>(args)...));
}
// A detail: shown with --verbose.
template <class... Args>
void detail(fmt::format_string<Args...> f, Args&&... args) {
  if (verbosity() >= Verbosity::verbose) detail_str(fmt::format(f, std::forward<Args>(args)...));
}

// A progress bar drawn on stderr only when stderr is a terminal and not --quiet.
// Thread-compatible: call update() from one thread.
class Progress {
 public:
  Progress(std::string label, std::size_t total);
  ~Progress();
  void update(std::size_t done);
  void finish();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

 private:
  std::string label_;
  std::size_t total_;
  bool active_;
  int last_percent_ = -1;
};

}  // namespace gf
