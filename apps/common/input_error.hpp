#pragma once
// Bad user input (a file, a key, a value out of range). The message names the
// file, the key or row, and the allowed range; the CLI prints it and exits 2.
#include "kernels/common/problem.hpp"

#include <stdexcept>
#include <string>

namespace driveby::app {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An options struct's Problem on the command line, its key a flag:
/// "--KEY what" ("--far 0: the false-alarm rate must lie in (0, 1), e.g. 0.01").
[[noreturn]] inline void fail_flag(const Problem& problem) { throw InputError("--" + problem.phrase()); }

}  // namespace driveby::app
