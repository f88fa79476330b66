// Compares two gf files object by object, for golden-file regression (tests/golden/) and for
// users checking that a rebuilt model matches: same groups and datasets, same shapes and value
// classes, integers equal, floats within |a - b| <= atol + rtol * max|a|, attributes equal
// (floats within the same tolerance), except the provenance attributes that name the run
// (writer, command_line, input_files, input_sha256) unless `compare_provenance`.
#pragma once
#include <string>
#include <vector>

namespace gf::h5 {

struct DiffOptions {
  double rtol = 1e-12;
  double atol = 0.0;
  bool compare_provenance = false;
  std::vector<std::string> exclude;  // object paths (and everything under them) to skip
};

struct DiffResult {
  std::vector<std::string> differences;  // one line each; empty when the files agree
  double worst_relative = 0;             // largest |a - b| / max|a| seen in float data
  bool same() const { return differences.empty(); }
};

DiffResult diff_files(const std::string& a, const std::string& b, const DiffOptions& options = {});

}  // namespace gf::h5
