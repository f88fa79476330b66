// Fuzz target, structure-aware: valid gf files (the seeds of fuzz/corpus/fuzz_h5_<kind>/) are
// loaded once into a tree of groups, datasets and attributes; each input is an edit script
// (FuzzedDataProvider) that deletes objects, reshapes datasets (also to absurd, never-written
// extents), changes value classes and sizes, plants NaN / inf / out-of-range integers, rewrites
// strings, swaps payloads and adds the optional objects readers look for. The edited tree is
// written as a well-formed HDF5 file and goes through the reader and its consumer
// (h5_consumers.h). Random bytes rarely get past HDF5's own decoding (fuzz_h5_image does that);
// this target reaches gf's checks of shapes, classes, ranges and finiteness instead.
// One executable per kind: fuzz_h5edit_mesh, _greens, _wavelet, _sparse, _frames.
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <fuzzer/FuzzedDataProvider.h>

#include "fuzz_common.h"
#include "h5_consumers.h"

namespace {

struct Value {
  H5T_class_t cls = H5T_INTEGER;  // H5T_INTEGER, H5T_FLOAT or H5T_STRING
  std::size_t size = 1;           // bytes per element
  bool is_signed = true;
  bool scalar = false;  // H5S_SCALAR (attributes)
  std::vector<hsize_t> dims;
  bool unwritten = false;  // dataset created but never written (fill values, no storage)
  std::vector<unsigned char> bytes;
  std::uint64_t points() const {
    if (scalar) return 1;
    std::uint64_t n = 1;
    for (auto d : dims) n *= d;
    return n;
  }
};

struct Attr {
  std::string name;
  Value v;
};

struct Object {
  std::string path;  // "/" for the root
  bool group = true;
  Value v;  // datasets
  std::vector<Attr> attrs;
};

using Tree = std::vector<Object>;

hid_t memory_type(const Value& v) {
  if (v.cls == H5T_FLOAT) return v.size == 4 ? H5T_NATIVE_FLOAT : H5T_NATIVE_DOUBLE;
  if (v.cls == H5T_INTEGER) {
    switch (v.size) {
      case 1:
        return v.is_signed ? H5T_NATIVE_INT8 : H5T_NATIVE_UINT8;
      case 2:
        return v.is_signed ? H5T_NATIVE_INT16 : H5T_NATIVE_UINT16;
      case 4:
        return v.is_signed ? H5T_NATIVE_INT32 : H5T_NATIVE_UINT32;
      default:
        return v.is_signed ? H5T_NATIVE_INT64 : H5T_NATIVE_UINT64;
    }
  }
  return -1;
}

hid_t file_type(const Value& v) {  // caller closes string types only (see is_string)
  if (v.cls == H5T_FLOAT) return v.size == 4 ? H5T_IEEE_F32LE : H5T_IEEE_F64LE;
  if (v.cls == H5T_INTEGER) {
    switch (v.size) {
      case 1:
        return v.is_signed ? H5T_STD_I8LE : H5T_STD_U8LE;
      case 2:
        return v.is_signed ? H5T_STD_I16LE : H5T_STD_U16LE;
      case 4:
        return v.is_signed ? H5T_STD_I32LE : H5T_STD_U32LE;
      default:
        return v.is_signed ? H5T_STD_I64LE : H5T_STD_U64LE;
    }
  }
  const hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, std::max<std::size_t>(1, v.size));
  H5Tset_strpad(t, H5T_STR_NULLPAD);
  return t;
}

// Class, size and shape of a dataset or attribute; false for what gf never writes (compound,
// variable-length...), which the tree then leaves out.
bool describe(hid_t type, hid_t space, Value& v) {
  v.cls = H5Tget_class(type);
  v.size = H5Tget_size(type);
  if (v.cls == H5T_STRING && H5Tis_variable_str(type) > 0) return false;
  if (v.cls != H5T_INTEGER && v.cls != H5T_FLOAT && v.cls != H5T_STRING) return false;
  if (v.cls == H5T_FLOAT && v.size != 4 && v.size != 8) return false;
  if (v.cls == H5T_INTEGER) v.is_signed = H5Tget_sign(type) == H5T_SGN_2;
  v.scalar = H5Sget_simple_extent_type(space) == H5S_SCALAR;
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 0) return false;
  v.dims.assign(static_cast<std::size_t>(rank), 0);
  if (rank > 0) H5Sget_simple_extent_dims(space, v.dims.data(), nullptr);
  return v.points() * v.size < (64u << 20);
}

