// Hardening (docs/hardening.md): damaged files and full disks. A flipped byte in any file kind is a clear
// checksum error and the consuming tool writes nothing; a sweep of single-byte flips over whole
// files never yields a silently different file; a full disk is a clear error and leaves no
// partial output or temporary file. (Interrupts: test_hardening_signals.cpp; numerical faults:
// test_hardening_capacitance.cpp.)
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "formats/frames_file.h"
#include "formats/greens_file.h"
#include "formats/hdf5_diff.h"
#include "formats/hdf5_file.h"
#include "formats/mesh_file.h"
#include "formats/sparse_greens_file.h"
#include "formats/wavelet_greens_file.h"
#include "gf/core/error.h"
#include "test_support.h"

using namespace gf;
using gf::test::run;
using gf::test::scratch;
using gf::test::tool;
namespace fs = std::filesystem;

namespace {

struct Files {
  std::string mesh, greens, wavelet, sparse, sparse_q8, frames, scenario;
};

// The icosahedron at L = 1 (42 vertices) through every tool: small files, every kind.
const Files& files() {
  static const Files f = [] {
    Files out;
    out.mesh = scratch("h.mesh.h5");
    out.greens = scratch("h.greens.h5");
    out.wavelet = scratch("h.wavelet.h5");
    out.sparse = scratch("h.sparse.h5");
    out.sparse_q8 = scratch("h.q8.sparse.h5");
    out.frames = scratch("h.frames.h5");
    out.scenario = scratch("h.scenario.txt");
    gf::test::write_text(out.scenario,
                         "displace 5 0 0 -0.05\nsolve\nprobe sphere 0 0.2 1.1 0.3\nsolve\nrelease 5\nsolve\n");
    const std::string ico = gf::test::source_path("examples/icosahedron.obj");
    for (const std::string& cmd :
         {tool("gf-subdivide") + " " + ico + " --levels 1 --fix lowest:0.3 -q -o " + out.mesh,
          tool("gf-precompute") + " " + out.mesh + " -q -o " + out.greens,
          tool("gf-wavelet") + " " + out.greens + " -q -o " + out.wavelet,
          tool("gf-threshold") + " " + out.wavelet + " -e 0.05 -q -o " + out.sparse,
          tool("gf-threshold") + " " + out.wavelet + " -e 0.05 --quantize 8 -q -o " + out.sparse_q8,
          tool("gf-simulate") + " " + out.greens + " --scenario " + out.scenario + " --no-timings -q -o " +
              out.frames}) {
      const auto r = run(cmd);
      if (r.exit_code != 0) throw std::runtime_error(cmd + ": " + r.err);
    }
    return out;
  }();
  return f;
}

// Files in `dir` whose name holds ".tmp." (atomic_file.h's temporaries).
std::vector<std::string> temporaries(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp.") != std::string::npos) out.push_back(e.path().string());
  return out;
}

std::string fresh_dir(const std::string& name) {
  const std::string d = scratch(name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A copy of `src` with one byte flipped inside the stored value `needle` (the first occurrence).
std::string flipped_copy(const std::string& src, const std::string& needle, const std::string& dst) {
  std::string bytes = gf::test::read_text(src);
  const std::size_t at = bytes.find(needle);
  if (at == std::string::npos) throw std::runtime_error(src + ": value not found in the file");
  bytes[at + needle.size() / 2] ^= 0x04;
  gf::test::write_text(dst, bytes);
  return dst;
}

template <class T>
std::string bytes_of(T x) {
  return std::string(reinterpret_cast<const char*>(&x), sizeof x);
}

// The element of largest magnitude of a dataset, as stored (float64 or float32): distinctive bytes.
template <class T>
std::string distinctive(const std::string& file, const std::string& dataset) {
  const std::vector<T> v = h5::Reader(file).read<T>(dataset);
  const auto it = std::max_element(v.begin(), v.end(), [](T a, T b) { return std::abs(a) < std::abs(b); });
  return bytes_of(*it);
}

struct Case {
  const char* kind;
  std::string file;
  std::string needle;    // bytes of a stored value to damage
  std::string consumer;  // command line with OUT for the output file
};

}  // namespace

// For every kind: one flipped byte inside a dataset's stored values. The consuming tool fails with
// exit 1 and a message naming the file and "checksum mismatch", and leaves neither its output nor
// a temporary file.
TEST(Hardening, AFlippedByteInEachFileKindIsAChecksumErrorAndTheConsumerWritesNothing) {
  const Files& f = files();
  const std::vector<Case> cases = {
      {"gf-mesh", f.mesh, distinctive<double>(f.mesh, "/mesh/vertices"), tool("gf-precompute") + " IN -q -o OUT"},
      {"gf-greens", f.greens, distinctive<double>(f.greens, "/greens/xi"), tool("gf-wavelet") + " IN -q -o OUT"},
      {"gf-greens (simulated)", f.greens, distinctive<double>(f.greens, "/greens/xi"),
       tool("gf-simulate") + " IN --scenario " + f.scenario + " -q -o OUT"},
      {"gf-wavelet-greens", f.wavelet, distinctive<double>(f.wavelet, "/greens/xi"),
       tool("gf-threshold") + " IN -e 0.1 -q -o OUT"},
      {"gf-sparse-greens", f.sparse, distinctive<float>(f.sparse, "/sparse/blocks"),
       tool("gf-simulate") + " IN --scenario " + f.scenario + " -q -o OUT"},
      {"gf-sparse-greens (quantized)", f.sparse_q8, bytes_of(h5::Reader(f.sparse_q8).read<float>("/sparse/scale")[0]),
       tool("gf-simulate") + " IN --scenario " + f.scenario + " -q -o OUT"},
      {"gf-frames", f.frames, distinctive<double>(f.frames, "/frames/000001/displacement"),
       tool("gf-diff") + " " + f.frames + " IN"},
  };
  int k = 0;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.kind);
    const std::string dir = fresh_dir("flip" + std::to_string(k++));
    const std::string damaged = flipped_copy(c.file, c.needle, dir + "/damaged.h5");
    const std::string out = dir + "/out.h5";
    std::string cmd = c.consumer;
    cmd.replace(cmd.find("IN"), 2, damaged);
    if (cmd.find("OUT") != std::string::npos) cmd.replace(cmd.find("OUT"), 3, out);
    const auto r = run(cmd);
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find("checksum mismatch"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(damaged), std::string::npos) << "the message names the file: " << r.err;
    EXPECT_TRUE(r.out.empty()) << "no output on stdout: " << r.out.substr(0, 200);
    EXPECT_FALSE(gf::test::file_exists(out));
    EXPECT_FALSE(gf::test::file_exists(dir + "/out.xdmf"));
    EXPECT_TRUE(temporaries(dir).empty());
  }
}

