// The simulator's command language (formats/stream.md), shared by `gf-simulate --stream` (one
// reply line per command, flushed) and `--scenario FILE` (every `solve` is a frame).
//
// A line holds one command; blank lines and lines starting with '#' are skipped (no reply).
// Vertices are 0-based indices in the mesh's vertex order (gf-subdivide --export-mesh). Replies
// begin with `ok` or are `error LINE: MESSAGE`; numbers print with 17 significant digits so a
// reply reads back to the same double.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>

#include <Eigen/Core>

#include "gf/runtime/simulator.h"

namespace gf {

struct Command {
  enum class Kind {
    traction,
    force,
    displace,
    normal,
    release,
    clear,
    gravity,
    body_force,
    probe_sphere,
    probe_plane,
    probe_point,
    probe_off,
    probe_tool,   // a sphere placed on a surface point's normal, at a depth
    probe_press,  // the same sphere, at the depth that gives a target normal force
    solve,
    displacement,
    displacements,
    traction_at,
    contact,
    proxy,
    quit,
    help,
    level,
    budget,
    degrade,
  } kind = Kind::help;
  std::int32_t vertex = -1;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();
  double scalar = 0;
  double radius = 0;  // probe_tool / probe_press: the sphere's radius (scalar is the depth / the force)
};

// Where `probe tool P N R DEPTH` puts the sphere: on the outward normal n̂ = N/|N| at the surface
// point P, its centre P + n̂ (R - DEPTH), so that it penetrates the undeformed tangent plane by
// DEPTH (length units; DEPTH < 0 holds it above the surface).
Eigen::Vector3d tool_centre(const Eigen::Vector3d& point, const Eigen::Vector3d& normal, double radius, double depth);

// Force mode of the tool (`probe press P N R F`): the depth at which the normal force the sphere
// exerts, -force·n̂ of a solve, equals `target` (> 0, in force units). The force is
// non-decreasing in the depth (a deeper sphere constrains a superset of vertices further in), so
// the depth is found by bracketing (doubling from a depth of R/64 until the force reaches the
// target) and then the Illinois variant of regula falsi (a secant step kept inside the bracket,
// with bisection when it would leave it or stall), to |force - target| <= 1e-9 target or a depth
// bracket narrower than 1e-14 of the model's size, at most 100 solves. Leaves the sphere at that
// depth and the simulator's results those of a solve there. Throws gf::Error when the target is
// not reached within a depth of the model's bounding-box diagonal, or when a solve fails (then
// the obstacle is put back as it was; the results are those of the last successful trial).
struct PressResult {
  double depth = 0;
  SolveReport report;
  int solves = 0;
};
PressResult press_tool(Simulator& sim, const Eigen::Vector3d& point, const Eigen::Vector3d& normal, double radius,
                       double target);

// Parses one line (without its newline). Returns false for a blank or comment line. Throws
// gf::UsageError with a message (no line number) for anything malformed: an unknown command, a
// wrong number of arguments, a number that does not parse or is not finite, a vertex that is not
// a non-negative integer.
bool parse_command(std::string_view line, Command& out);

// Runs commands on a simulator and writes their replies.
class CommandInterpreter {
 public:
  // `on_solve` is called after every successful `solve` (the scenario records a frame there).
  explicit CommandInterpreter(Simulator& sim, std::function<void(const SolveReport&)> on_solve = {});

  // Executes one command; appends the reply (one line, or `ok N` and N lines for
  // `displacements`) with newlines to `reply`. Throws gf::Error / UsageError from the simulator
  // (the caller formats `error LINE: MESSAGE`). Returns false after `quit`.
  bool execute(const Command& c, std::string& reply);

  // Parses and executes one input line, catching every error into `error LINE: MESSAGE`.
  // Returns false after `quit`.
  bool execute_line(std::string_view line, std::int64_t line_number, std::string& reply);

  std::int64_t solves() const { return solves_; }

 private:
  Simulator& sim_;
  std::function<void(const SolveReport&)> on_solve_;
  std::int64_t solves_ = 0;
};

// The command summary printed by `help` and `gf-simulate --help`.
const char* command_language_help();

}  // namespace gf
