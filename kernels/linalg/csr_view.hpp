#pragma once
// The rows of a sparse matrix as its non-zeros in compressed-row form, as
// the lane kernels read them: the CPU kernels and the host/device lane step
// (kernels/vtbi/lane_step.hpp, also compiled by nvcc) alike, so it includes
// nothing. Row i holds col[k], value[k] for k in [start[i], start[i + 1]).
namespace driveby::linalg {

struct CsrView {
  const int* start = nullptr;
  const int* col = nullptr;
  const double* value = nullptr;
};

}  // namespace driveby::linalg