namespace {
struct SweepFigures {
  int flips = 0, refused = 0, harmless = 0;
  int unused_detected = 0;          // in an object the reader does not use: read fine, gf-diff refuses the file
  std::vector<std::size_t> silent;  // offsets whose flip gave a different file that reads fine
};

// Flips one bit of every `stride`-th byte of `file` in turn; each damaged copy must be refused by
// `read` (gf::Error), or else be refused by gf-diff's full comparison (the damage is in an object
// the reader does not use) or compare equal to the original in every object, attribute and
// provenance field (a flip in unused bytes). Anything else is a silent corruption.
SweepFigures sweep(const std::string& file, std::size_t stride, const std::function<void(const std::string&)>& read) {
  const std::string original = gf::test::read_text(file);
  const std::string damaged = scratch("sweep.h5");
  SweepFigures s;
  h5::DiffOptions exact;
  exact.rtol = 0;
  exact.compare_provenance = true;
  for (std::size_t at = 0; at < original.size(); at += stride) {
    std::string bytes = original;
    bytes[at] ^= static_cast<char>(1 << (at % 8));
    gf::test::write_text(damaged, bytes);
    ++s.flips;
    try {
      read(damaged);
    } catch (const gf::Error&) {
      ++s.refused;
      continue;
    }
    try {
      if (h5::diff_files(file, damaged, exact).same())
        ++s.harmless;
      else
        s.silent.push_back(at);
    } catch (const gf::Error&) {
      ++s.unused_detected;
    }
  }
  return s;
}

std::string offsets_text(const std::vector<std::size_t>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size() && i < 20; ++i) s += std::to_string(v[i]) + " ";
  return s;
}
}  // namespace

