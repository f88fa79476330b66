// The message of the gf::Error a call throws, for tests that check what a refusal says.
#pragma once
#include <string>

#include "gf/core/error.h"

namespace gf::test {

// The what() of the gf::Error (or gf::UsageError) that `f` throws; "(no error)" when it throws none.
template <class F>
std::string error_message(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace gf::test