herr_t collect_attr(hid_t loc, const char* name, const H5A_info_t*, void* data) {
  auto* attrs = static_cast<std::vector<Attr>*>(data);
  const hid_t a = H5Aopen(loc, name, H5P_DEFAULT);
  const hid_t t = H5Aget_type(a), s = H5Aget_space(a);
  Attr at;
  at.name = name;
  if (describe(t, s, at.v)) {
    at.v.bytes.resize(at.v.points() * at.v.size);
    const hid_t mt = at.v.cls == H5T_STRING ? t : memory_type(at.v);
    if (!at.v.bytes.empty() && H5Aread(a, mt, at.v.bytes.data()) >= 0) attrs->push_back(std::move(at));
  }
  H5Tclose(t);
  H5Sclose(s);
  H5Aclose(a);
  return 0;
}

void collect_attrs(hid_t obj, Object& o) {
  hsize_t idx = 0;
  H5Aiterate2(obj, H5_INDEX_NAME, H5_ITER_INC, &idx, collect_attr, &o.attrs);
}

herr_t collect_link(hid_t, const char* name, const H5L_info_t*, void* data) {
  static_cast<std::vector<std::string>*>(data)->push_back(std::string("/") + name);
  return 0;
}

Tree load_tree(const std::string& path) {
  Tree tree;
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return tree;
  Object root;
  root.path = "/";
  {
    const hid_t r = H5Oopen(f, "/", H5P_DEFAULT);
    collect_attrs(r, root);
    H5Oclose(r);
  }
  tree.push_back(std::move(root));
  std::vector<std::string> names;
  H5Lvisit(f, H5_INDEX_NAME, H5_ITER_INC, collect_link, &names);
  for (const std::string& name : names) {
    const hid_t o = H5Oopen(f, name.c_str(), H5P_DEFAULT);
    if (o < 0) continue;
    Object ob;
    ob.path = name;
    if (H5Iget_type(o) == H5I_DATASET) {
      ob.group = false;
      const hid_t t = H5Dget_type(o), s = H5Dget_space(o);
      bool ok = describe(t, s, ob.v);
      if (ok) {
        ob.v.bytes.resize(ob.v.points() * ob.v.size);
        const hid_t mt = ob.v.cls == H5T_STRING ? t : memory_type(ob.v);
        ok = ob.v.bytes.empty() || H5Dread(o, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, ob.v.bytes.data()) >= 0;
      }
      H5Tclose(t);
      H5Sclose(s);
      if (!ok) {
        H5Oclose(o);
        continue;
      }
    }
    collect_attrs(o, ob);
    H5Oclose(o);
    tree.push_back(std::move(ob));
  }
  H5Fclose(f);
  return tree;
}

