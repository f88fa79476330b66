// gf-stats: a summary of any gf file; a sparse file's errors and compression against the dense
// GFs; a sweep of error against compression over eps and schemes (CSV). Data on stdout.
#include <string>
#include <vector>

#include "formats/hdf5_file.h"
#include "gf/studies/model_stats.h"
#include "gf/wavelets/coefficient_selection.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{
      "Summarise a gf file: sizes, counts, the per-level domain sizes (paper Table I); for a sparse GF file\n"
      "its kept blocks and compression and, with --against, its RMS and MAX errors (eq. 70-71) on the\n"
      "free-free block; with --sweep, error against compression for several eps and schemes (CSV), and with\n"
      "--selections paper,budget the paper's rule and the RMS budget side by side.\n"
      "Data goes to stdout.\n\n"
      "Examples:\n"
      "  gf-stats sphere3.mesh.h5\n"
      "  gf-stats rabbit4.sparse.h5 --against rabbit4.greens.h5\n"
      "  gf-stats rabbit4.sparse.h5 --against rabbit4.greens.h5 --json | jq .compression\n"
      "  gf-stats rabbit4.hier.h5 --against rabbit4.greens.h5          # per-level compression and errors\n"
      "  gf-stats rabbit4.greens.h5 --sweep --epsilons 0.01,0.05,0.2 --schemes lifted-linear,linear > fig14.csv\n"
      "  gf-stats rabbit4.greens.h5 --sweep --schemes lifted-linear --selections paper,budget \\\n"
      "      --epsilons 0.01,0.05,0.2 --rms-targets 0.01,0.02,0.05 > selections.csv",
      "gf-stats"};
  std::string input, against;
  bool json = false, sweep = false;
  std::vector<double> epsilons{0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5};
  std::vector<std::string> schemes{"lifted-linear", "linear", "lifted-butterfly", "butterfly"};
  std::vector<std::string> selections{"paper"};
  std::vector<double> rms_targets{0.005, 0.01, 0.02, 0.05, 0.1, 0.2};
  app.add_option("input", input, "Any gf file ('-' reads stdin)")->required();
  app.add_option("--against", against,
                 "With a gf-sparse-greens or gf-hier-greens input: the dense gf-greens file (or a "
                 "gf-wavelet-greens file, read as dense) to measure the errors against (a hierarchy: "
                 "every level's Xi[l] by the refinement relation)");
  app.add_flag("--json", json, "Machine-readable JSON instead of the text summary (with --sweep: a JSON array)");
  app.add_flag("--sweep", sweep,
               "With a gf-greens input: threshold at every --epsilons value with every --schemes scheme "
               "and write a CSV of errors and compression");
  app.add_option("--epsilons", epsilons, "With --sweep: comma-separated eps values (>= 0)")
      ->delimiter(',')
      ->check(gf::tool::finite_non_negative);
  app.add_option("--schemes", schemes, "With --sweep: comma-separated schemes")
      ->delimiter(',')
      ->check(CLI::IsMember({"lifted-linear", "linear", "lifted-butterfly", "butterfly"}));
  app.add_option("--selections", selections,
                 "With --sweep: comma-separated selection rules (paper: at every --epsilons value; budget: at "
                 "every --rms-targets value); default paper")
      ->delimiter(',')
      ->check(CLI::IsMember({"paper", "budget"}));
  app.add_option("--rms-targets", rms_targets,
                 "With --sweep and the budget selection: comma-separated free-free RMS targets R in [0, 1)")
      ->delimiter(',');

  return gf::tool::run(app, argc, argv, [&] {
    if (sweep && !against.empty()) throw gf::UsageError("--sweep and --against do not go together");
    const gf::h5::Reader reader(input);
    if (sweep) {
      std::vector<gf::WaveletScheme> ws;
      for (const auto& name : schemes) ws.push_back(gf::wavelet_scheme_from_string(name));
      bool paper = false, budget = false;
      for (const auto& name : selections)
        (gf::selection_from_string(name) == gf::Selection::paper ? paper : budget) = true;
      for (double r : rms_targets) gf::check_rms_target(r);
      const std::vector<gf::SweepRow> rows =
          budget ? gf::sweep_greens_file(reader, ws, paper ? epsilons : std::vector<double>{}, rms_targets)
                 : gf::sweep_greens_file(reader, ws, epsilons);
      fmt::print("{}", json ? gf::sweep_json(rows) : gf::sweep_csv(rows));
      return;
    }
    const gf::ModelStats s = gf::collect_stats(reader, against);
    fmt::print("{}", json ? gf::stats_json(s) : gf::stats_text(s));
  });
}
