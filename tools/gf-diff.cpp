// gf-diff: compare two gf files with tolerances (golden-file regression).
#include "formats/hdf5_diff.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{
      "Compare two gf files: groups, datasets, shapes, values within tolerance, attributes.\n"
      "Exit 0 when they agree, 1 when they differ (differences on stdout), 2 for usage.\n\n"
      "Examples:\n"
      "  gf-diff tests/golden/subdivide_icosahedron_L2.h5 new.h5\n"
      "  gf-diff --rtol 1e-6 --exclude /timings a.h5 b.h5",
      "gf-diff"};
  std::string a, b;
  gf::h5::DiffOptions opt;
  app.add_option("a", a, "First file")->required();
  app.add_option("b", b, "Second file")->required();
  app.add_option("--rtol", opt.rtol, "Relative tolerance on float data, against the largest magnitude of a dataset");
  app.add_option("--atol", opt.atol, "Absolute tolerance on float data");
  app.add_flag("--provenance", opt.compare_provenance, "Also compare writer, command line and input hashes");
  app.add_option("--exclude", opt.exclude, "Object path to skip (repeatable)");
  int code = 0;
  const int rc = gf::tool::run(app, argc, argv, [&] {
    const auto r = gf::h5::diff_files(a, b, opt);
    for (const auto& d : r.differences) fmt::print("{}\n", d);
    if (!r.same()) {
      fmt::print(stderr, "gf-diff: {} and {} differ ({} difference{})\n", a, b, r.differences.size(),
                 r.differences.size() == 1 ? "" : "s");
      code = 1;
    }
  });
  return rc != 0 ? rc : code;
}
