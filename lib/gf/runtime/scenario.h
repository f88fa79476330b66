// Running the command language (gf/runtime/command_language.h, formats/stream.md) on a Simulator:
//
//   a scenario   every line parsed first (a syntax error costs no work), then run; every `solve`
//                records a frame: the displacements and tractions (n x 3, by vertex), the constraint
//                force, the contact set and the solve's report. With blend_frames > 0 the recorded
//                displacements and force fade over constraint-level switches (gf/runtime/level_blend.h);
//                with detail_level >= 0 the frame's positions at that level of detail are kept too
//                (paper §9.2, Simulator::detail_positions).
//   a stream     one reply line per input line, written and flushed before the next line is read
//                (a haptics loop or any program at the other end of a pipe).
//
// Only Simulator's public interface is used. Units: the model's (lengths, pressures as E).
#pragma once
#include <cstdint>
#include <cstdio>
#include <istream>
#include <string>
#include <string_view>
#include <vector>

#include "formats/frames_file.h"
#include "gf/runtime/command_language.h"
#include "gf/runtime/simulator.h"

namespace gf {

struct ScenarioLine {
  std::int64_t number = 0;  // 1-based line of the scenario text
  Command command;
};

// Every command line of `text` (blank and comment lines skipped). Throws gf::Error
// "NAME:LINE: message" for the first malformed line, `name` naming the scenario.
std::vector<ScenarioLine> parse_scenario(std::string_view text, const std::string& name);

struct ScenarioOptions {
  std::string name = "scenario";  // for messages: "NAME:LINE: ..."
  bool tractions = true;          // record each frame's traction field
  int blend_frames = 0;           // fade level switches over this many frames (0: record the solutions as they are)
  int detail_level = -1;          // >= 0: also keep each frame's positions at this level of detail
};

struct ScenarioRun {
  std::vector<formats::Frame> frames;       // one per successful `solve`, `line` its scenario line
  std::vector<MatrixX3d> detail_positions;  // per frame (detail_level >= 0), n x 3 positions
};

// Runs `lines` until the end or `quit`. Notices (not errors) for a solve that was singular at its
// level, over the budget, or whose contact did not converge. Throws gf::Error "NAME:LINE: message"
// for a command the simulator refuses (detail_level must be one of the model's levels, and not on
// a reference simulator: Simulator::detail_positions).
ScenarioRun run_scenario(Simulator& sim, const std::vector<ScenarioLine>& lines, const ScenarioOptions& options = {});

// Reads lines from `in` until its end or `quit`, writing each reply to `out` and flushing it
// (errors in a line are replies: `error LINE: MESSAGE`). Throws gf::Error when a reply cannot be
// written (a full disk behind a redirection), naming `out_name`. Returns the lines read.
std::int64_t run_stream(Simulator& sim, std::istream& in, std::FILE* out,
                        const std::string& out_name = "standard output");

}  // namespace gf