void create_parents(hid_t f, const std::string& path) {
  for (std::size_t pos = path.find('/', 1); pos != std::string::npos; pos = path.find('/', pos + 1)) {
    const std::string prefix = path.substr(0, pos);
    if (H5Lexists(f, prefix.c_str(), H5P_DEFAULT) <= 0) {
      const hid_t g = H5Gcreate2(f, prefix.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
      if (g >= 0) H5Gclose(g);
    }
  }
}

hid_t make_space(const Value& v) {
  if (v.scalar) return H5Screate(H5S_SCALAR);
  if (v.dims.empty()) return H5Screate(H5S_NULL);
  return H5Screate_simple(static_cast<int>(v.dims.size()), v.dims.data(), nullptr);
}

void write_attrs(hid_t obj, const std::vector<Attr>& attrs) {
  for (const Attr& at : attrs) {
    if (H5Aexists(obj, at.name.c_str()) > 0) continue;
    const hid_t ft = file_type(at.v), sp = make_space(at.v);
    const hid_t a = H5Acreate2(obj, at.name.c_str(), ft, sp, H5P_DEFAULT, H5P_DEFAULT);
    if (a >= 0) {
      if (!at.v.bytes.empty() && at.v.bytes.size() == at.v.points() * at.v.size)
        H5Awrite(a, at.v.cls == H5T_STRING ? ft : memory_type(at.v), at.v.bytes.data());
      H5Aclose(a);
    }
    if (at.v.cls == H5T_STRING) H5Tclose(ft);
    H5Sclose(sp);
  }
}

void write_tree(const Tree& tree, const std::string& path) {
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (f < 0) std::abort();
  for (const Object& o : tree) {
    hid_t obj = -1;
    if (o.path == "/") {
      obj = H5Oopen(f, "/", H5P_DEFAULT);
    } else if (o.group) {
      create_parents(f, o.path);
      obj = H5Gcreate2(f, o.path.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    } else {
      create_parents(f, o.path);
      const hid_t ft = file_type(o.v), sp = make_space(o.v);
      const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
      const std::uint64_t points = o.v.points();
      if (points > 0 && !o.v.scalar) {
        // Chunks of at most 4096 elements, as many whole trailing dimensions as fit.
        std::vector<hsize_t> chunk(o.v.dims.size(), 1);
        std::uint64_t room = 4096;
        for (std::size_t i = o.v.dims.size(); i-- > 0;) {
          chunk[i] = std::max<hsize_t>(1, std::min<std::uint64_t>(o.v.dims[i], room));
          room = std::max<std::uint64_t>(1, room / chunk[i]);
        }
        H5Pset_chunk(dcpl, static_cast<int>(chunk.size()), chunk.data());
        H5Pset_fletcher32(dcpl);
      }
      obj = H5Dcreate2(f, o.path.c_str(), ft, sp, H5P_DEFAULT, dcpl, H5P_DEFAULT);
      if (obj >= 0 && !o.v.unwritten && points > 0 && o.v.bytes.size() == points * o.v.size)
        H5Dwrite(obj, o.v.cls == H5T_STRING ? ft : memory_type(o.v), H5S_ALL, H5S_ALL, H5P_DEFAULT, o.v.bytes.data());
      H5Pclose(dcpl);
      if (o.v.cls == H5T_STRING) H5Tclose(ft);
      H5Sclose(sp);
    }
    if (obj < 0) continue;
    write_attrs(obj, o.attrs);
    H5Oclose(obj);
  }
  H5Fclose(f);
}

// ---- edits -----------------------------------------------------------------------------------
struct Target {
  std::size_t object;
  int attr;  // -1: the object itself
};

Value& value_of(Tree& t, const Target& x) {
  return x.attr < 0 ? t[x.object].v : t[x.object].attrs[static_cast<std::size_t>(x.attr)].v;
}

std::vector<Target> targets(const Tree& t) {
  std::vector<Target> out;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!t[i].group) out.push_back({i, -1});
    for (std::size_t a = 0; a < t[i].attrs.size(); ++a) out.push_back({i, static_cast<int>(a)});
  }
  return out;
}

// New payload of `points` elements of `size` bytes, cycling the old bytes (zeros if none).
void resize_payload(Value& v, std::uint64_t points, std::size_t size) {
  const std::uint64_t cap = 4u << 20;
  if (points * size > cap) {
    v.unwritten = true;
    v.bytes.clear();
    v.size = size;
    return;
  }
  std::vector<unsigned char> nb(points * size, 0);
  if (!v.bytes.empty())
    for (std::size_t k = 0; k < nb.size(); ++k) nb[k] = v.bytes[k % v.bytes.size()];
  v.bytes = std::move(nb);
  v.size = size;
  v.unwritten = false;
}

void put_number(Value& v, std::uint64_t index, double real, std::int64_t integer) {
  if (v.unwritten || v.bytes.empty() || v.cls == H5T_STRING) return;
  const std::uint64_t i = index % v.points();
  unsigned char* p = v.bytes.data() + i * v.size;
  if (v.cls == H5T_FLOAT) {
    if (v.size == 4) {
      const float x = static_cast<float>(real);
      std::memcpy(p, &x, 4);
    } else {
      std::memcpy(p, &real, 8);
    }
  } else {
    std::memcpy(p, &integer, std::min<std::size_t>(v.size, 8));  // little-endian: the low bytes
  }
}

hsize_t pick_extent(FuzzedDataProvider& in, hsize_t original, bool dataset) {
  switch (in.ConsumeIntegralInRange<int>(0, 7)) {
    case 0:
      return original;
    case 1:
      return original + 1;
    case 2:
      return original > 0 ? original - 1 : 0;
    case 3:
      return 0;
    case 4:
      return in.ConsumeIntegralInRange<hsize_t>(1, 3);
    case 5:
      return in.ConsumeIntegralInRange<hsize_t>(0, 200);
    case 6:
      return dataset ? (hsize_t{1} << in.ConsumeIntegralInRange<int>(20, 40)) : original * 2;
    default:
      return original * 3;
  }
}

const char* const kOptionalNames[] = {
    "level",      "filter", "responses",        "traction", "microseconds", "body_force", "body_force_origin",
    "xi",         "fit",    "quantised_blocks", "scale",    "blocks",       "support",    "count",
    "nodal_area", "faces",  "quantize_bits"};

