// Fuzz target: a gf HDF5 file reader on mutated file images (bit flips, truncation, spliced
// bytes), then what the consuming tool does with the result (h5_consumers.h). One executable per
// kind, fuzz_h5_mesh, _greens, _wavelet, _sparse, _frames (the program name gives the kind). The
// seeds are the tiny files of fuzz/corpus/fuzz_h5_<kind>/ (fuzz/make_corpus.sh).
//
// The bytes go to a scratch file (on /dev/shm) and through the path-taking reader, exactly the
// code a tool runs; HDF5's own metadata decoding is not instrumented, but every gf check after it is.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "fuzz_common.h"
#include "h5_consumers.h"

namespace {
std::string g_path;
gf::fuzz::H5Kind g_kind;
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char*** argv) {
  gf::fuzz::quiet_single_threaded();
  g_kind = gf::fuzz::kind_from_name(gf::fuzz::program_suffix(argv, "fuzz_h5_"));
  g_path = gf::fuzz::scratch_file("image.h5");
  std::atexit([] { std::remove(g_path.c_str()); });
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  gf::fuzz::write_bytes(g_path, data, size);
  return gf::fuzz::guarded([&] { gf::fuzz::consume(g_kind, g_path); });
}
