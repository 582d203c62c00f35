#pragma once
// The one error of the results files, in a header of its own so that the
// format-free HDF5 helpers (hdf5_file.hpp) throw it without the schema.
#include <stdexcept>

namespace driveby::montecarlo {

/// A result file that is not what a study writes: the message names the
/// file, the line (where known) and what is wrong.
class ResultsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace driveby::montecarlo
