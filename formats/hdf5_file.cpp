#include "formats/hdf5_file.h"

#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <optional>

#include <fmt/core.h>

#include "gf/core/atomic_file.h"
#include "gf/core/error.h"
#include "gf/core/memory.h"
#include "gf/core/sha256.h"

namespace gf::h5 {
namespace {

std::once_flag g_quiet_once;
void silence_hdf5() {
  std::call_once(g_quiet_once, [] {
    // No library shutdown at exit: gf closes every file itself, and libhdf5's shutdown crashes on a
    // file whose close failed (an I/O error): the process must exit 1 with its message, not SIGSEGV.
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  });
}

// The innermost HDF5 error description, for messages ("Input/output error", "file signature not found").
std::string hdf5_reason() {
  struct Walk {
    std::string text;
  } walk;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_DOWNWARD,
      [](unsigned, const H5E_error2_t* e, void* data) -> herr_t {
        auto* w = static_cast<Walk*>(data);
        if (e->desc && *e->desc) w->text = e->desc;
        return 0;
      },
      &walk);
  H5Eclear2(H5E_DEFAULT);
  // The file driver's read/write failures carry the system's message ("No space left on device")
  // among times, addresses and sizes: keep the message.
  const std::size_t at = walk.text.find("error message = '");
  if (at != std::string::npos) {
    const std::size_t from = at + 17, to = walk.text.find('\'', from);
    if (to != std::string::npos) return walk.text.substr(from, to - from);
  }
  return walk.text;
}

// Why a read failed, said plainly: a checksum that does not match (HDF5 checks one on every
// piece of metadata of the 1.10 format and the Fletcher32 filter one on the data) is a damaged file.
std::string read_failure() {
  const std::string why = hdf5_reason();
  if (why.find("checksum") != std::string::npos || why.find("filter") != std::string::npos)
    return "checksum mismatch: the file is corrupt (" + why + ")";
  return why.empty() ? std::string("unreadable (a damaged file?)") : why;
}

struct Id {
  hid_t id = H5I_INVALID_HID;
  herr_t (*close)(hid_t) = nullptr;
  Id() = default;
  Id(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  Id(Id&& o) noexcept : id(o.id), close(o.close) { o.id = H5I_INVALID_HID; }
  Id& operator=(Id&& o) noexcept {
    reset();
    id = o.id;
    close = o.close;
    o.id = H5I_INVALID_HID;
    return *this;
  }
  ~Id() { reset(); }
  void reset() {
    if (id >= 0 && close) close(id);
    id = H5I_INVALID_HID;
  }
  operator hid_t() const { return id; }
};

template <class T>
struct Type;
template <>
struct Type<double> {
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
  static hid_t file() { return H5T_IEEE_F64LE; }
  static constexpr H5T_class_t cls = H5T_FLOAT;
};
template <>
struct Type<float> {
  static hid_t mem() { return H5T_NATIVE_FLOAT; }
  static hid_t file() { return H5T_IEEE_F32LE; }
  static constexpr H5T_class_t cls = H5T_FLOAT;
};
template <>
struct Type<std::int32_t> {
  static hid_t mem() { return H5T_NATIVE_INT32; }
  static hid_t file() { return H5T_STD_I32LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <>
struct Type<std::int64_t> {
  static hid_t mem() { return H5T_NATIVE_INT64; }
  static hid_t file() { return H5T_STD_I64LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <>
struct Type<std::uint8_t> {
  static hid_t mem() { return H5T_NATIVE_UINT8; }
  static hid_t file() { return H5T_STD_U8LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <>
struct Type<std::uint16_t> {
  static hid_t mem() { return H5T_NATIVE_UINT16; }
  static hid_t file() { return H5T_STD_U16LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};

std::string dims_text(const Dims& d) {
  std::string s = "(";
  for (std::size_t i = 0; i < d.size(); ++i)
    s += (i ? ", " : "") + (d[i] == any_extent ? std::string("*") : std::to_string(d[i]));
  return s + (d.size() == 1 ? ",)" : ")");
}

const char* class_name(H5T_class_t c) {
  switch (c) {
    case H5T_FLOAT:
      return "floating-point";
    case H5T_INTEGER:
      return "integer";
    case H5T_STRING:
      return "string";
    default:
      return "other";
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
struct Writer::Impl {
  std::optional<TempOutput> temp;  // for a path
  bool to_stdout = false;
  Id file;
  Id ocpl;  // link/object creation: no timestamps
  bool committed = false;
};

Writer::Writer(std::string path) : path_(std::move(path)), impl_(std::make_unique<Impl>()) {
  silence_hdf5();
  Id fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
  H5Pset_obj_track_times(fcpl, false);  // the root group's header: no timestamps
  Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  // The 1.10 file format: every piece of metadata (superblock, object headers with their
  // attributes, group and chunk indexes, heaps) carries a checksum the library verifies on read,
  // as the Fletcher32 filter does for the data. The older default format leaves attributes and
  // indexes unchecked: a flipped byte there changed values silently or crashed libhdf5.
  H5Pset_libver_bounds(fapl, H5F_LIBVER_V110, H5F_LIBVER_V110);
  std::string target;
  if (path_ == "-") {
    // Through a temporary file, not the in-memory driver: H5Fget_file_image of a 1.10-format file
    // still open for writing gives an image whose superblock checksum does not match. The bytes on
    // stdout are then exactly those `-o FILE` writes.
    impl_->to_stdout = true;
    impl_->temp.emplace((std::filesystem::temp_directory_path() / "gf-stdout.h5").string());
  } else {
    impl_->temp.emplace(path_);
  }
  target = impl_->temp->temp_path();
  impl_->file = Id(H5Fcreate(target.c_str(), H5F_ACC_TRUNC, fcpl, fapl), H5Fclose);
  if (impl_->file < 0) throw Error(fmt::format("{}: cannot create output: {}", path_, hdf5_reason()));
  impl_->ocpl = Id(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
  H5Pset_obj_track_times(impl_->ocpl, false);
}

namespace {
// Closes the file of a write that failed or was abandoned and removes it. HDF5 flushes on close;
// after a failed write (a full disk) that flush fails again and leaves the file half closed, so
// the temporary file's space is given back first (its content is thrown away anyway).
void abandon(Writer::Impl& impl) {
  if (impl.file >= 0) {
    if (impl.temp && ::truncate(impl.temp->temp_path().c_str(), 0) != 0) {
      // nothing more to give back; close anyway
    }
    impl.file.reset();
    H5Eclear2(H5E_DEFAULT);
  }
  if (impl.temp) impl.temp->discard();
}
}  // namespace

Writer::~Writer() {
  if (impl_ && !impl_->committed) abandon(*impl_);
}

void Writer::create_group(const std::string& path) {
  if (path.empty() || path == "/") return;
  std::size_t pos = 0;
  while (true) {
    pos = path.find('/', pos + 1);
    const std::string prefix = path.substr(0, pos);
    if (!prefix.empty() && H5Lexists(impl_->file, prefix.c_str(), H5P_DEFAULT) <= 0) {
      Id g(H5Gcreate2(impl_->file, prefix.c_str(), H5P_DEFAULT, impl_->ocpl, H5P_DEFAULT), H5Gclose);
      if (g < 0) throw Error(fmt::format("{}: cannot create group {}: {}", path_, prefix, hdf5_reason()));
    }
    if (pos == std::string::npos) break;
  }
}

template <class T>
void Writer::write(const std::string& path, const T* data, const Dims& dims, const DatasetOptions& opt) {
  const auto slash = path.rfind('/');
  if (slash != std::string::npos && slash > 0) create_group(path.substr(0, slash));
  std::vector<hsize_t> hd(dims.begin(), dims.end());
  Id space(H5Screate_simple(static_cast<int>(hd.size()), hd.data(), nullptr), H5Sclose);
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  H5Pset_obj_track_times(dcpl, false);
  std::uint64_t total = 1;
  for (auto d : dims) total *= d;
  if (total > 0) {
    // Chunks of about 1 MiB: whole rows where they fit.
    const std::uint64_t target = (1u << 20) / sizeof(T);
    std::vector<hsize_t> chunk(hd);
    std::uint64_t inner = 1;
    for (std::size_t i = 1; i < hd.size(); ++i) inner *= hd[i];
    if (hd.size() >= 2 && inner > target) {
      chunk[0] = 1;
      std::uint64_t inner2 = 1;
      for (std::size_t i = 2; i < hd.size(); ++i) inner2 *= hd[i];
      chunk[1] =
          std::max<std::uint64_t>(1, std::min<std::uint64_t>(hd[1], target / std::max<std::uint64_t>(1, inner2)));
    } else {
      chunk[0] = std::max<std::uint64_t>(1, std::min<std::uint64_t>(hd[0], target / std::max<std::uint64_t>(1, inner)));
    }
    H5Pset_chunk(dcpl, static_cast<int>(chunk.size()), chunk.data());
    if (opt.compress) {
      H5Pset_shuffle(dcpl);
      H5Pset_deflate(dcpl, static_cast<unsigned>(opt.deflate_level));
    }
    H5Pset_fletcher32(dcpl);
  }
  Id lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  const hid_t file_type = std::is_same_v<T, double> && opt.store_float32 ? H5T_IEEE_F32LE : Type<T>::file();
  Id ds(H5Dcreate2(impl_->file, path.c_str(), file_type, space, lcpl, dcpl, H5P_DEFAULT), H5Dclose);
  if (ds < 0) throw Error(fmt::format("{}: cannot create dataset {}: {}", path_, path, hdf5_reason()));
  if (total > 0 && H5Dwrite(ds, Type<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    throw Error(fmt::format("{}: cannot write dataset {}: {}", path_, path, hdf5_reason()));
}

namespace {
Id open_object(hid_t file, const std::string& object, const std::string& fname) {
  Id obj(H5Oopen(file, object.c_str(), H5P_DEFAULT), H5Oclose);
  if (obj < 0) throw Error(fmt::format("{}: cannot open {}: {}", fname, object, read_failure()));
  return obj;
}

void write_attr_raw(hid_t file, const std::string& fname, const std::string& object, const std::string& name,
                    hid_t ftype, hid_t mtype, const void* data, std::uint64_t count, bool scalar) {
  Id obj = open_object(file, object, fname);
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
  hsize_t n = count;
  Id space(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), H5Sclose);
  Id a(H5Acreate2(obj, name.c_str(), ftype, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (a < 0 || H5Awrite(a, mtype, data) < 0)
    throw Error(fmt::format("{}: cannot write attribute {} of {}: {}", fname, name, object, hdf5_reason()));
}
}  // namespace

void Writer::attr(const std::string& object, const std::string& name, const std::string& value) {
  Id t(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(t, std::max<std::size_t>(1, value.size()));
  H5Tset_strpad(t, H5T_STR_NULLPAD);
  H5Tset_cset(t, H5T_CSET_UTF8);
  std::string padded = value.empty() ? std::string(1, '\0') : value;
  write_attr_raw(impl_->file, path_, object, name, t, t, padded.data(), 1, true);
}
void Writer::attr(const std::string& object, const std::string& name, std::int64_t value) {
  write_attr_raw(impl_->file, path_, object, name, H5T_STD_I64LE, H5T_NATIVE_INT64, &value, 1, true);
}
void Writer::attr(const std::string& object, const std::string& name, double value) {
  write_attr_raw(impl_->file, path_, object, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value, 1, true);
}
void Writer::attr(const std::string& object, const std::string& name, const std::vector<std::int64_t>& v) {
  write_attr_raw(impl_->file, path_, object, name, H5T_STD_I64LE, H5T_NATIVE_INT64, v.data(), v.size(), false);
}
void Writer::attr(const std::string& object, const std::string& name, const std::vector<double>& v) {
  write_attr_raw(impl_->file, path_, object, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, v.data(), v.size(), false);
}

void Writer::write_provenance(const Provenance& p) {
  attr("/", "format", p.format);
  attr("/", "format_version", p.version);
  attr("/", "writer", p.writer);
  attr("/", "command_line", p.command_line);
  attr("/", "parameters", p.parameters);
  std::string names, hashes;
  for (const auto& [n, h] : p.inputs) {
    names += (names.empty() ? "" : "\n") + n;
    hashes += (hashes.empty() ? "" : "\n") + h;
  }
  attr("/", "input_files", names);
  attr("/", "input_sha256", hashes);
}

void Writer::commit() {
  if (impl_->committed) throw Error(fmt::format("{}: committed twice", path_));
  // Flush first: if that fails (a full disk), the file can still be closed cleanly and removed.
  if (H5Fflush(impl_->file, H5F_SCOPE_GLOBAL) < 0) {
    const std::string why = hdf5_reason();
    abandon(*impl_);
    throw Error(fmt::format("{}: cannot write output: {}", path_, why.empty() ? "flush failed (disk full?)" : why));
  }
  const herr_t rc = H5Fclose(impl_->file.id);
  impl_->file.id = H5I_INVALID_HID;
  if (rc < 0) {
    const std::string why = hdf5_reason();
    impl_->temp->discard();
    throw Error(fmt::format("{}: cannot write output: {}", path_, why.empty() ? "close failed (disk full?)" : why));
  }
  if (impl_->to_stdout) {
    const std::string image = read_file_bytes(impl_->temp->temp_path());
    impl_->temp->discard();
    impl_->committed = true;
    write_stdout(image);
    return;
  }
  impl_->temp->commit();
  impl_->committed = true;
}

// ---------------------------------------------------------------------------------------------
struct Reader::Impl {
  std::string image;  // stdin bytes, kept alive while the file is open
  Id file;
  mutable std::string sha;
};

Reader::Reader(std::string path) : path_(std::move(path)), impl_(std::make_unique<Impl>()) {
  silence_hdf5();
  if (path_ == "-") {
    impl_->image = read_file_bytes("-");
    if (impl_->image.size() < 8 || impl_->image.compare(0, 8, "\x89HDF\r\n\x1a\n") != 0)
      throw Error("-: standard input is not an HDF5 file");
    Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    H5Pset_fapl_core(fapl, 1 << 20, false);
    H5Pset_file_image(fapl, impl_->image.data(), impl_->image.size());
    impl_->file = Id(H5Fopen("gf-stdin-image", H5F_ACC_RDONLY, fapl), H5Fclose);
    impl_->sha = sha256_hex(impl_->image);
  } else {
    // Distinguish "missing" from "not HDF5" for the message.
    (void)read_file_bytes;  // existence and folder checks below
    FILE* f = std::fopen(path_.c_str(), "rb");
    if (!f) throw Error(fmt::format("{}: cannot open: {}", path_, std::strerror(errno)));
    char sig[8] = {};
    const std::size_t got = std::fread(sig, 1, 8, f);
    std::fclose(f);
    if (got < 8 || std::memcmp(sig, "\x89HDF\r\n\x1a\n", 8) != 0)
      throw Error(fmt::format("{}: not an HDF5 file (a gf tool's output was expected)", path_));
    impl_->file = Id(H5Fopen(path_.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  }
  if (impl_->file < 0) throw Error(fmt::format("{}: cannot open as HDF5: {}", path_, read_failure()));
}

Reader::~Reader() = default;

const std::string& Reader::sha256() const {
  if (impl_->sha.empty()) impl_->sha = sha256_file_hex(path_);
  return impl_->sha;
}

namespace {
// Whether every link of `path` exists, parent first (H5Lexists fails on a missing parent). A
// failure to look a link up (a damaged group) is an error, not an absent object.
bool link_exists(hid_t file, const std::string& fname, const std::string& path) {
  if (path == "/") return true;
  std::size_t pos = 0;
  while (true) {
    pos = path.find('/', pos + 1);
    const std::string prefix = path.substr(0, pos);
    const htri_t e = prefix.empty() ? 1 : H5Lexists(file, prefix.c_str(), H5P_DEFAULT);
    if (e < 0) throw Error(fmt::format("{}: cannot look up {}: {}", fname, prefix, read_failure()));
    if (e == 0) return false;
    if (pos == std::string::npos) return true;
  }
}
}  // namespace

bool Reader::exists(const std::string& path) const { return link_exists(impl_->file, path_, path); }

bool Reader::has_attr(const std::string& object, const std::string& name) const {
  if (!exists(object)) return false;
  Id obj = open_object(impl_->file, object, path_);
  const htri_t e = H5Aexists(obj, name.c_str());
  if (e < 0)
    throw Error(fmt::format("{}: cannot look up attribute '{}' of {}: {}", path_, name, object, read_failure()));
  return e > 0;
}

namespace {
Id open_attr(hid_t file, const std::string& fname, const std::string& object, const std::string& name) {
  Id obj = open_object(file, object, fname);
  const htri_t e = H5Aexists(obj, name.c_str());
  if (e < 0)
    throw Error(fmt::format("{}: cannot look up attribute '{}' of {}: {}", fname, name, object, read_failure()));
  if (e == 0) throw Error(fmt::format("{}: attribute '{}' of {} is missing", fname, name, object));
  Id a(H5Aopen(obj, name.c_str(), H5P_DEFAULT), H5Aclose);
  if (a < 0) throw Error(fmt::format("{}: cannot open attribute '{}' of {}: {}", fname, name, object, read_failure()));
  return a;
}

template <class T>
std::vector<T> read_attr_numbers(hid_t file, const std::string& fname, const std::string& object,
                                 const std::string& name) {
  Id a = open_attr(file, fname, object, name);
  Id t(H5Aget_type(a), H5Tclose);
  if (H5Tget_class(t) != Type<T>::cls)
    throw Error(fmt::format("{}: attribute '{}' of {} is {}, expected {}", fname, name, object,
                            class_name(H5Tget_class(t)), class_name(Type<T>::cls)));
  Id s(H5Aget_space(a), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(s);
  if (n < 0 || n > (1 << 24)) throw Error(fmt::format("{}: attribute '{}' of {} has a bad size", fname, name, object));
  std::vector<T> v(static_cast<std::size_t>(n));
  if (n > 0 && H5Aread(a, Type<T>::mem(), v.data()) < 0)
    throw Error(fmt::format("{}: cannot read attribute '{}' of {}: {}", fname, name, object, read_failure()));
  return v;
}
}  // namespace

std::string Reader::attr_string(const std::string& object, const std::string& name) const {
  Id a = open_attr(impl_->file, path_, object, name);
  Id t(H5Aget_type(a), H5Tclose);
  if (H5Tget_class(t) != H5T_STRING)
    throw Error(fmt::format("{}: attribute '{}' of {} is not a string", path_, name, object));
  {
    // One string: H5Aread writes every element, so an array of strings would overrun the buffer.
    Id sp(H5Aget_space(a), H5Sclose);
    if (H5Sget_simple_extent_npoints(sp) != 1)
      throw Error(fmt::format("{}: attribute '{}' of {} is not a single string", path_, name, object));
  }
  if (H5Tis_variable_str(t) > 0) {
    Id mt(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(mt, H5T_VARIABLE);
    char* p = nullptr;
    if (H5Aread(a, mt, &p) < 0)
      throw Error(fmt::format("{}: cannot read attribute '{}': {}", path_, name, read_failure()));
    std::string s = p ? p : "";
    H5free_memory(p);
    return s;
  }
  const std::size_t size = H5Tget_size(t);
  if (size > (1u << 26)) throw Error(fmt::format("{}: attribute '{}' of {} is too large", path_, name, object));
  std::string s(size, '\0');
  if (H5Aread(a, t, s.data()) < 0)
    throw Error(fmt::format("{}: cannot read attribute '{}': {}", path_, name, read_failure()));
  s.resize(std::strlen(s.c_str()));
  return s;
}

std::int64_t Reader::attr_int(const std::string& object, const std::string& name) const {
  auto v = read_attr_numbers<std::int64_t>(impl_->file, path_, object, name);
  if (v.size() != 1) throw Error(fmt::format("{}: attribute '{}' of {} is not a single integer", path_, name, object));
  return v[0];
}
double Reader::attr_double(const std::string& object, const std::string& name) const {
  auto v = read_attr_numbers<double>(impl_->file, path_, object, name);
  if (v.size() != 1) throw Error(fmt::format("{}: attribute '{}' of {} is not a single number", path_, name, object));
  return v[0];
}
std::vector<std::int64_t> Reader::attr_ints(const std::string& object, const std::string& name) const {
  return read_attr_numbers<std::int64_t>(impl_->file, path_, object, name);
}
std::vector<double> Reader::attr_doubles(const std::string& object, const std::string& name) const {
  return read_attr_numbers<double>(impl_->file, path_, object, name);
}

std::string Reader::format() const {
  if (!has_attr("/", "format")) throw Error(fmt::format("{}: not a gf file (no 'format' attribute)", path_));
  return attr_string("/", "format");
}
std::int64_t Reader::format_version() const { return attr_int("/", "format_version"); }

void Reader::require_format(const std::string& format, std::int64_t newest) const {
  const std::string f = this->format();
  if (f != format) throw Error(fmt::format("{}: is a '{}' file, but a '{}' file is needed here", path_, f, format));
  const std::int64_t v = format_version();
  if (v < 1 || v > newest)
    throw Error(fmt::format("{}: {} format version {} is not supported (this gf reads versions 1 to {})", path_, format,
                            v, newest));
}

Provenance Reader::provenance() const {
  Provenance p;
  p.format = format();
  p.version = format_version();
  auto opt = [&](const char* n) { return has_attr("/", n) ? attr_string("/", n) : std::string(); };
  p.writer = opt("writer");
  p.command_line = opt("command_line");
  p.parameters = opt("parameters");
  const std::string names = opt("input_files"), hashes = opt("input_sha256");
  std::size_t a = 0, b = 0;
  while (a < names.size()) {
    const std::size_t ea = std::min(names.find('\n', a), names.size());
    const std::size_t eb = std::min(hashes.find('\n', b), hashes.size());
    p.inputs.emplace_back(names.substr(a, ea - a), b < hashes.size() ? hashes.substr(b, eb - b) : "");
    a = ea + 1;
    b = eb + 1;
  }
  return p;
}

namespace {
struct OpenDataset {
  Id ds, space, type;
  Dims dims;
};

template <class T>
OpenDataset open_dataset(hid_t file, const std::string& fname, const std::string& path) {
  OpenDataset o;
  if (!link_exists(file, fname, path)) throw Error(fmt::format("{}: dataset {} is missing", fname, path));
  o.ds = Id(H5Dopen2(file, path.c_str(), H5P_DEFAULT), H5Dclose);
  if (o.ds < 0) throw Error(fmt::format("{}: cannot open dataset {}: {}", fname, path, read_failure()));
  o.type = Id(H5Dget_type(o.ds), H5Tclose);
  if (H5Tget_class(o.type) != Type<T>::cls)
    throw Error(fmt::format("{}: dataset {} holds {} values, {} expected", fname, path,
                            class_name(H5Tget_class(o.type)), class_name(Type<T>::cls)));
  o.space = Id(H5Dget_space(o.ds), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(o.space);
  if (rank < 0 || rank > 8) throw Error(fmt::format("{}: dataset {} has a bad rank", fname, path));
  std::vector<hsize_t> hd(static_cast<std::size_t>(rank));
  H5Sget_simple_extent_dims(o.space, hd.data(), nullptr);
  o.dims.assign(hd.begin(), hd.end());
  return o;
}

template <class T>
void read_into(const OpenDataset& o, const std::string& fname, const std::string& path, hid_t mspace, hid_t fspace,
               T* out) {
  if (H5Dread(o.ds, Type<T>::mem(), mspace, fspace, H5P_DEFAULT, out) < 0)
    throw Error(fmt::format("{}: cannot read dataset {}: {}", fname, path, read_failure()));
}

// `total` elements of T must be in the file and fit in memory: gf writes every element, so a
// dataset with chunks missing (an extent that claims data the file does not hold, read back as
// fill values) is damaged, and one larger than the available memory is refused before the
// allocation rather than by the out-of-memory killer. Layouts gf never writes are refused too
// (external raw files and virtual datasets read other files).
template <class T>
void check_storage(const OpenDataset& o, const std::string& fname, const std::string& path, std::uint64_t total) {
  if (total == 0) return;
  Id dcpl(H5Dget_create_plist(o.ds), H5Pclose);
  const H5D_layout_t layout = H5Pget_layout(dcpl);
  bool stored = false;
  if (layout == H5D_CHUNKED) {
    const int rank = H5Pget_chunk(dcpl, 0, nullptr);
    std::vector<hsize_t> chunk(static_cast<std::size_t>(std::max(rank, 0)));
    std::uint64_t expected = 1;
    if (rank == static_cast<int>(o.dims.size()) && H5Pget_chunk(dcpl, rank, chunk.data()) == rank) {
      for (std::size_t i = 0; i < chunk.size(); ++i)
        expected *= chunk[i] > 0 ? (o.dims[i] + chunk[i] - 1) / chunk[i] : 0;
      hsize_t written = 0;
      stored = expected > 0 && H5Dget_num_chunks(o.ds, o.space, &written) >= 0 && written == expected;
    }
  } else if (layout == H5D_CONTIGUOUS) {
    stored = H5Pget_external_count(dcpl) == 0 &&
             H5Dget_storage_size(o.ds) >= total * static_cast<std::uint64_t>(H5Tget_size(o.type));
  } else {
    stored = layout == H5D_COMPACT;
  }
  H5Eclear2(H5E_DEFAULT);
  if (!stored)
    throw Error(fmt::format("{}: dataset {} {} is not fully stored in the file (damaged, or not written by gf)", fname,
                            path, dims_text(o.dims)));
  const double bytes = static_cast<double>(total) * sizeof(T);
  const std::int64_t available = available_memory_bytes();
  if (available > 0 && bytes > static_cast<double>(available))
    throw Error(fmt::format("{}: dataset {} {} needs {}, more than the {} of memory available", fname, path,
                            dims_text(o.dims), format_bytes(bytes), format_bytes(static_cast<double>(available))));
}
}  // namespace

Dims Reader::dims(const std::string& path) const {
  if (!exists(path)) throw Error(fmt::format("{}: dataset {} is missing", path_, path));
  Id ds(H5Dopen2(impl_->file, path.c_str(), H5P_DEFAULT), H5Dclose);
  if (ds < 0) throw Error(fmt::format("{}: cannot open dataset {}: {}", path_, path, read_failure()));
  Id sp(H5Dget_space(ds), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(sp);
  std::vector<hsize_t> hd(static_cast<std::size_t>(std::max(rank, 0)));
  H5Sget_simple_extent_dims(sp, hd.data(), nullptr);
  return Dims(hd.begin(), hd.end());
}

template <class T>
std::vector<T> Reader::read(const std::string& path, Dims* dims_out) const {
  OpenDataset o = open_dataset<T>(impl_->file, path_, path);
  std::uint64_t total = 1;
  for (auto d : o.dims) {
    if (d != 0 && total > (std::uint64_t{1} << 40) / d)
      throw Error(fmt::format("{}: dataset {} is absurdly large {}", path_, path, dims_text(o.dims)));
    total *= d;
  }
  check_storage<T>(o, path_, path, total);
  std::vector<T> v(static_cast<std::size_t>(total));
  if (total > 0) read_into(o, path_, path, H5S_ALL, H5S_ALL, v.data());
  if constexpr (std::is_floating_point_v<T>) {
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!std::isfinite(v[i]))
        throw Error(fmt::format("{}: dataset {} holds a non-finite value at element {}", path_, path, i));
  }
  if (dims_out) *dims_out = o.dims;
  return v;
}

template <class T>
std::vector<T> Reader::read_shape(const std::string& path, const Dims& expected) const {
  Dims d;
  {
    Dims actual = dims(path);
    bool ok = actual.size() == expected.size();
    for (std::size_t i = 0; ok && i < actual.size(); ++i) ok = expected[i] == any_extent || expected[i] == actual[i];
    if (!ok)
      throw Error(
          fmt::format("{}: dataset {} has shape {}, expected {}", path_, path, dims_text(actual), dims_text(expected)));
  }
  return read<T>(path, &d);
}

template <class T>
RowMajor<T> Reader::read_matrix(const std::string& path, std::int64_t rows, std::int64_t cols) const {
  const Dims expected{rows < 0 ? any_extent : static_cast<std::uint64_t>(rows),
                      cols < 0 ? any_extent : static_cast<std::uint64_t>(cols)};
  Dims d;
  std::vector<T> v = read_shape<T>(path, expected);
  d = dims(path);
  RowMajor<T> m(static_cast<Eigen::Index>(d[0]), static_cast<Eigen::Index>(d[1]));
  std::copy(v.begin(), v.end(), m.data());
  return m;
}

template <class T>
std::vector<T> Reader::read_slab(const std::string& path, const Dims& offset, const Dims& count) const {
  OpenDataset o = open_dataset<T>(impl_->file, path_, path);
  if (offset.size() != o.dims.size() || count.size() != o.dims.size())
    throw Error(fmt::format("{}: dataset {} has rank {}, slab rank {}", path_, path, o.dims.size(), offset.size()));
  std::uint64_t total = 1;
  for (std::size_t i = 0; i < o.dims.size(); ++i) {
    if (offset[i] + count[i] > o.dims[i])
      throw Error(fmt::format("{}: slab outside dataset {} {}", path_, path, dims_text(o.dims)));
    total *= count[i];
  }
  check_storage<T>(o, path_, path, total);
  std::vector<T> v(static_cast<std::size_t>(total));
  if (total == 0) return v;
  std::vector<hsize_t> off(offset.begin(), offset.end()), cnt(count.begin(), count.end());
  H5Sselect_hyperslab(o.space, H5S_SELECT_SET, off.data(), nullptr, cnt.data(), nullptr);
  Id mspace(H5Screate_simple(static_cast<int>(cnt.size()), cnt.data(), nullptr), H5Sclose);
  read_into(o, path_, path, mspace, o.space, v.data());
  if constexpr (std::is_floating_point_v<T>) {
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!std::isfinite(v[i])) throw Error(fmt::format("{}: dataset {} holds a non-finite value", path_, path));
  }
  return v;
}

#define GF_H5_INSTANTIATE(T)                                                                         \
  template void Writer::write<T>(const std::string&, const T*, const Dims&, const DatasetOptions&);  \
  template std::vector<T> Reader::read<T>(const std::string&, Dims*) const;                          \
  template std::vector<T> Reader::read_shape<T>(const std::string&, const Dims&) const;              \
  template RowMajor<T> Reader::read_matrix<T>(const std::string&, std::int64_t, std::int64_t) const; \
  template std::vector<T> Reader::read_slab<T>(const std::string&, const Dims&, const Dims&) const;
GF_H5_INSTANTIATE(double)
GF_H5_INSTANTIATE(float)
GF_H5_INSTANTIATE(std::int32_t)
GF_H5_INSTANTIATE(std::int64_t)
GF_H5_INSTANTIATE(std::uint8_t)
GF_H5_INSTANTIATE(std::uint16_t)
#undef GF_H5_INSTANTIATE

// ---------------------------------------------------------------------------------------------
std::string json_quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20)
          out += fmt::format("\\u{:04x}", c);
        else
          out += c;
    }
  }
  return out + "\"";
}

JsonObject& JsonObject::add_raw(const std::string& key, const std::string& json) {
  body_ += (body_.empty() ? "" : ", ") + json_quote(key) + ": " + json;
  return *this;
}
JsonObject& JsonObject::add(const std::string& key, const std::string& value) {
  return add_raw(key, json_quote(value));
}
JsonObject& JsonObject::add(const std::string& key, double value) {
  return add_raw(key, std::isfinite(value) ? fmt::format("{}", value) : std::string("null"));
}
JsonObject& JsonObject::add(const std::string& key, std::int64_t value) {
  return add_raw(key, fmt::format("{}", value));
}
JsonObject& JsonObject::add(const std::string& key, bool value) { return add_raw(key, value ? "true" : "false"); }
JsonObject& JsonObject::add(const std::string& key, const std::vector<std::string>& values) {
  std::string a = "[";
  for (std::size_t i = 0; i < values.size(); ++i) a += (i ? ", " : "") + json_quote(values[i]);
  return add_raw(key, a + "]");
}

}  // namespace gf::h5
