#pragma once
// Bad user input (a file, a key, a value out of range). The message names the
// file, the key or row, and the allowed range; the CLI prints it and exits 2.
#include <stdexcept>
#include <string>

namespace driveby::app {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace driveby::app
