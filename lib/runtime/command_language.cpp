#include "gf/runtime/command_language.h"

#include <algorithm>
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
          "tool PX PY PZ NX NY NZ R DEPTH | probe press PX PY PZ NX NY NZ R FORCE | probe off");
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
    } else if (p == "tool" || p == "press") {
      const bool tool = p == "tool";
      if (w.size() != 10)
        throw UsageError(tool ? "'probe tool' takes 8 numbers: probe tool PX PY PZ NX NY NZ R DEPTH"
                              : "'probe press' takes 8 numbers: probe press PX PY PZ NX NY NZ R FORCE");
      c.kind = tool ? K::probe_tool : K::probe_press;
      c.a = vec(w, 2, "surface point");
      c.b = vec(w, 5, "surface normal");
      if (c.b.norm() == 0) throw UsageError("the surface normal is zero");
      c.radius = number(w[8], "sphere radius");
      if (!(c.radius > 0)) throw UsageError(fmt::format("the sphere radius must be > 0, not {}", std::string(w[8])));
      c.scalar = number(w[9], tool ? "depth" : "force");
      if (!tool && !(c.scalar > 0))
        throw UsageError(fmt::format("the target force must be > 0, not {}", std::string(w[9])));
    } else if (p == "off") {
      if (w.size() != 2) throw UsageError("'probe off' takes no arguments");
      c.kind = K::probe_off;
    } else {
      throw UsageError(fmt::format("unknown probe '{}' (sphere, plane, point, tool, press or off)", std::string(p)));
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
    case K::probe_tool: {
      Obstacle o;
      o.kind = Obstacle::Kind::sphere;
      o.center = tool_centre(c.a, c.b, c.radius, c.scalar);
      o.radius = c.radius;
      sim_.set_obstacle(o);
      break;
    }
    case K::probe_press: {
      const PressResult r = press_tool(sim_, c.a, c.b, c.radius, c.scalar);
      reply += fmt::format("ok depth {:.17g} force {} solves {}\n", r.depth, g17(r.report.force), r.solves);
      return true;
    }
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
      if (r.inaccurate) reply += fmt::format(" inaccurate {:.3g}", r.predicted_error);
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

Eigen::Vector3d tool_centre(const Eigen::Vector3d& point, const Eigen::Vector3d& normal, double radius, double depth) {
  return point + normal.normalized() * (radius - depth);
}

PressResult press_tool(Simulator& sim, const Eigen::Vector3d& point, const Eigen::Vector3d& normal, double radius,
                       double target) {
  if (!(radius > 0) || !std::isfinite(radius)) throw Error(fmt::format("probe press: radius {} is not > 0", radius));
  if (!(target > 0) || !std::isfinite(target))
    throw Error(fmt::format("probe press: target force {} is not > 0", target));
  const Eigen::Vector3d n = normal.normalized();
  const Obstacle before = sim.obstacle();
  PressResult r;
  // The normal force at a depth: what the sphere pushes into the body along -n.
  auto force_at = [&](double depth) {
    Obstacle o;
    o.kind = Obstacle::Kind::sphere;
    o.center = tool_centre(point, n, radius, depth);
    o.radius = radius;
    sim.set_obstacle(o);
    r.report = sim.solve();
    r.depth = depth;
    ++r.solves;
    return -r.report.force.dot(n);
  };
  try {
    const double size = sim.model_size();
    const double tol = 1e-9 * target;
    const int max_solves = 100;
    // Bracket [lo, hi] with f(lo) < target <= f(hi).
    double lo = 0, flo = force_at(0);
    if (flo >= target - tol) return r;  // touching already pushes that hard (a concave spot)
    double hi = radius / 64, fhi = force_at(hi);
    while (fhi < target - tol) {
      if (hi >= size || r.solves >= max_solves)
        throw Error(fmt::format("probe press: the force {:.6g} is not reached within a depth of {:.6g} (it is {:.6g})",
                                target, hi, fhi));
      lo = hi;
      flo = fhi;
      hi = std::min(2 * hi, size);
      fhi = force_at(hi);
    }
    if (std::abs(fhi - target) <= tol) return r;
    // Illinois: regula falsi whose retained end's value is halved when the same end is kept twice, so the
    // bracket shrinks from both sides; bisection when the secant is degenerate.
    int side = 0;
    double d = hi, fd = fhi;
    while (r.solves < max_solves && hi - lo > 1e-14 * size) {
      double next = fhi > flo ? lo + (target - flo) * (hi - lo) / (fhi - flo) : 0.5 * (lo + hi);
      if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
      d = next;
      fd = force_at(d);
      if (std::abs(fd - target) <= tol) break;
      if (fd < target) {
        lo = d;
        flo = fd;
        if (side == -1) fhi = target + 0.5 * (fhi - target);
        side = -1;
      } else {
        hi = d;
        fhi = fd;
        if (side == 1) flo = target - 0.5 * (target - flo);
        side = 1;
      }
    }
    if (r.depth != d) force_at(d);
    return r;
  } catch (...) {
    sim.set_obstacle(before);
    throw;
  }
}

const char* command_language_help() {
  return "traction V PX PY PZ | force V FX FY FZ | displace V UX UY UZ | normal V UN [NX NY NZ] | release V | clear | "
         "gravity GX GY GZ | bodyforce BX BY BZ | probe sphere CX CY CZ R | probe plane PX PY PZ NX NY NZ | "
         "probe point X Y Z | probe tool PX PY PZ NX NY NZ R DEPTH | probe press PX PY PZ NX NY NZ R FORCE | probe off "
         "| "
         "level L|finest | budget US | degrade uniform|graded|graded-outskirts | solve "
         "| displacement V | displacements [L] | tractionat V | contact | proxy | help | quit";
}

}  // namespace gf
