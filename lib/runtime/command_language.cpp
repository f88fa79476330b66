#include "gf/runtime/command_language.h"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include <fmt/core.h>

#include "gf/core/error.h"

namespace gf {

namespace {

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

double number(std::string_view w, const char* what) {
  // strtod accepts what a user types (1e-3, -0.5, +2); the whole word must be used.
  const std::string s(w);
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size()) throw UsageError(fmt::format("{} '{}' is not a number", what, s));
  if (!std::isfinite(v)) throw UsageError(fmt::format("{} '{}' is not finite", what, s));
  return v;
}

std::int32_t vertex(std::string_view w) {
  std::int64_t v = -1;
  const auto [ptr, ec] = std::from_chars(w.data(), w.data() + w.size(), v);
  if (ec != std::errc() || ptr != w.data() + w.size() || v < 0 || v > INT32_MAX)
    throw UsageError(fmt::format("vertex '{}' is not a vertex index (an integer >= 0)", std::string(w)));
  return static_cast<std::int32_t>(v);
}

void arity(const std::vector<std::string_view>& w, std::size_t n, const char* usage) {
  if (w.size() != n)
    throw UsageError(fmt::format("'{}' takes {} argument{}: {}", std::string(w[0]), n - 1, n == 2 ? "" : "s", usage));
}

Eigen::Vector3d vec(const std::vector<std::string_view>& w, std::size_t i, const char* what) {
  return Eigen::Vector3d(number(w[i], what), number(w[i + 1], what), number(w[i + 2], what));
}

std::string g17(const Eigen::Vector3d& x) { return fmt::format("{:.17g} {:.17g} {:.17g}", x[0], x[1], x[2]); }

}  // namespace

