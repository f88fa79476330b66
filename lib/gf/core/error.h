// Errors thrown by libgf. Tools map them to exit codes: Error -> 1, UsageError -> 2.
// Messages name the file (or flag) and the problem: "bunny.obj: edge (3, 17) has 3 faces".
#pragma once
#include <stdexcept>
#include <string>

namespace gf {

struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A command line that cannot be carried out as written (bad flag value, missing argument).
struct UsageError : Error {
  using Error::Error;
};

// A request beyond a capacity reserved up front (SimulatorOptions::max_constraints and
// max_contact_vertices): refused rather than met by allocating in a real-time path.
struct CapacityError : Error {
  using Error::Error;
};

}  // namespace gf
