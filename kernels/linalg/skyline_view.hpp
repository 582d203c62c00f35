#pragma once
// The arrays of a skyline factor A = L D L^T (L unit lower), as the
// triangular sweeps read them: the CPU lane kernels (skyline_sweep.hpp) and
// the host/device lane step (kernels/vtbi/lane_step.hpp, also compiled by
// nvcc) alike, so it includes nothing.
#include <cstddef>

namespace driveby::linalg {

/// How many of a row's newest columns the CPU sweeps keep in registers
/// (skyline_sweep.hpp): rows of up to this many entries (87 % of the
/// track-bridge rows of the paper model; 4 covered 76 %) then touch no stored
/// value of the solution at all. 6 was the fastest of 4, 5, 6 and 8 at 8 and
/// 16 lanes (docs/performance.md).
constexpr int kSweepWindow = 6;

/// One triangle's rows split for the register window: row r (in sweep
/// order) has its far columns (more than kSweepWindow from the diagonal)
/// at col/value[far_start[r] .. far_start[r + 1]) in the sweep's order of
/// summation, and the coefficients of the kSweepWindow nearest columns at
/// near[r * kSweepWindow ..], zero where the envelope does not reach.
struct WindowedRows {
  const int* far_start = nullptr;
  const int* far_col = nullptr;
  const double* far_value = nullptr;
  const double* near = nullptr;
};

/// The arrays of a factor (SkylineCholesky::view()): row i of L holds columns
/// first[i] .. i-1 at lower[start[i] ..]; row i of L^T (column i of L) holds
/// rows i+1 .. last[i] at upper[ustart[i] ..] (zero where row k's envelope
/// starts after i); inv_d[i] = 1 / D_ii. forward / backward: the same rows
/// of L and of L^T as the CPU sweeps read them.
struct SkylineView {
  int n = 0;
  const int* first = nullptr;
  const std::size_t* start = nullptr;
  const double* lower = nullptr;
  const int* last = nullptr;
  const std::size_t* ustart = nullptr;
  const double* upper = nullptr;
  const double* inv_d = nullptr;
  WindowedRows forward, backward;
};

}  // namespace driveby::linalg
