// The HDF5 layer under every gf file format (see formats/README.md for the conventions).
//
// Writer: builds a file under a temporary name beside the target and renames it into place on
// commit() (or, for "-", builds it in memory and writes the file image to stdout). Deterministic:
// object timestamps are off, so the same content gives the same bytes. Every non-empty dataset
// is chunked with the Fletcher32 checksum filter (optionally shuffle + deflate too).
// Reader: opens a path, or reads "-" (stdin) into memory; every error names the file.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace gf::h5 {

using Dims = std::vector<std::uint64_t>;

// Root attributes of every gf file.
struct Provenance {
  std::string format;                                       // e.g. "gf-mesh"
  std::int64_t version = 0;                                 // format_version
  std::string writer;                                       // tool and version, e.g. "gf-subdivide 0.1.0"
  std::string command_line;                                 // as typed
  std::string parameters;                                   // JSON object with the tool's resolved parameters
  std::vector<std::pair<std::string, std::string>> inputs;  // (file name, sha256 hex) of each input
};

struct DatasetOptions {
  bool compress = false;  // shuffle + deflate
  int deflate_level = 4;
  bool store_float32 = false;  // double data stored as IEEE float32 (HDF5 converts while writing)
};

template <class T>
using RowMajor = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

class Writer {
 public:
  explicit Writer(std::string path);
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  const std::string& name() const { return path_; }
  void write_provenance(const Provenance& p);
  void create_group(const std::string& path);  // creates missing parents too

  template <class T>
  void write(const std::string& path, const T* data, const Dims& dims, const DatasetOptions& opt = {});
  template <class T>
  void write(const std::string& path, const std::vector<T>& v, const DatasetOptions& opt = {}) {
    write(path, v.data(), Dims{v.size()}, opt);
  }
  template <class Derived>
  void write_matrix(const std::string& path, const Eigen::DenseBase<Derived>& m, const DatasetOptions& opt = {}) {
    using T = typename Derived::Scalar;
    const RowMajor<T> rm = m;  // HDF5 is row-major: (rows, cols) with rows contiguous
    write(path, rm.data(), Dims{static_cast<std::uint64_t>(rm.rows()), static_cast<std::uint64_t>(rm.cols())}, opt);
  }

  void attr(const std::string& object, const std::string& name, const std::string& value);
  void attr(const std::string& object, const std::string& name, const char* value) {
    attr(object, name, std::string(value));
  }
  void attr(const std::string& object, const std::string& name, std::int64_t value);
  void attr(const std::string& object, const std::string& name, int value) {
    attr(object, name, static_cast<std::int64_t>(value));
  }
  void attr(const std::string& object, const std::string& name, double value);
  void attr(const std::string& object, const std::string& name, const std::vector<std::int64_t>& value);
  void attr(const std::string& object, const std::string& name, const std::vector<double>& value);

  // Closes the file and puts it in place (rename, or write to stdout). Throws gf::Error.
  void commit();

  struct Impl;

 private:
  std::string path_;
  std::unique_ptr<Impl> impl_;
};

class Reader {
 public:
  explicit Reader(std::string path);
  ~Reader();
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  const std::string& name() const { return path_; }
  Provenance provenance() const;
  std::string format() const;
  std::int64_t format_version() const;
  // Throws gf::Error unless the file is `format` with a version in [1, newest].
  void require_format(const std::string& format, std::int64_t newest) const;

  bool exists(const std::string& path) const;  // a group or dataset
  Dims dims(const std::string& path) const;
  // Reads a whole dataset, converting within its class (float to float, integer to integer).
  // `expected`: the shape it must have; UINT64_MAX entries match any extent.
  template <class T>
  std::vector<T> read(const std::string& path, Dims* dims = nullptr) const;
  template <class T>
  std::vector<T> read_shape(const std::string& path, const Dims& expected) const;
  template <class T>
  RowMajor<T> read_matrix(const std::string& path, std::int64_t rows = -1, std::int64_t cols = -1) const;
  // A hyperslab: `offset` and `count` per dimension.
  template <class T>
  std::vector<T> read_slab(const std::string& path, const Dims& offset, const Dims& count) const;

  bool has_attr(const std::string& object, const std::string& name) const;
  std::string attr_string(const std::string& object, const std::string& name) const;
  std::int64_t attr_int(const std::string& object, const std::string& name) const;
  double attr_double(const std::string& object, const std::string& name) const;
  std::vector<std::int64_t> attr_ints(const std::string& object, const std::string& name) const;
  std::vector<double> attr_doubles(const std::string& object, const std::string& name) const;

  // SHA-256 of the file's bytes (computed once, on first call).
  const std::string& sha256() const;

  struct Impl;

 private:
  std::string path_;
  std::unique_ptr<Impl> impl_;
};

constexpr std::uint64_t any_extent = UINT64_MAX;

// JSON text helpers for the `parameters` attribute: {"levels": 3, "fix": ["z<0.1"]}.
class JsonObject {
 public:
  JsonObject& add(const std::string& key, const std::string& value);
  JsonObject& add(const std::string& key, const char* value) { return add(key, std::string(value)); }
  JsonObject& add(const std::string& key, double value);
  JsonObject& add(const std::string& key, std::int64_t value);
  JsonObject& add(const std::string& key, int value) { return add(key, static_cast<std::int64_t>(value)); }
  JsonObject& add(const std::string& key, bool value);
  JsonObject& add(const std::string& key, const std::vector<std::string>& values);
  JsonObject& add_raw(const std::string& key, const std::string& json);
  std::string str() const { return "{" + body_ + "}"; }

 private:
  std::string body_;
};
std::string json_quote(const std::string& s);

}  // namespace gf::h5