// Metadata is checksummed too (object headers with the attributes, the superblock, the group and
// chunk indexes): whichever byte of a file flips, the reader refuses it or the content is the same.
TEST(Hardening, NoSingleByteFlipAnywhereInAFileGoesUnnoticed) {
  const Files& f = files();
  struct Kind {
    const char* name;
    std::string file;
    std::size_t stride;
    std::function<void(const std::string&)> read;
  };
  const std::vector<Kind> kinds = {
      {"gf-mesh", f.mesh, 13, [](const std::string& p) { formats::read_mesh_file(p); }},
      {"gf-sparse-greens", f.sparse, 41, [](const std::string& p) { formats::read_sparse_greens_file(p); }},
      {"gf-frames", f.frames, 29, [](const std::string& p) { formats::read_frames_file(p); }},
  };
  for (const Kind& k : kinds) {
    const SweepFigures s = sweep(k.file, k.stride, k.read);
    EXPECT_TRUE(s.silent.empty()) << k.name << ": " << s.silent.size() << " of " << s.flips
                                  << " flips changed the content unnoticed, at offsets " << offsets_text(s.silent);
    EXPECT_GT(s.refused, s.flips / 2) << k.name;
    std::printf(
        "[ figures  ] %s: %d flips (every %zu-th byte of %zu): %d refused by the reader, %d by gf-diff (unused "
        "objects), %d harmless, %zu unnoticed\n",
        k.name, s.flips, k.stride, static_cast<std::size_t>(fs::file_size(k.file)), s.refused, s.unused_detected,
        s.harmless, s.silent.size());
  }
}

namespace {
// A 1 MiB tmpfs mounted on a scratch folder (needs root and mount permission; skipped otherwise).
struct SmallDisk {
  std::string dir;
  bool mounted = false;
  explicit SmallDisk(const std::string& name, const char* size = "size=1m") {
    dir = fresh_dir(name);
    mounted = ::geteuid() == 0 && ::mount("tmpfs", dir.c_str(), "tmpfs", 0, size) == 0;
  }
  ~SmallDisk() {
    if (mounted) ::umount2(dir.c_str(), MNT_DETACH);
  }
  // Leaves `free_bytes` (a multiple of the 4 KiB page) free by writing a filler file.
  void fill_leaving(std::size_t free_bytes) {
    const auto info = fs::space(dir);
    if (info.available > free_bytes)
      gf::test::write_text(dir + "/filler", std::string(info.available - free_bytes, 'x'));
  }
};
}  // namespace