void edit(Tree& tree, FuzzedDataProvider& in) {
  const int ops = in.ConsumeIntegralInRange<int>(1, 8);
  for (int op = 0; op < ops && in.remaining_bytes() > 0; ++op) {
    std::vector<Target> ts = targets(tree);
    if (ts.empty()) return;
    const Target x = ts[in.ConsumeIntegralInRange<std::size_t>(0, ts.size() - 1)];
    Value& v = value_of(tree, x);
    const bool dataset = x.attr < 0;
    switch (in.ConsumeIntegralInRange<int>(0, 9)) {
      case 0: {  // delete: an attribute, a dataset, or a whole group
        if (!dataset) {
          tree[x.object].attrs.erase(tree[x.object].attrs.begin() + x.attr);
        } else if (in.ConsumeBool()) {
          tree.erase(tree.begin() + static_cast<std::ptrdiff_t>(x.object));
        } else {
          const std::string& p = tree[x.object].path;
          const std::string parent = p.substr(0, std::max<std::size_t>(1, p.rfind('/')));
          if (parent == "/") break;
          tree.erase(
              std::remove_if(tree.begin(), tree.end(),
                             [&](const Object& o) { return o.path == parent || o.path.rfind(parent + "/", 0) == 0; }),
              tree.end());
        }
        break;
      }
      case 1: {  // reshape
        const int rank = in.ConsumeIntegralInRange<int>(dataset ? 0 : 0, 3);
        std::vector<hsize_t> dims;
        for (int i = 0; i < rank; ++i)
          dims.push_back(pick_extent(in, i < static_cast<int>(v.dims.size()) ? v.dims[i] : 1, dataset));
        if (!dataset && rank == 0) {
          v.scalar = true;
          v.dims.clear();
        } else {
          v.scalar = false;
          v.dims = dims;
        }
        resize_payload(v, v.points(), v.size);
        if (!dataset && v.unwritten) v.dims = {1}, resize_payload(v, 1, v.size);
        break;
      }
      case 2: {  // a special value
        static const double reals[] = {std::numeric_limits<double>::quiet_NaN(),
                                       std::numeric_limits<double>::infinity(),
                                       -std::numeric_limits<double>::infinity(),
                                       0.0,
                                       -0.0,
                                       1e308,
                                       -1e308,
                                       1e-310,
                                       1.0,
                                       -1.0,
                                       0.5,
                                       3.0,
                                       1e30,
                                       -1e-30};
        const std::int64_t ints[] = {0,
                                     -1,
                                     1,
                                     2,
                                     3,
                                     12,
                                     13,
                                     41,
                                     42,
                                     43,
                                     127,
                                     255,
                                     65535,
                                     INT32_MAX,
                                     INT32_MIN,
                                     static_cast<std::int64_t>(v.points()),
                                     INT64_MAX,
                                     INT64_MIN,
                                     std::int64_t{1} << 40};
        const std::uint64_t index = in.ConsumeIntegral<std::uint64_t>();
        const bool random = in.ConsumeBool();
        const double real =
            random ? in.ConsumeFloatingPoint<double>() : reals[in.ConsumeIntegralInRange<std::size_t>(0, 13)];
        const std::int64_t integer =
            random ? in.ConsumeIntegral<std::int64_t>() : ints[in.ConsumeIntegralInRange<std::size_t>(0, 18)];
        put_number(v, index, real, integer);
        break;
      }
      case 3: {  // another class or size
        struct K {
          H5T_class_t cls;
          std::size_t size;
          bool is_signed;
        };
        static const K kinds[] = {{H5T_FLOAT, 8, true},   {H5T_FLOAT, 4, true},    {H5T_INTEGER, 4, true},
                                  {H5T_INTEGER, 8, true}, {H5T_INTEGER, 1, false}, {H5T_INTEGER, 2, false},
                                  {H5T_INTEGER, 1, true}, {H5T_INTEGER, 8, false}, {H5T_STRING, 8, true}};
        const K k = kinds[in.ConsumeIntegralInRange<std::size_t>(0, 8)];
        v.cls = k.cls;
        v.is_signed = k.is_signed;
        resize_payload(v, v.points(), k.cls == H5T_STRING ? in.ConsumeIntegralInRange<std::size_t>(1, 16) : k.size);
        break;
      }
      case 4: {  // string content
        std::string s = in.ConsumeRandomLengthString(40);
        v.cls = H5T_STRING;
        v.scalar = !dataset || v.scalar;
        if (v.scalar) v.dims.clear();
        v.size = std::max<std::size_t>(1, s.size());
        s.resize(v.size, '\0');
        v.unwritten = false;
        v.bytes.clear();
        for (std::uint64_t i = 0; i < v.points() && v.bytes.size() < (1u << 20); ++i)
          v.bytes.insert(v.bytes.end(), s.begin(), s.end());
        if (v.bytes.size() != v.points() * v.size) resize_payload(v, v.points(), v.size);
        break;
      }
      case 5: {  // random bytes into the payload
        if (v.bytes.empty()) break;
        const int n = in.ConsumeIntegralInRange<int>(1, 8);
        for (int i = 0; i < n; ++i)
          v.bytes[in.ConsumeIntegral<std::size_t>() % v.bytes.size()] = in.ConsumeIntegral<unsigned char>();
        break;
      }
      case 6: {  // copy another target's value here (class, shape and payload)
        const Target y = ts[in.ConsumeIntegralInRange<std::size_t>(0, ts.size() - 1)];
        Value copy = value_of(tree, y);
        if (!dataset && copy.unwritten) break;
        value_of(tree, x) = std::move(copy);
        break;
      }
      case 7: {  // add an object or attribute a reader looks for (optional branches)
        const std::string name =
            kOptionalNames[in.ConsumeIntegralInRange<std::size_t>(0, std::size(kOptionalNames) - 1)];
        const std::size_t owner = in.ConsumeIntegralInRange<std::size_t>(0, tree.size() - 1);
        Value copy = v;
        if (in.ConsumeBool()) {
          if (copy.unwritten) break;
          tree[owner].attrs.push_back({name, std::move(copy)});
        } else {
          const std::string& p = tree[owner].path;
          const std::string group = tree[owner].group ? p : p.substr(0, std::max<std::size_t>(1, p.rfind('/')));
          Object o;
          o.path = (group == "/" ? "" : group) + "/" + name;
          o.group = false;
          o.v = std::move(copy);
          if (o.v.scalar) o.v.scalar = false, o.v.dims = {1};
          tree.push_back(std::move(o));
        }
        break;
      }
      case 8: {  // never written: the extent claims data the file does not hold
        if (!dataset) break;
        v.scalar = false;
        if (v.dims.empty()) v.dims = {1};
        v.dims[in.ConsumeIntegralInRange<std::size_t>(0, v.dims.size() - 1)] =
            hsize_t{1} << in.ConsumeIntegralInRange<int>(16, 40);
        v.unwritten = true;
        v.bytes.clear();
        break;
      }
      default: {  // swap two payloads
        const Target y = ts[in.ConsumeIntegralInRange<std::size_t>(0, ts.size() - 1)];
        Value& w = value_of(tree, y);
        if ((x.attr < 0) != (y.attr < 0)) break;
        std::swap(v, w);
        break;
      }
    }
  }
}