bool parse_command(std::string_view line, Command& c) {
  const std::vector<std::string_view> w = split(line);
  if (w.empty() || w[0].front() == '#') return false;
  c = Command{};
  const std::string_view k = w[0];
  using K = Command::Kind;
  if (k == "traction" || k == "force" || k == "displace") {
    arity(w, 5, k == "traction" ? "traction V PX PY PZ" : k == "force" ? "force V FX FY FZ" : "displace V UX UY UZ");
    c.kind = k == "traction" ? K::traction : k == "force" ? K::force : K::displace;
    c.vertex = vertex(w[1]);
    c.a = vec(w, 2, k == "displace" ? "displacement" : k == "force" ? "force" : "traction");
  } else if (k == "normal") {
    if (w.size() != 3 && w.size() != 6) throw UsageError("'normal' takes 2 or 5 arguments: normal V UN [NX NY NZ]");
    c.kind = K::normal;
    c.vertex = vertex(w[1]);
    c.scalar = number(w[2], "normal displacement");
    if (w.size() == 6) {
      c.b = vec(w, 3, "normal");
      if (c.b.norm() == 0) throw UsageError("the normal is zero");
    }
  } else if (k == "release") {
    arity(w, 2, "release V");
    c.kind = K::release;
    c.vertex = vertex(w[1]);
  } else if (k == "displacements" && w.size() == 2) {
    c.kind = K::displacements;
    c.scalar = 1;  // a level is given
    c.vertex = vertex(w[1]);
  } else if (k == "clear" || k == "solve" || k == "displacements" || k == "contact" || k == "proxy" || k == "quit" ||
             k == "help") {
    arity(w, 1, std::string(k).c_str());
    c.kind = k == "clear"           ? K::clear
             : k == "solve"         ? K::solve
             : k == "displacements" ? K::displacements
             : k == "contact"       ? K::contact
             : k == "proxy"         ? K::proxy
             : k == "quit"          ? K::quit
                                    : K::help;
  } else if (k == "gravity" || k == "bodyforce") {
    arity(w, 4, k == "gravity" ? "gravity GX GY GZ" : "bodyforce BX BY BZ");
    c.kind = k == "gravity" ? K::gravity : K::body_force;
    c.a = vec(w, 1, k == "gravity" ? "gravity" : "body force");
  } else if (k == "displacement" || k == "tractionat") {
    arity(w, 2, k == "displacement" ? "displacement V" : "tractionat V");
    c.kind = k == "displacement" ? K::displacement : K::traction_at;
    c.vertex = vertex(w[1]);
  } else if (k == "level") {
    arity(w, 2, "level L (a constraint level stored in the model, or 'finest')");
    c.kind = K::level;
    if (w[1] == "finest")
      c.vertex = -1;
    else
      c.vertex = vertex(w[1]);  // a non-negative integer
  } else if (k == "budget") {
    arity(w, 2, "budget US (0: none)");
    c.kind = K::budget;
    c.scalar = number(w[1], "budget");
    if (c.scalar < 0) throw UsageError("the budget must be >= 0 microseconds");
  } else if (k == "degrade") {
    arity(w, 2, "degrade uniform|graded|graded-outskirts");
    c.kind = K::degrade;
    if (w[1] == "uniform")
      c.vertex = 0;
    else if (w[1] == "graded")
      c.vertex = 1;
    else if (w[1] == "graded-outskirts")
      c.vertex = 2;
    else
      throw UsageError("'degrade' takes uniform, graded or graded-outskirts");
  } else if (k == "probe") {
    if (w.size() < 2)
      throw UsageError(
          "'probe' needs a kind: probe sphere CX CY CZ R | probe plane PX PY PZ NX NY NZ | probe point X Y Z | probe "
          "off");
    const std::string_view p = w[1];
    if (p == "sphere") {
      if (w.size() != 6) throw UsageError("'probe sphere' takes 4 numbers: probe sphere CX CY CZ R");
      c.kind = K::probe_sphere;
      c.a = vec(w, 2, "sphere centre");
      c.scalar = number(w[5], "sphere radius");
      if (!(c.scalar > 0)) throw UsageError(fmt::format("the sphere radius must be > 0, not {}", std::string(w[5])));
    } else if (p == "plane") {
      if (w.size() != 8) throw UsageError("'probe plane' takes 6 numbers: probe plane PX PY PZ NX NY NZ");
      c.kind = K::probe_plane;
      c.a = vec(w, 2, "plane point");
      c.b = vec(w, 5, "plane normal");
      if (c.b.norm() == 0) throw UsageError("the plane normal is zero");
    } else if (p == "point") {
      if (w.size() != 5) throw UsageError("'probe point' takes 3 numbers: probe point X Y Z");
      c.kind = K::probe_point;
      c.a = vec(w, 2, "probe position");
    } else if (p == "off") {
      if (w.size() != 2) throw UsageError("'probe off' takes no arguments");
      c.kind = K::probe_off;
    } else {
      throw UsageError(fmt::format("unknown probe '{}' (sphere, plane, point or off)", std::string(p)));
    }
  } else {
    throw UsageError(fmt::format("unknown command '{}' (try 'help')", std::string(k)));
  }
  return true;
}

CommandInterpreter::CommandInterpreter(Simulator& sim, std::function<void(const SolveReport&)> on_solve)
    : sim_(sim), on_solve_(std::move(on_solve)) {}