// Outputs bigger than the disk: gf-precompute (HDF5), gf-simulate (frames, then its XDMF
// sidecar), gf-subdivide --export-mesh (text, then the mesh file). Each fails with exit 1 and a
// message that says why; nothing is left in the folder: neither the output, nor a temporary
// file, nor the first member of an output pair.
TEST(Hardening, AFullDiskIsAClearErrorAndLeavesNoPartialOutput) {
  const Files& f = files();
  SmallDisk disk("fulldisk");
  if (!disk.mounted) GTEST_SKIP() << "cannot mount a tmpfs here (needs root and mount permission)";
  const std::string ico = gf::test::source_path("examples/icosahedron.obj");
  const std::string mesh2 = scratch("h2.mesh.h5");
  ASSERT_EQ(run(tool("gf-subdivide") + " " + ico + " --levels 2 --fix lowest:0.2 -q -o " + mesh2).exit_code, 0);
  std::string many;
  for (int i = 0; i < 400; ++i) many += "displace 5 0 0 " + std::to_string(-0.0001 * i) + "\nsolve\n";
  gf::test::write_text(scratch("many.txt"), many);
  // The sizes of the first members of the pairs, written where there is room.
  auto size_of = [](const std::string& cmd, const std::string& file) {
    const auto r = run(cmd);
    if (r.exit_code != 0) throw std::runtime_error(cmd + ": " + r.err);
    return static_cast<std::size_t>(fs::file_size(file));
  };
  const std::size_t frames_size = size_of(
      tool("gf-simulate") + " " + f.greens + " --scenario " + f.scenario + " -q -o " + scratch("probe.frames.h5"),
      scratch("probe.frames.h5"));
  const std::size_t obj_size =
      size_of(tool("gf-subdivide") + " " + ico + " --levels 3 --fix lowest:0.2 -q --export-mesh " +
                  scratch("probe.obj") + " -o " + scratch("probe.mesh.h5"),
              scratch("probe.obj"));
  auto pages = [](std::size_t bytes) { return (bytes + 4095) / 4096 * 4096; };

  struct Attempt {
    const char* what;
    std::string command;
    std::vector<std::string> outputs;
    std::size_t leave_free;  // 0: the whole (empty) disk
  };
  const std::string d = disk.dir;
  const std::vector<Attempt> attempts = {
      {"gf-precompute", tool("gf-precompute") + " " + mesh2 + " -q -o " + d + "/m.greens.h5", {d + "/m.greens.h5"}, 0},
      {"gf-simulate, frames file",
       tool("gf-simulate") + " " + f.greens + " --scenario " + scratch("many.txt") + " -q -o " + d + "/m.frames.h5",
       {d + "/m.frames.h5", d + "/m.xdmf"},
       0},
      {"gf-simulate, its sidecar",
       tool("gf-simulate") + " " + f.greens + " --scenario " + f.scenario + " -q -o " + d + "/s.frames.h5",
       {d + "/s.frames.h5", d + "/s.xdmf"},
       pages(frames_size)},
      {"gf-subdivide, the mesh file after --export-mesh",
       tool("gf-subdivide") + " " + ico + " --levels 3 --fix lowest:0.2 --export-mesh " + d + "/fine.obj -q -o " + d +
           "/fine.mesh.h5",
       {d + "/fine.obj", d + "/fine.mesh.h5"},
       pages(obj_size) + 4096},
  };
  for (const Attempt& a : attempts) {
    SCOPED_TRACE(a.what);
    fs::remove(d + "/filler");
    if (a.leave_free > 0) disk.fill_leaving(a.leave_free);
    const auto r = run(a.command);
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
    for (const std::string& o : a.outputs) EXPECT_FALSE(gf::test::file_exists(o)) << o;
    EXPECT_TRUE(temporaries(d).empty());
  }
}

// A full disk behind standard output (/dev/full answers every write with ENOSPC; no privileges
// needed, unlike the tmpfs above): every tool that writes a file image or replies to stdout exits
// 1 and says why, instead of exiting 0 with its output lost.
TEST(Hardening, AFullStandardOutputIsAClearError) {
  if (!gf::test::file_exists("/dev/full")) GTEST_SKIP() << "no /dev/full here";
  const Files& f = files();
  const std::string ico = gf::test::source_path("examples/icosahedron.obj");
  const std::vector<std::pair<const char*, std::string>> commands = {
      {"gf-subdivide -o -", tool("gf-subdivide") + " " + ico + " --levels 1 --fix lowest:0.3 -q -o - > /dev/full"},
      {"gf-precompute -o -", tool("gf-precompute") + " " + f.mesh + " -q -o - > /dev/full"},
      {"gf-threshold -o -", tool("gf-threshold") + " " + f.wavelet + " -e 0.05 -q -o - > /dev/full"},
      {"gf-simulate --stream", "printf 'displace 5 0 0 -0.05\\nsolve\\ndisplacements\\nquit\\n' | " +
                                   tool("gf-simulate") + " " + f.greens + " --stream -q > /dev/full"},
  };
  for (const auto& [what, cmd] : commands) {
    SCOPED_TRACE(what);
    const auto r = run(cmd);
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  }
}
