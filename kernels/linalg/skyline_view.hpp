#pragma once
// The arrays of a skyline factor A = L D L^T (L unit lower), as the
// triangular sweeps read them: the CPU lane kernels (skyline_sweep.hpp) and
// the host/device lane step (kernels/vtbi/lane_step.hpp, also compiled by
// nvcc) alike, so it includes nothing.
#include <cstddef>

namespace driveby::linalg {

/// The arrays of a factor (SkylineCholesky::view()): row i of L holds columns
/// first[i] .. i-1 at lower[start[i] ..]; row i of L^T (column i of L) holds
/// rows i+1 .. last[i] at upper[ustart[i] ..] (zero where row k's envelope
/// starts after i); inv_d[i] = 1 / D_ii.
struct SkylineView {
  int n = 0;
  const int* first = nullptr;
  const std::size_t* start = nullptr;
  const double* lower = nullptr;
  const int* last = nullptr;
  const std::size_t* ustart = nullptr;
  const double* upper = nullptr;
  const double* inv_d = nullptr;
};

}  // namespace driveby::linalg
