// gf-simulate: run the capacitance matrix algorithm on a model (gf-greens, gf-wavelet-greens or
// gf-sparse-greens): a scenario file to a frames file, or a command stream on stdin/stdout for a
// haptics loop or any program at the other end of a pipe (formats/stream.md).
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "formats/frames_file.h"
#include "formats/hdf5_file.h"
#include "gf/atomic_file.h"
#include "gf/command_language.h"
#include "gf/error.h"
#include "gf/greens_operator.h"
#include "gf/mesh_io.h"
#include "gf/runtime_figures.h"
#include "gf/sha256.h"
#include "gf/level_blend.h"
#include "gf/simulator.h"
#include "tool_main.h"

namespace {

struct Line {
  std::int64_t number;
  gf::Command command;
};

// Every line of the scenario parsed before anything runs: a syntax error costs no work.
std::vector<Line> parse_scenario(const std::string& path) {
  const std::string text = path == "-" ? gf::read_file_bytes("/dev/stdin") : gf::read_file_bytes(path);
  std::vector<Line> lines;
  std::int64_t number = 0;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    ++number;
    gf::Command c;
    try {
      if (gf::parse_command(std::string_view(text).substr(start, end - start), c)) lines.push_back({number, c});
    } catch (const gf::Error& e) {
      throw gf::Error(fmt::format("{}:{}: {}", path, number, e.what()));
    }
    if (end == text.size()) break;
    start = end + 1;
  }
  return lines;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Simulate an elastic model from its Green's functions: the capacitance matrix algorithm (dense, or fast\n"
               "summation on wavelet GFs), displacement and normal-only constraints, sphere / plane obstacles and a point\n"
               "probe with frictionless contact. A scenario runs to a frames file (HDF5 + XDMF for ParaView / meshio);\n"
               "--stream answers one reply line per command on stdout (formats/stream.md).\n\n"
               "Commands: " +
                   std::string(gf::command_language_help()) +
                   "\n\n"
                   "Examples:\n"
                   "  gf-simulate ico.greens.h5 --scenario poke.txt -o poke.frames.h5\n"
                   "  gf-simulate ico.sparse.h5 --scenario poke.txt -o poke.frames.h5 --obj-frames poke_obj\n"
                   "  printf 'displace 40 0 0 -0.05\\nsolve\\ndisplacement 40\\nquit\\n' | gf-simulate ico.greens.h5 --stream\n"
                   "  gf-simulate ico.greens.h5 --scenario poke.txt -o ref.frames.h5 --reference   # direct BEM solves",
               "gf-simulate"};
  std::string model_path, scenario, output, obj_dir, timing_json;
  bool stream = false, reference = false, float32 = false, no_timings = false, no_tractions = false;
  gf::SimulatorOptions options;
  double cache_mb = 256;
  app.add_option("model", model_path, "Model file: gf-greens, gf-wavelet-greens or gf-sparse-greens ('-' reads stdin)")->required();
  auto* scen = app.add_option("--scenario", scenario, "Command file to run ('-' reads stdin); every 'solve' is a frame");
  auto* str = app.add_flag("--stream", stream, "Read commands from stdin, answer each on stdout (flushed)");
  auto* tim = app.add_option("--timing-json", timing_json,
                             "Measure the runtime (point contact, full update, 100-vertex patch, capacitance update, column sums;\n"
                             "with --reference one direct solve) and write the figures as JSON ('-' for stdout)");
  scen->excludes(str);
  tim->excludes(scen)->excludes(str);
  app.add_option("-o,--output", output, "Frames file (gf-frames, with an .xdmf sidecar; '-' writes stdout)")->needs(scen);
  auto* obj = app.add_option("--obj-frames", obj_dir, "Also write one OBJ per frame (deformed surface) into this folder")->needs(scen);
  int detail_level = -1;
  app.add_option("--detail-level", detail_level,
                 "Draw the OBJ frames at level of detail L (paper §9.2, Fig. 12): the level-L displacements refined to the finest "
                 "mesh by Loop subdivision, plus the rest shape's detail (displacement mapping)")
      ->check(CLI::NonNegativeNumber)
      ->needs(obj);
  app.add_flag("--reference", reference, "Solve every frame directly (assemble and factor the switched BEM system): slow, exact");
  app.add_option("--density", options.density, "Mass per volume, for the 'gravity' command (body force = density * g)")
      ->check(gf::tool::finite_non_negative);
  app.add_option("--max-contact-iterations", options.max_contact_iterations, "Active-set rounds per solve")->check(CLI::Range(1, 100000));
  app.add_option("--contact-tolerance", options.contact_tolerance, "Allowed penetration, relative to the model's bounding-box diagonal")
      ->check(gf::tool::finite_non_negative);
  app.add_option("--budget-us", options.budget_us,
                 "Per-solve time budget in microseconds: over it, constraints move to coarser levels of a hierarchical model "
                 "(0: none; the 'budget' command changes it)")
      ->check(gf::tool::finite_non_negative);
  std::string degrade = "uniform";
  int blend_frames = 0;
  app.add_option("--degrade", degrade,
                 "How a set over the budget coarsens: uniform (every constraint a level at a time, the paper's), graded "
                 "(as few as the budget needs, the middle of the set first) or graded-outskirts (the same, the outskirts first); "
                 "the 'degrade' command changes it")
      ->check(CLI::IsMember({"uniform", "graded", "graded-outskirts"}));
  app.add_option("--blend-frames", blend_frames,
                 "Scenario: when the solved constraint level changes, fade the jump of the recorded displacements and force "
                 "over N frames (geomorphing; 0: record the solutions as they are)")
      ->check(CLI::Range(0, 100000))
      ->needs(scen);
  app.add_option("--flops-per-us", options.flops_per_us,
                 "The degradation cost model's rate (flops per microsecond; 0: calibrate at start-up and learn from every "
                 "solve). A fixed rate makes the levels chosen, and the frames file, the same on every machine")
      ->check(gf::tool::finite_non_negative);
  app.add_option("--cache-mb", cache_mb, "Memory for cached capacitance factorisations, MiB")->check(gf::tool::finite_non_negative);
  app.add_flag("--float32", float32, "Store the frames' fields as float32");
  app.add_flag("--no-timings", no_timings, "Leave the solve times out of the frames file (then it is byte-reproducible)");
  app.add_flag("--no-tractions", no_tractions, "Leave the traction fields out of the frames file");

  return gf::tool::run(app, argc, argv, [&] {
    if (!stream && scenario.empty() && timing_json.empty())
      throw gf::UsageError("give --scenario FILE -o FRAMES.h5, --stream, or --timing-json FILE");
    if (!scenario.empty() && output.empty()) throw gf::UsageError("--scenario needs -o FRAMES.h5");
    if (!scenario.empty() && scenario == "-" && model_path == "-") throw gf::UsageError("the model and the scenario cannot both be stdin");
    if (stream && model_path == "-") throw gf::UsageError("--stream reads commands from stdin: the model cannot come from stdin too");
    std::vector<Line> lines;
    if (!scenario.empty()) lines = parse_scenario(scenario);

    gf::h5::Reader reader(model_path);
    const std::shared_ptr<const gf::GreensOperator> model = gf::load_greens_operator(reader);
    options.capacitance.cache_bytes = static_cast<std::int64_t>(cache_mb * 1024 * 1024);
    options.degradation = degrade == "graded"             ? gf::Degradation::graded
                          : degrade == "graded-outskirts" ? gf::Degradation::graded_outskirts
                                                          : gf::Degradation::uniform;
    std::shared_ptr<const gf::ReferenceSolver> direct;
    if (reference) direct = gf::make_reference_solver(*model);
    if (!timing_json.empty()) {
      gf::RuntimeOptions ropt;
      ropt.reference = reference;
      const gf::RuntimeFigures fig = gf::measure_runtime(model, ropt, direct);
      const std::string json = gf::to_json(fig) + "\n";
      if (timing_json == "-") gf::write_stdout(json);
      else gf::write_file_atomic(timing_json, json);
      gf::notice("{}: point contact {:.3g} us (force), {:.3g} us (full update); {}-vertex patch {:.3g} us full; capacitance update "
                 "{:.3g} us; column sum {:.3g} us",
                 model_path, fig.point_force_us, fig.point_full_us, fig.patch_size, fig.patch_full_us, fig.capacitance_update_us,
                 fig.column_sum_us);
      return;
    }
    gf::Simulator sim(model, direct, options);
    const std::string kind = reference ? std::string("reference ") + model->method() : model->kind();
    gf::detail("{}: {} vertices, {} free, {} ({:.1f} MiB of GFs)", model_path, model->num_vertices(), model->support().num_free(), kind,
               static_cast<double>(model->storage_bytes()) / (1 << 20));

    if (stream) {
      gf::CommandInterpreter interp(sim);
      std::string line, reply;
      std::int64_t number = 0;
      while (std::getline(std::cin, line)) {
        ++number;
        reply.clear();
        const bool go_on = interp.execute_line(line, number, reply);
        // A reply that cannot be written (a full disk behind a redirection) ends the session with
        // an error rather than answering into the void.
        if (std::fwrite(reply.data(), 1, reply.size(), stdout) != reply.size() || std::fflush(stdout) != 0)
          throw gf::Error(fmt::format("-: cannot write the reply to line {} to standard output: {}", number, std::strerror(errno)));
        if (!go_on) break;
      }
      return;
    }

    if (detail_level > model->mesh().levels)
      throw gf::UsageError(fmt::format("--detail-level {} is outside 0..{} (the model's levels)", detail_level, model->mesh().levels));
    if (detail_level >= 0 && reference) throw gf::UsageError("--detail-level draws from the GFs: not with --reference");
    std::vector<gf::MatrixX3d> detail_frames;  // the OBJ frames' positions at --detail-level
    gf::formats::FramesFile frames;
    frames.surface = model->mesh().finest_mesh();
    frames.model = model_path;
    frames.model_kind = kind;
    frames.youngs_modulus = model->youngs_modulus();
    frames.timings = !no_timings;
    frames.float32 = float32;
    std::int64_t current_line = 0;
    gf::LevelBlend blend(blend_frames);
    std::optional<gf::SolveReport> previous;
    gf::CommandInterpreter interp(sim, [&](const gf::SolveReport& r) {
      gf::formats::Frame f;
      f.displacement = sim.displacements();
      if (!no_tractions) f.traction = sim.tractions();
      f.force = r.force;
      const bool switched = previous && gf::level_switched(*previous, r);
      previous = r;
      blend.apply(switched, f.displacement, f.force, [&](const Eigen::MatrixXd& field) { return sim.reproduce(field); });
      if (detail_level >= 0) detail_frames.push_back(sim.detail_positions(detail_level));
      f.constraints = r.constraints;
      f.contact = sim.contact_vertices();
      f.line = current_line;
      f.microseconds = r.microseconds;
      f.contact_iterations = r.contact_iterations;
      f.max_penetration = r.max_penetration;
      f.level = r.level;
      f.degraded = r.degraded;
      if (r.ill_conditioned)
        gf::notice("{}:{}: the constraint set was singular at its level; solved at level {}", scenario, current_line, r.level);
      if (r.over_budget) gf::notice("{}:{}: over the budget even at level {} (predicted {:.0f} us)", scenario, current_line, r.level, r.predicted_us);
      if (!r.contact_converged) gf::notice("{}:{}: contact did not converge in {} rounds", scenario, current_line, r.contact_iterations);
      frames.frames.push_back(std::move(f));
    });
    std::string sink;
    for (const Line& l : lines) {
      current_line = l.number;
      sink.clear();
      try {
        if (!interp.execute(l.command, sink)) break;
      } catch (const gf::Error& e) {
        throw gf::Error(fmt::format("{}:{}: {}", scenario, l.number, e.what()));
      }
    }
    double total_us = 0;
    for (const auto& f : frames.frames) total_us += f.microseconds;

    gf::h5::Provenance prov;
    prov.writer = gf::tool::writer_name("gf-simulate");
    prov.command_line = gf::tool::command_line(argc, argv);
    prov.parameters = gf::h5::JsonObject()
                          .add("reference", reference)
                          .add("density", options.density)
                          .add("max_contact_iterations", options.max_contact_iterations)
                          .add("contact_tolerance", options.contact_tolerance)
                          .add("budget_us", options.budget_us)
                          .add("degrade", degrade)
                          .add("blend_frames", blend_frames)
                          .add("flops_per_us", options.flops_per_us)
                          .add("float32", float32)
                          .str();
    prov.inputs.emplace_back(model_path, reader.sha256());
    if (scenario != "-") prov.inputs.emplace_back(scenario, gf::sha256_hex(gf::read_file_bytes(scenario)));
    if (!obj_dir.empty()) {
      std::filesystem::create_directories(obj_dir);
      for (std::size_t i = 0; i < frames.frames.size(); ++i) {
        gf::TriMesh m = frames.surface;
        if (detail_level >= 0) m.V = detail_frames[i];
        else m.V += frames.frames[i].displacement;
        gf::write_file_atomic(fmt::format("{}/frame_{:06d}.obj", obj_dir, i), gf::format_mesh(m, gf::MeshFormat::obj));
      }
    }
    gf::formats::write_frames_file(output, frames, prov);
    gf::notice("{}: {} frames, {} vertices; {:.1f} us per solve on average ({})", output, frames.frames.size(), model->num_vertices(),
               frames.frames.empty() ? 0.0 : total_us / static_cast<double>(frames.frames.size()), kind);
  });
}
