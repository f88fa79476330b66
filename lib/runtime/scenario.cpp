#include "gf/runtime/scenario.h"

#include <cerrno>
#include <cstring>
#include <optional>

#include <fmt/core.h>

#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/runtime/level_blend.h"

namespace gf {

std::vector<ScenarioLine> parse_scenario(std::string_view text, const std::string& name) {
  std::vector<ScenarioLine> lines;
  std::int64_t number = 0;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    ++number;
    Command c;
    try {
      if (parse_command(text.substr(start, end - start), c)) lines.push_back({number, c});
    } catch (const Error& e) {
      throw Error(fmt::format("{}:{}: {}", name, number, e.what()));
    }
    if (end == text.size()) break;
    start = end + 1;
  }
  return lines;
}

namespace {
// Notices for what a solve reports without failing.
void report_solve(const SolveReport& r, const std::string& name, std::int64_t line) {
  if (r.ill_conditioned)
    notice("{}:{}: the constraint set was singular at its level; solved at level {}", name, line, r.level);
  if (r.over_budget)
    notice("{}:{}: over the budget even at level {} (predicted {:.0f} us)", name, line, r.level, r.predicted_us);
  if (r.inaccurate)
    notice("{}:{}: inaccurate: the error model predicts a force error of {:.3g} for the {} constrained vertices", name,
           line, r.predicted_error, r.constraints);
  if (!r.contact_converged) notice("{}:{}: contact did not converge in {} rounds", name, line, r.contact_iterations);
}
}  // namespace

ScenarioRun run_scenario(Simulator& sim, const std::vector<ScenarioLine>& lines, const ScenarioOptions& options) {
  ScenarioRun run;
  std::int64_t current_line = 0;
  LevelBlend blend(options.blend_frames);
  std::optional<SolveReport> previous;
  CommandInterpreter interp(sim, [&](const SolveReport& r) {
    formats::Frame f;
    f.displacement = sim.displacements();
    if (options.tractions) f.traction = sim.tractions();
    f.force = r.force;
    const bool switched = previous && level_switched(*previous, r);
    previous = r;
    blend.apply(switched, f.displacement, f.force, [&](const Eigen::MatrixXd& field) { return sim.reproduce(field); });
    if (options.detail_level >= 0) run.detail_positions.push_back(sim.detail_positions(options.detail_level));
    f.constraints = r.constraints;
    f.contact = sim.contact_vertices();
    f.line = current_line;
    f.microseconds = r.microseconds;
    f.contact_iterations = r.contact_iterations;
    f.max_penetration = r.max_penetration;
    f.level = r.level;
    f.degraded = r.degraded;
    f.predicted_error = r.predicted_error;
    f.inaccurate = r.inaccurate;
    report_solve(r, options.name, current_line);
    run.frames.push_back(std::move(f));
  });
  std::string sink;  // a scenario's replies are not shown
  for (const ScenarioLine& l : lines) {
    current_line = l.number;
    sink.clear();
    try {
      if (!interp.execute(l.command, sink)) break;
    } catch (const Error& e) {
      throw Error(fmt::format("{}:{}: {}", options.name, l.number, e.what()));
    }
  }
  return run;
}

std::int64_t run_stream(Simulator& sim, std::istream& in, std::FILE* out, const std::string& out_name) {
  CommandInterpreter interp(sim);
  std::string line, reply;
  std::int64_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    reply.clear();
    const bool go_on = interp.execute_line(line, number, reply);
    // A reply that cannot be written ends the session with an error rather than answering into the void.
    if (std::fwrite(reply.data(), 1, reply.size(), out) != reply.size() || std::fflush(out) != 0)
      throw Error(
          fmt::format("-: cannot write the reply to line {} to {}: {}", number, out_name, std::strerror(errno)));
    if (!go_on) break;
  }
  return number;
}

}  // namespace gf
