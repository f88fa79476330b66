// gf-simulate: run the capacitance matrix algorithm on a model (gf-greens, gf-wavelet-greens or
// gf-sparse-greens): a scenario file to a frames file, or a command stream on stdin/stdout for a
// haptics loop or any program at the other end of a pipe (formats/stream.md).
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "formats/frames_file.h"
#include "formats/hdf5_file.h"
#include "gf/core/atomic_file.h"
#include "gf/core/error.h"
#include "gf/core/sha256.h"
#include "gf/mesh/mesh_io.h"
#include "gf/precompute/reference_solvers.h"
#include "gf/runtime/greens_operator.h"
#include "gf/runtime/scenario.h"
#include "gf/runtime/simulator.h"
#include "gf/studies/runtime_figures.h"
#include "tool_main.h"

namespace {

struct Flags {
  std::string model, scenario, output, obj_dir, timing_json, degrade = "uniform";
  bool stream = false, reference = false, float32 = false, no_timings = false, no_tractions = false;
  gf::SimulatorOptions options;
  double cache_mb = 256;
  int detail_level = -1, blend_frames = 0;
};

void add_flags(CLI::App& app, Flags& f) {
  app.add_option("model", f.model, "Model file: gf-greens, gf-wavelet-greens or gf-sparse-greens ('-' reads stdin)")
      ->required();
  auto* scen =
      app.add_option("--scenario", f.scenario, "Command file to run ('-' reads stdin); every 'solve' is a frame");
  auto* str = app.add_flag("--stream", f.stream, "Read commands from stdin, answer each on stdout (flushed)");
  auto* tim = app.add_option(
      "--timing-json", f.timing_json,
      "Measure the runtime (point contact, full update, 100-vertex patch, capacitance update, column sums;\n"
      "with --reference one direct solve) and write the figures as JSON ('-' for stdout)");
  scen->excludes(str);
  tim->excludes(scen)->excludes(str);
  app.add_option("-o,--output", f.output, "Frames file (gf-frames, with an .xdmf sidecar; '-' writes stdout)")
      ->needs(scen);
  auto* obj =
      app.add_option("--obj-frames", f.obj_dir, "Also write one OBJ per frame (deformed surface) into this folder")
          ->needs(scen);
  app.add_option("--detail-level", f.detail_level,
                 "Draw the OBJ frames at level of detail L (paper §9.2, Fig. 12): the level-L displacements refined to "
                 "the finest "
                 "mesh by Loop subdivision, plus the rest shape's detail (displacement mapping)")
      ->check(CLI::NonNegativeNumber)
      ->needs(obj);
  app.add_flag("--reference", f.reference,
               "Solve every frame directly (assemble and factor the switched BEM system): slow, exact");
  gf::SimulatorOptions& o = f.options;
  app.add_option("--density", o.density, "Mass per volume, for the 'gravity' command (body force = density * g)")
      ->check(gf::tool::finite_non_negative);
  app.add_option("--max-contact-iterations", o.max_contact_iterations, "Active-set rounds per solve")
      ->check(CLI::Range(1, 100000));
  app.add_option("--contact-tolerance", o.contact_tolerance,
                 "Allowed penetration, relative to the model's bounding-box diagonal")
      ->check(gf::tool::finite_non_negative);
  app.add_option(
         "--budget-us", o.budget_us,
         "Per-solve time budget in microseconds: over it, constraints move to coarser levels of a hierarchical model "
         "(0: none; the 'budget' command changes it)")
      ->check(gf::tool::finite_non_negative);
  app.add_option(
         "--degrade", f.degrade,
         "How a set over the budget coarsens: uniform (every constraint a level at a time, the paper's), graded "
         "(as few as the budget needs, the middle of the set first) or graded-outskirts (the same, the outskirts "
         "first); "
         "the 'degrade' command changes it")
      ->check(CLI::IsMember({"uniform", "graded", "graded-outskirts"}));
  app.add_option(
         "--blend-frames", f.blend_frames,
         "Scenario: when the solved constraint level changes, fade the jump of the recorded displacements and force "
         "over N frames (geomorphing; 0: record the solutions as they are)")
      ->check(CLI::Range(0, 100000))
      ->needs(scen);
  app.add_option(
         "--flops-per-us", o.flops_per_us,
         "The degradation cost model's rate (flops per microsecond; 0: calibrate at start-up and learn from every "
         "solve). A fixed rate makes the levels chosen, and the frames file, the same on every machine")
      ->check(gf::tool::finite_non_negative);
  app.add_option("--cache-mb", f.cache_mb, "Memory for cached capacitance factorisations, MiB")
      ->check(gf::tool::finite_non_negative);
  app.add_flag("--float32", f.float32, "Store the frames' fields as float32");
  app.add_flag("--no-timings", f.no_timings,
               "Leave the solve times out of the frames file (then it is byte-reproducible)");
  app.add_flag("--no-tractions", f.no_tractions, "Leave the traction fields out of the frames file");
}

void check_flags(const Flags& f) {
  if (!f.stream && f.scenario.empty() && f.timing_json.empty())
    throw gf::UsageError("give --scenario FILE -o FRAMES.h5, --stream, or --timing-json FILE");
  if (!f.scenario.empty() && f.output.empty()) throw gf::UsageError("--scenario needs -o FRAMES.h5");
  if (!f.scenario.empty() && f.scenario == "-" && f.model == "-")
    throw gf::UsageError("the model and the scenario cannot both be stdin");
  if (f.stream && f.model == "-")
    throw gf::UsageError("--stream reads commands from stdin: the model cannot come from stdin too");
}

void check_detail_level(const Flags& f, const gf::GreensOperator& model) {
  if (f.detail_level > model.mesh().levels)
    throw gf::UsageError(
        fmt::format("--detail-level {} is outside 0..{} (the model's levels)", f.detail_level, model.mesh().levels));
  if (f.detail_level >= 0 && f.reference)
    throw gf::UsageError("--detail-level draws from the GFs: not with --reference");
}

void write_runtime_figures(const Flags& f, std::shared_ptr<const gf::GreensOperator> model,
                           std::shared_ptr<const gf::ReferenceSolver> direct) {
  gf::RuntimeOptions ropt;
  ropt.reference = f.reference;
  const gf::RuntimeFigures fig = gf::measure_runtime(model, ropt, direct);
  const std::string json = gf::to_json(fig) + "\n";
  if (f.timing_json == "-")
    gf::write_stdout(json);
  else
    gf::write_file_atomic(f.timing_json, json);
  gf::notice(
      "{}: point contact {:.3g} us (force), {:.3g} us (full update); {}-vertex patch {:.3g} us full; capacitance "
      "update "
      "{:.3g} us; column sum {:.3g} us",
      f.model, fig.point_force_us, fig.point_full_us, fig.patch_size, fig.patch_full_us, fig.capacitance_update_us,
      fig.column_sum_us);
}

gf::h5::JsonObject parameters_json(const Flags& f) {
  return gf::h5::JsonObject()
      .add("reference", f.reference)
      .add("density", f.options.density)
      .add("max_contact_iterations", f.options.max_contact_iterations)
      .add("contact_tolerance", f.options.contact_tolerance)
      .add("budget_us", f.options.budget_us)
      .add("degrade", f.degrade)
      .add("blend_frames", f.blend_frames)
      .add("flops_per_us", f.options.flops_per_us)
      .add("float32", f.float32);
}

// One OBJ per frame: the deformed surface, or the positions at --detail-level.
void write_obj_frames(const Flags& f, const gf::formats::FramesFile& frames, const gf::ScenarioRun& run) {
  std::filesystem::create_directories(f.obj_dir);
  for (std::size_t i = 0; i < frames.frames.size(); ++i) {
    gf::TriMesh m = frames.surface;
    if (f.detail_level >= 0)
      m.V = run.detail_positions[i];
    else
      m.V += frames.frames[i].displacement;
    gf::write_file_atomic(fmt::format("{}/frame_{:06d}.obj", f.obj_dir, i), gf::format_mesh(m, gf::MeshFormat::obj));
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Simulate an elastic model from its Green's functions: the capacitance matrix algorithm (dense, or fast\n"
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
  Flags f;
  add_flags(app, f);

  return gf::tool::run(app, argc, argv, [&] {
    check_flags(f);
    std::vector<gf::ScenarioLine> lines;
    if (!f.scenario.empty())
      lines = gf::parse_scenario(gf::read_file_bytes(f.scenario == "-" ? "/dev/stdin" : f.scenario), f.scenario);
    gf::h5::Reader reader(f.model);
    const std::shared_ptr<const gf::GreensOperator> model = gf::load_greens_operator(reader);
    f.options.capacitance.cache_bytes = static_cast<std::int64_t>(f.cache_mb * 1024 * 1024);
    f.options.degradation = f.degrade == "graded"             ? gf::Degradation::graded
                            : f.degrade == "graded-outskirts" ? gf::Degradation::graded_outskirts
                                                              : gf::Degradation::uniform;
    std::shared_ptr<const gf::ReferenceSolver> direct;
    if (f.reference) direct = gf::make_reference_solver(*model);
    if (!f.timing_json.empty()) return write_runtime_figures(f, model, direct);
    gf::Simulator sim(model, direct, f.options);
    const std::string kind = f.reference ? std::string("reference ") + model->method() : model->kind();
    gf::detail("{}: {} vertices, {} free, {} ({:.1f} MiB of GFs)", f.model, model->num_vertices(),
               model->support().num_free(), kind, static_cast<double>(model->storage_bytes()) / (1 << 20));
    if (f.stream) {
      gf::run_stream(sim, std::cin, stdout);
      return;
    }
    check_detail_level(f, *model);
    gf::ScenarioRun run = gf::run_scenario(sim, lines,
                                           {.name = f.scenario,
                                            .tractions = !f.no_tractions,
                                            .blend_frames = f.blend_frames,
                                            .detail_level = f.detail_level});

    const gf::formats::FramesFile frames{.surface = model->mesh().finest_mesh(),
                                         .model = f.model,
                                         .model_kind = kind,
                                         .youngs_modulus = model->youngs_modulus(),
                                         .frames = std::move(run.frames),
                                         .timings = !f.no_timings,
                                         .error_model = model->has_error_model(),
                                         .float32 = f.float32};
    std::vector<std::pair<std::string, std::string>> inputs{{f.model, reader.sha256()}};
    if (f.scenario != "-") inputs.emplace_back(f.scenario, gf::sha256_hex(gf::read_file_bytes(f.scenario)));
    if (!f.obj_dir.empty()) write_obj_frames(f, frames, run);
    gf::formats::write_frames_file(f.output, frames, gf::tool::provenance(app, argc, argv, parameters_json(f), inputs));
    double total_us = 0;
    for (const auto& frame : frames.frames) total_us += frame.microseconds;
    gf::notice("{}: {} frames, {} vertices; {:.1f} us per solve on average ({})", f.output, frames.frames.size(),
               model->num_vertices(),
               frames.frames.empty() ? 0.0 : total_us / static_cast<double>(frames.frames.size()), kind);
  });
}
