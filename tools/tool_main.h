// What every gf tool shares: --version, -q/-v, the provenance of its output file, and the mapping
// of errors to exit codes (0 success, 1 failure, 2 usage). Not an algorithm: tools stay thin.
#pragma once
#include <cmath>
#include <cstdlib>
#include <exception>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include "formats/hdf5_file.h"
#include "gf/core/error.h"
#include "gf/core/log.h"
#include "gf/core/version.h"

namespace gf::tool {

inline std::string command_line(int argc, char** argv) {
  std::string s;
  for (int i = 0; i < argc; ++i) {
    std::string a = argv[i];
    const bool quote = a.empty() || a.find_first_of(" \t\"'<>|&;$*?") != std::string::npos;
    if (quote) {
      std::string q = "'";
      for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
      a = q + "'";
    }
    s += (i ? " " : "") + a;
  }
  return s;
}

// A finite number >= 0 (CLI11's NonNegativeNumber prints the whole double range in its message).
inline const CLI::Validator finite_non_negative(
    [](std::string& s) {
      char* end = nullptr;
      const double v = std::strtod(s.c_str(), &end);
      if (s.empty() || *end != '\0' || !std::isfinite(v) || v < 0)
        return std::string("must be a finite number >= 0, not '") + s + "'";
      return std::string();
    },
    "EPS>=0");

inline std::string writer_name(const std::string& tool) { return fmt::format("{} {}", tool, gf::version_string); }

// What a tool records in the root attributes of its output file (formats/README.md): the writer
// (the tool, named as the app, and gf's version), the command line as typed, the tool's resolved
// parameters, and the (name, SHA-256) of each input.
inline h5::Provenance provenance(const CLI::App& app, int argc, char** argv, const h5::JsonObject& parameters,
                                 std::vector<std::pair<std::string, std::string>> inputs) {
  h5::Provenance p;
  p.writer = writer_name(app.get_name());
  p.command_line = command_line(argc, argv);
  p.parameters = parameters.str();
  p.inputs = std::move(inputs);
  return p;
}

// Adds --version, --quiet, --verbose; runs `body` after parsing; maps exceptions to exit codes.
inline int run(CLI::App& app, int argc, char** argv, const std::function<void()>& body) {
  bool quiet = false, verbose = false;
  app.add_flag_callback(
      "--version",
      [&app] {
        fmt::print("{} {}\n", app.get_name(), gf::version_string);
        throw CLI::Success();
      },
      "Print the version and exit");
  app.add_flag("-q,--quiet", quiet, "No notices or progress bars on stderr");
  app.add_flag("-v,--verbose", verbose, "More detail on stderr");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::Success&) {
    return 0;
  } catch (const CLI::ParseError& e) {
    fmt::print(stderr, "{}: {}\nRun with --help for usage.\n", app.get_name(), e.what());
    return 2;
  }
  set_verbosity(quiet ? Verbosity::quiet : verbose ? Verbosity::verbose : Verbosity::normal);
  try {
    body();
    return 0;
  } catch (const gf::UsageError& e) {
    fmt::print(stderr, "{}: {}\nRun with --help for usage.\n", app.get_name(), e.what());
    return 2;
  } catch (const gf::Error& e) {
    fmt::print(stderr, "{}: {}\n", app.get_name(), e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "{}: out of memory\n", app.get_name());
    return 1;
  } catch (const std::exception& e) {
    fmt::print(stderr, "{}: internal error: {}\n", app.get_name(), e.what());
    return 1;
  }
}

}  // namespace gf::tool