bool CommandInterpreter::execute(const Command& c, std::string& reply) {
  using K = Command::Kind;
  switch (c.kind) {
    case K::traction:
      sim_.set_traction(c.vertex, c.a);
      break;
    case K::force:
      sim_.set_force(c.vertex, c.a);
      break;
    case K::displace:
      sim_.displace(c.vertex, c.a);
      break;
    case K::normal:
      if (c.b.norm() > 0)
        sim_.constrain_normal(c.vertex, c.scalar, c.b.normalized());
      else
        sim_.constrain_normal(c.vertex, c.scalar);
      break;
    case K::release:
      sim_.release(c.vertex);
      break;
    case K::clear:
      sim_.clear();
      break;
    case K::gravity:
      sim_.set_gravity(c.a);
      break;
    case K::body_force:
      sim_.set_body_force(c.a);
      break;
    case K::probe_sphere: {
      Obstacle o;
      o.kind = Obstacle::Kind::sphere;
      o.center = c.a;
      o.radius = c.scalar;
      sim_.set_obstacle(o);
      break;
    }
    case K::probe_plane: {
      Obstacle o;
      o.kind = Obstacle::Kind::plane;
      o.center = c.a;
      o.normal = c.b;
      sim_.set_obstacle(o);
      break;
    }
    case K::probe_point: {
      Obstacle o;
      o.kind = Obstacle::Kind::point;
      o.center = c.a;
      sim_.set_obstacle(o);
      break;
    }
    case K::probe_off:
      sim_.set_obstacle(Obstacle{});
      break;
    case K::level:
      sim_.set_constraint_level(c.vertex);
      break;
    case K::budget:
      sim_.set_budget(c.scalar);
      break;
    case K::degrade:
      sim_.set_degradation(c.vertex == 1   ? Degradation::graded
                           : c.vertex == 2 ? Degradation::graded_outskirts
                                           : Degradation::uniform);
      break;
    case K::solve: {
      const SolveReport r = sim_.solve();
      ++solves_;
      if (on_solve_) on_solve_(r);
      reply += fmt::format("ok force {} constraints {} us {:.1f}", g17(r.force), r.constraints, r.microseconds);
      if (r.degraded)
        reply += fmt::format(" level {}{}{}", r.level, r.over_budget ? " over-budget" : "",
                             r.ill_conditioned ? " ill-conditioned" : "");
      reply += "\n";
      return true;
    }
    case K::displacement:
      reply += "ok " + g17(sim_.displacement(c.vertex)) + "\n";
      return true;
    case K::traction_at:
      reply += "ok " + g17(sim_.traction(c.vertex)) + "\n";
      return true;
    case K::displacements: {
      const Eigen::MatrixXd u = c.scalar > 0 ? sim_.displacements_at_level(c.vertex) : sim_.displacements();
      reply += fmt::format("ok {}\n", u.rows());
      for (Eigen::Index v = 0; v < u.rows(); ++v) reply += g17(Eigen::Vector3d(u.row(v).transpose())) + "\n";
      return true;
    }
    case K::contact: {
      const std::vector<std::int32_t> cv = sim_.contact_vertices();
      reply += fmt::format("ok {}", cv.size());
      for (std::int32_t v : cv) reply += fmt::format(" {}", v);
      reply += "\n";
      return true;
    }
    case K::proxy:
      reply += fmt::format("ok {} {}\n", sim_.proxy_vertex(), g17(sim_.proxy_position()));
      return true;
    case K::quit:
      reply += "ok\n";
      return false;
    case K::help:
      reply += "ok see formats/stream.md: ";
      reply += command_language_help();
      reply += "\n";
      return true;
  }
  reply += "ok\n";
  return true;
}

bool CommandInterpreter::execute_line(std::string_view line, std::int64_t line_number, std::string& reply) {
  Command c;
  try {
    if (!parse_command(line, c)) return true;
    return execute(c, reply);
  } catch (const std::exception& e) {
    std::string msg = e.what();
    for (char& ch : msg)
      if (ch == '\n' || ch == '\r') ch = ' ';
    reply += fmt::format("error {}: {}\n", line_number, msg);
    return true;
  }
}

const char* command_language_help() {
  return "traction V PX PY PZ | force V FX FY FZ | displace V UX UY UZ | normal V UN [NX NY NZ] | release V | clear | "
         "gravity GX GY GZ | bodyforce BX BY BZ | probe sphere CX CY CZ R | probe plane PX PY PZ NX NY NZ | "
         "probe point X Y Z | probe off | level L|finest | budget US | degrade uniform|graded|graded-outskirts | solve "
         "| displacement V | displacements [L] | tractionat V | contact | proxy | help | quit";
}

}  // namespace gf