std::vector<Tree> g_bases;
std::string g_path;
gf::fuzz::H5Kind g_kind;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char*** argv) {
  gf::fuzz::quiet_single_threaded();
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::string name = gf::fuzz::program_suffix(argv, "fuzz_h5edit_");
  g_kind = gf::fuzz::kind_from_name(name);
  const std::string dir = gf::fuzz::corpus_file("fuzz_h5_" + name);
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".h5") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  for (const std::string& f : files) {
    Tree t = load_tree(f);
    if (t.size() > 1) g_bases.push_back(std::move(t));
  }
  if (g_bases.empty()) {
    std::fprintf(stderr, "gf-fuzz: no seed files in %s\n", dir.c_str());
    std::abort();
  }
  g_path = gf::fuzz::scratch_file("edit.h5");
  std::atexit([] { std::remove(g_path.c_str()); });
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  Tree tree = g_bases[in.ConsumeIntegralInRange<std::size_t>(0, g_bases.size() - 1)];
  const bool unedited = in.remaining_bytes() == 0;
  if (!unedited) edit(tree, in);
  write_tree(tree, g_path);
  const gf::fuzz::H5Kind kind = g_kind;
  if (unedited) {
    // The seed itself, rewritten by this harness, must be accepted: the harness and the reader agree.
    try {
      gf::fuzz::consume(kind, g_path);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "gf-fuzz: an unedited seed is refused: %s\n", e.what());
      std::abort();
    }
    return 0;
  }
  return gf::fuzz::guarded([&] { gf::fuzz::consume(kind, g_path); });
}
