// Shared by the libFuzzer targets in fuzz/ (built with -DGF_FUZZ=ON, clang; docs/hardening.md).
//
// A target passes the input to libgf the way a tool does and lets only gf::Error through: any
// other exception (std::length_error, std::out_of_range, a CGAL or Eigen exception...) means a
// reader or consumer did not check something, and is reported as a crash like a sanitizer error.
#pragma once
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "gf/core/error.h"
#include "gf/core/log.h"

extern "C" void openblas_set_num_threads(int);

namespace gf::fuzz {

inline void quiet_single_threaded() {
  set_verbosity(Verbosity::quiet);
  openblas_set_num_threads(1);
}

// A per-process scratch file on a RAM disk when there is one (/dev/shm), else in TMPDIR.
inline std::string scratch_file(const std::string& suffix) {
  const char* shm = "/dev/shm";
  const char* tmp = std::getenv("TMPDIR");
  const std::string dir = ::access(shm, W_OK) == 0 ? shm : (tmp ? tmp : "/tmp");
  return dir + "/gf-fuzz-" + std::to_string(::getpid()) + "-" + suffix;
}

inline void write_bytes(const std::string& path, const std::uint8_t* data, std::size_t size) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) {
    std::perror(path.c_str());
    std::abort();
  }
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
}

inline std::string corpus_file(const std::string& relative) { return std::string(GF_FUZZ_CORPUS) + "/" + relative; }

// The targets of one source differ by their program name (fuzz/CMakeLists.txt links one object
// file into several executables): "fuzz_h5_greens" with prefix "fuzz_h5_" gives "greens".
inline std::string program_suffix(char*** argv, const std::string& prefix) {
  const std::string p = (argv && *argv && (*argv)[0]) ? (*argv)[0] : "";
  const std::string base = p.substr(p.find_last_of('/') == std::string::npos ? 0 : p.find_last_of('/') + 1);
  if (base.rfind(prefix, 0) != 0) {
    std::fprintf(stderr, "gf-fuzz: program name '%s' does not start with '%s'\n", base.c_str(), prefix.c_str());
    std::abort();
  }
  return base.substr(prefix.size());
}

// Runs `body`; a gf::Error is an accepted refusal, anything else aborts (a finding).
template <class F>
int guarded(F&& body) {
  try {
    body();
  } catch (const gf::Error&) {
    // the clear refusal we want
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gf-fuzz: unexpected exception (not gf::Error): %s\n", e.what());
    std::abort();
  }
  return 0;
}

}  // namespace gf::fuzz
