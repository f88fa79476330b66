// What the gf-precompute tests share (tests/tools/test_gf_precompute.cpp, tests/fem/
// test_fem_precompute.cpp): the model they precompute and the check of a refused run.
#pragma once
#include <string>

#include <gtest/gtest.h>

#include "sphere_models.h"
#include "test_support.h"

namespace gf::test_precompute {

using test::run;
using test::scratch;
using test::tool;

inline const std::string& precompute_tool() {
  static const std::string path = test::tool("gf-precompute");
  return path;
}

// A 162-vertex Loop sphere standing on its lowest 20% (gf-subdivide -l 2 --fix lowest:0.2).
inline const std::string& mesh_file() { return test::sphere_mesh_file(2); }

// gf-precompute ARGS fails with exit code `code`, says `what` on stderr and leaves no `output`.
inline void expect_failure(const std::string& args, int code, const std::string& what, const std::string& output) {
  const auto r = test::run(precompute_tool() + " " + args);
  EXPECT_EQ(r.exit_code, code) << args << "\n" << r.err;
  EXPECT_NE(r.err.find(what), std::string::npos) << args << "\n" << r.err;
  EXPECT_FALSE(test::file_exists(output)) << output;
}

}  // namespace gf::test_precompute
