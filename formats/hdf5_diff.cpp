#include "formats/hdf5_diff.h"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <fmt/core.h>

#include "formats/hdf5_file.h"
#include "gf/core/error.h"

namespace gf::h5 {
namespace {

struct Listing {
  std::map<std::string, H5O_type_t> objects;  // path -> group / dataset
};

// A structure HDF5 cannot read (a metadata checksum that does not match, a broken index): the
// comparison stops with an error instead of listing what it could read as differences.
[[noreturn]] void damaged(const std::string& file, const std::string& what) {
  H5Eclear2(H5E_DEFAULT);
  throw Error(
      fmt::format("{}: cannot read {}: the file is damaged (checksum mismatch or broken structure)", file, what));
}

Listing list_objects(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) throw Error(fmt::format("{}: cannot open as HDF5", path));
  Listing l;
  const herr_t rc = H5Ovisit(
      f, H5_INDEX_NAME, H5_ITER_INC,
      [](hid_t, const char* name, const H5O_info_t* info, void* data) -> herr_t {
        auto* lst = static_cast<Listing*>(data);
        const std::string p = std::string(name) == "." ? "/" : "/" + std::string(name);
        lst->objects[p] = info->type;
        return 0;
      },
      &l);
  H5Fclose(f);
  if (rc < 0) damaged(path, "its list of objects");
  return l;
}

struct AttrValue {
  bool is_string = false;
  std::string text;
  std::vector<double> numbers;
};

std::map<std::string, AttrValue> read_attrs(const std::string& file, const std::string& object) {
  std::map<std::string, AttrValue> out;
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) damaged(file, "the file");
  const hid_t o = H5Oopen(f, object.c_str(), H5P_DEFAULT);
  if (o < 0) {
    H5Fclose(f);
    damaged(file, object);
  }
  std::vector<std::string> names;
  const herr_t rc = H5Aiterate2(
      o, H5_INDEX_NAME, H5_ITER_INC, nullptr,
      [](hid_t, const char* name, const H5A_info_t*, void* data) -> herr_t {
        static_cast<std::vector<std::string>*>(data)->push_back(name);
        return 0;
      },
      &names);
  H5Oclose(o);
  H5Fclose(f);
  if (rc < 0) damaged(file, "the attributes of " + object);
  Reader r(file);
  for (const auto& n : names) {
    AttrValue v;
    try {
      v.text = r.attr_string(object, n);
      v.is_string = true;
    } catch (const Error&) {
      try {
        v.numbers = r.attr_doubles(object, n);
      } catch (const Error&) {
        for (auto i : r.attr_ints(object, n)) v.numbers.push_back(static_cast<double>(i));
      }
    }
    out[n] = v;
  }
  return out;
}

H5T_class_t dataset_class(const std::string& file, const std::string& path) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t d = f < 0 ? -1 : H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) {
    if (f >= 0) H5Fclose(f);
    damaged(file, path);
  }
  const hid_t t = H5Dget_type(d);
  const H5T_class_t c = H5Tget_class(t);
  H5Tclose(t);
  H5Dclose(d);
  H5Fclose(f);
  return c;
}

bool excluded(const std::string& p, const DiffOptions& o) {
  for (const auto& e : o.exclude)
    if (p == e || p.rfind(e + "/", 0) == 0) return true;
  return false;
}

}  // namespace

DiffResult diff_files(const std::string& a, const std::string& b, const DiffOptions& opt) {
  DiffResult res;
  const Listing la = list_objects(a), lb = list_objects(b);
  auto add = [&](std::string s) { res.differences.push_back(std::move(s)); };
  std::set<std::string> all;
  for (const auto& [p, t] : la.objects) all.insert(p);
  for (const auto& [p, t] : lb.objects) all.insert(p);
  const Reader ra(a), rb(b);
  static const std::set<std::string> run_attrs{"writer", "command_line", "input_files", "input_sha256"};
  for (const auto& p : all) {
    if (excluded(p, opt)) continue;
    const auto ia = la.objects.find(p), ib = lb.objects.find(p);
    if (ia == la.objects.end()) {
      add(fmt::format("{}: only in {}", p, b));
      continue;
    }
    if (ib == lb.objects.end()) {
      add(fmt::format("{}: only in {}", p, a));
      continue;
    }
    if (ia->second != ib->second) {
      add(fmt::format("{}: a group in one file, a dataset in the other", p));
      continue;
    }
    // Attributes.
    const auto aa = read_attrs(a, p), ab = read_attrs(b, p);
    std::set<std::string> names;
    for (const auto& [n, v] : aa) names.insert(n);
    for (const auto& [n, v] : ab) names.insert(n);
    for (const auto& n : names) {
      if (p == "/" && !opt.compare_provenance && run_attrs.count(n)) continue;
      const auto xa = aa.find(n), xb = ab.find(n);
      if (xa == aa.end() || xb == ab.end()) {
        add(fmt::format("{}: attribute '{}' only in one file", p, n));
        continue;
      }
      const AttrValue &va = xa->second, &vb = xb->second;
      if (va.is_string != vb.is_string || (va.is_string && va.text != vb.text)) {
        add(fmt::format("{}: attribute '{}' differs: '{}' vs '{}'", p, n, va.text, vb.text));
      } else if (!va.is_string) {
        bool same = va.numbers.size() == vb.numbers.size();
        for (std::size_t i = 0; same && i < va.numbers.size(); ++i)
          same = std::abs(va.numbers[i] - vb.numbers[i]) <= opt.atol + opt.rtol * std::abs(va.numbers[i]);
        if (!same) add(fmt::format("{}: attribute '{}' differs", p, n));
      }
    }
    if (ia->second != H5O_TYPE_DATASET) continue;
    const H5T_class_t ca = dataset_class(a, p), cb = dataset_class(b, p);
    if (ca != cb) {
      add(fmt::format("{}: value classes differ", p));
      continue;
    }
    Dims da, db;
    if (ca == H5T_INTEGER) {
      const auto va = ra.read<std::int64_t>(p, &da), vb = rb.read<std::int64_t>(p, &db);
      if (da != db) {
        add(fmt::format("{}: shapes differ", p));
        continue;
      }
      std::size_t count = 0, first = 0;
      for (std::size_t i = 0; i < va.size(); ++i)
        if (va[i] != vb[i] && count++ == 0) first = i;
      if (count)
        add(fmt::format("{}: {} of {} integers differ (first at element {}: {} vs {})", p, count, va.size(), first,
                        va[first], vb[first]));
    } else if (ca == H5T_FLOAT) {
      const auto va = ra.read<double>(p, &da), vb = rb.read<double>(p, &db);
      if (da != db) {
        add(fmt::format("{}: shapes differ", p));
        continue;
      }
      double scale = 0;
      for (double x : va) scale = std::max(scale, std::abs(x));
      double worst = 0;
      std::size_t count = 0, first = 0;
      for (std::size_t i = 0; i < va.size(); ++i) {
        const double d = std::abs(va[i] - vb[i]);
        if (scale > 0) worst = std::max(worst, d / scale);
        if (d > opt.atol + opt.rtol * scale && count++ == 0) first = i;
      }
      res.worst_relative = std::max(res.worst_relative, worst);
      if (count)
        add(
            fmt::format("{}: {} of {} values differ beyond the tolerance (largest relative difference {:.3g}; first at "
                        "element {}: {:.17g} vs {:.17g})",
                        p, count, va.size(), worst, first, va[first], vb[first]));
    } else {
      add(fmt::format("{}: dataset of an unsupported class", p));
    }
  }
  return res;
}

}  // namespace gf::h5
