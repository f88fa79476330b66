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
};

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
