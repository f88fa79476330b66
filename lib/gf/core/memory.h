// Memory planning: what the machine can give, and sizes as users write them ("8G", "500M").
#pragma once
#include <cstdint>
#include <string>

namespace gf {

// MemAvailable from /proc/meminfo (bytes), or -1 when unknown.
std::int64_t available_memory_bytes();
// The process's peak resident set so far (getrusage's ru_maxrss, bytes), or -1 when unknown: what a
// run really took, beside what its memory plan predicted.
std::int64_t peak_resident_bytes();
// "123", "64K", "500M", "8G", "1.5T" (powers of 1024; a trailing B or iB is allowed). Throws
// UsageError naming `flag`.
std::int64_t parse_byte_size(const std::string& text, const std::string& flag);
// "1.23 GB" (powers of 1000, as users read them).
std::string format_bytes(double bytes);

}  // namespace gf
