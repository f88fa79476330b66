#include "gf/mesh/support.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {
namespace {

double parse_number(const std::string& s, const std::string& predicate) {
  std::size_t pos = 0;
  double v = 0;
  try {
    v = std::stod(s, &pos);
  } catch (const std::exception&) {
    pos = 0;
  }
  if (pos == 0 || s.find_first_not_of(" ", pos) != std::string::npos || !std::isfinite(v))
    throw UsageError(fmt::format("--fix '{}': '{}' is not a number", predicate, s));
  return v;
}

std::vector<double> parse_numbers(const std::string& list, const std::string& predicate, std::size_t count) {
  std::vector<double> out;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(parse_number(item, predicate));
  if (out.size() != count)
    throw UsageError(
        fmt::format("--fix '{}': expected {} comma-separated numbers, got {}", predicate, count, out.size()));
  return out;
}

int parse_axis(const std::string& s, const std::string& predicate) {
  if (s == "x") return 0;
  if (s == "y") return 1;
  if (s == "z") return 2;
  throw UsageError(fmt::format("--fix '{}': axis '{}' is not x, y or z", predicate, s));
}

void apply(const MultiresMesh& mesh, const std::string& predicate, std::vector<std::uint8_t>& fixed) {
  const MatrixX3d& V = mesh.V;
  const Eigen::Index n = V.rows();
  const auto colon = predicate.find(':');
  if (colon != std::string::npos) {
    const std::string kind = predicate.substr(0, colon), arg = predicate.substr(colon + 1);
    if (kind == "box") {
      const auto b = parse_numbers(arg, predicate, 6);
      for (Eigen::Index i = 0; i < n; ++i)
        if (V(i, 0) >= b[0] && V(i, 0) <= b[3] && V(i, 1) >= b[1] && V(i, 1) <= b[4] && V(i, 2) >= b[2] &&
            V(i, 2) <= b[5])
          fixed[i] = 1;
    } else if (kind == "sphere") {
      const auto s = parse_numbers(arg, predicate, 4);
      const Eigen::RowVector3d c(s[0], s[1], s[2]);
      for (Eigen::Index i = 0; i < n; ++i)
        if ((V.row(i) - c).norm() <= s[3]) fixed[i] = 1;
    } else if (kind == "lowest" || kind == "highest") {
      const auto comma = arg.find(',');
      const double frac = parse_number(arg.substr(0, comma), predicate);
      const int axis = comma == std::string::npos ? 2 : parse_axis(arg.substr(comma + 1), predicate);
      if (!(frac > 0 && frac <= 1)) throw UsageError(fmt::format("--fix '{}': fraction must be in (0, 1]", predicate));
      const double lo = V.col(axis).minCoeff(), hi = V.col(axis).maxCoeff();
      for (Eigen::Index i = 0; i < n; ++i) {
        const double t = (V(i, axis) - lo) / (hi - lo);
        if (kind == "lowest" ? t <= frac : t >= 1 - frac) fixed[i] = 1;
      }
    } else if (kind == "file") {
      std::ifstream in(arg);
      if (!in) throw Error(fmt::format("{}: cannot open vertex index file (from --fix '{}')", arg, predicate));
      std::string line;
      int lineno = 0;
      while (std::getline(in, line)) {
        ++lineno;
        line = line.substr(0, line.find('#'));
        std::replace(line.begin(), line.end(), ',', ' ');
        std::istringstream ls(line);
        std::string tok;
        while (ls >> tok) {
          long long idx = -1;
          auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), idx);
          if (ec != std::errc() || p != tok.data() + tok.size())
            throw Error(fmt::format("{}:{}: '{}' is not a vertex index", arg, lineno, tok));
          if (idx < 0 || idx >= n)
            throw Error(fmt::format("{}:{}: vertex index {} is outside 0..{}", arg, lineno, idx, n - 1));
          fixed[static_cast<std::size_t>(idx)] = 1;
        }
      }
    } else {
      throw UsageError(
          fmt::format("--fix '{}': unknown predicate kind '{}' (box, sphere, lowest, highest, file)", predicate, kind));
    }
    return;
  }
  // Half-space: AXIS OP NUMBER
  std::string p;
  for (char c : predicate)
    if (c != ' ') p += c;
  if (p.size() < 3) throw UsageError(fmt::format("--fix '{}': expected e.g. z<0.1", predicate));
  const int axis = parse_axis(p.substr(0, 1), predicate);
  std::string op;
  std::size_t k = 1;
  while (k < p.size() && (p[k] == '<' || p[k] == '>' || p[k] == '=')) op += p[k++];
  if (op != "<" && op != "<=" && op != ">" && op != ">=")
    throw UsageError(fmt::format("--fix '{}': operator '{}' is not <, <=, > or >=", predicate, op));
  const double value = parse_number(p.substr(k), predicate);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double x = V(i, axis);
    const bool in = op == "<" ? x < value : op == "<=" ? x <= value : op == ">" ? x > value : x >= value;
    if (in) fixed[i] = 1;
  }
}

}  // namespace

std::int64_t Support::num_fixed() const { return std::count(fixed.begin(), fixed.end(), 1); }
std::int64_t Support::num_free() const { return static_cast<std::int64_t>(fixed.size()) - num_fixed(); }

std::vector<std::int32_t> Support::free_domain() const {
  std::vector<std::int32_t> d;
  for (std::size_t i = 0; i < fixed.size(); ++i)
    if (!fixed[i]) d.push_back(static_cast<std::int32_t>(i));
  return d;
}

std::vector<std::int32_t> Support::fixed_domain() const {
  std::vector<std::int32_t> d;
  for (std::size_t i = 0; i < fixed.size(); ++i)
    if (fixed[i]) d.push_back(static_cast<std::int32_t>(i));
  return d;
}

std::vector<std::int64_t> Support::level_counts(const MultiresMesh& mesh, bool in_fixed) const {
  std::vector<std::int64_t> counts;
  for (int l = 0; l <= mesh.levels; ++l) {
    std::int64_t c = 0;
    for (std::int64_t i = 0; i < mesh.level_count[l]; ++i)
      if ((fixed[static_cast<std::size_t>(i)] != 0) == in_fixed) ++c;
    counts.push_back(c);
  }
  return counts;
}

Support select_support(const MultiresMesh& mesh, const std::vector<std::string>& predicates, const std::string& name) {
  Support s;
  s.predicates = predicates;
  s.fixed.assign(static_cast<std::size_t>(mesh.num_vertices()), 0);
  for (const auto& p : predicates) apply(mesh, p, s.fixed);
  const std::int64_t nf = s.num_fixed();
  std::string joined;
  for (const auto& p : predicates) joined += (joined.empty() ? "" : " ") + fmt::format("--fix '{}'", p);
  if (nf == 0)
    throw Error(
        fmt::format("{}: {} fixes no vertex (the reference problem needs a support); bounding box is "
                    "[{:.4g}, {:.4g}, {:.4g}] to [{:.4g}, {:.4g}, {:.4g}]",
                    name, joined, mesh.V.col(0).minCoeff(), mesh.V.col(1).minCoeff(), mesh.V.col(2).minCoeff(),
                    mesh.V.col(0).maxCoeff(), mesh.V.col(1).maxCoeff(), mesh.V.col(2).maxCoeff()));
  if (nf == mesh.num_vertices())
    throw Error(fmt::format("{}: {} fixes every vertex ({}); no free vertex is left to load", name, joined, nf));
  return s;
}

}  // namespace gf
