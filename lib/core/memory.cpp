#include "gf/core/memory.h"

#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>

#include <sys/resource.h>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

std::int64_t peak_resident_bytes() {
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) != 0) return -1;
  return static_cast<std::int64_t>(usage.ru_maxrss) * 1024;  // Linux reports kilobytes
}

std::int64_t available_memory_bytes() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  std::int64_t kb = 0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024;
  return -1;
}

std::int64_t parse_byte_size(const std::string& text, const std::string& flag) {
  std::size_t pos = 0;
  double v = 0;
  try {
    v = std::stod(text, &pos);
  } catch (const std::exception&) {
    throw UsageError(fmt::format("{}: '{}' is not a size (e.g. 8G, 500M)", flag, text));
  }
  std::string suffix = text.substr(pos);
  for (auto& c : suffix) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (suffix.size() >= 2 && suffix.substr(suffix.size() - 2) == "IB")
    suffix.resize(suffix.size() - 2);
  else if (!suffix.empty() && suffix.back() == 'B')
    suffix.pop_back();
  double mult = 1;
  if (suffix == "K")
    mult = 1024.0;
  else if (suffix == "M")
    mult = 1024.0 * 1024;
  else if (suffix == "G")
    mult = 1024.0 * 1024 * 1024;
  else if (suffix == "T")
    mult = 1024.0 * 1024 * 1024 * 1024;
  else if (!suffix.empty())
    throw UsageError(fmt::format("{}: unknown size unit in '{}' (K, M, G, T)", flag, text));
  if (!(v > 0) || !std::isfinite(v)) throw UsageError(fmt::format("{}: '{}' must be a positive size", flag, text));
  return static_cast<std::int64_t>(v * mult);
}

std::string format_bytes(double b) {
  if (b >= 1e12) return fmt::format("{:.3g} TB", b / 1e12);
  if (b >= 1e9) return fmt::format("{:.3g} GB", b / 1e9);
  if (b >= 1e6) return fmt::format("{:.3g} MB", b / 1e6);
  if (b >= 1e3) return fmt::format("{:.3g} kB", b / 1e3);
  return fmt::format("{:.0f} B", b);
}

}  // namespace gf
