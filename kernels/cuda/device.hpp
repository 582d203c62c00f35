#pragma once
// The CUDA runtime calls and kernels of the GPU backend, behind plain C++
// declarations (defined in lane_kernel.cu, built only with DRIVEBY_CUDA):
// kernels/cuda/crossing_batch.cpp drives them and includes no CUDA header.
// Every function throws std::runtime_error with the runtime's message on
// failure.
#include "kernels/vtbi/lane_step.hpp"

#include <cstddef>
#include <cstdint>
#include <string>

namespace driveby::vtbi::cuda::device {

/// Devices the runtime sees (0 with the reason in `why` when none or no driver).
int count(std::string* why);
/// Name and free / total memory of device 0.
std::string name();
void memory(std::size_t& free_bytes, std::size_t& total_bytes);

void* allocate(std::size_t bytes);
void release(void* p) noexcept;
void to_device(void* dst, const void* src, std::size_t bytes);
void to_host(void* dst, const void* src, std::size_t bytes);
void zero(void* dst, std::size_t bytes);

/// What the time loop keeps per lane besides the step's own data.
struct Extras {
  const int* steps = nullptr;    // the lane's own last step (its finiteness check)
  int* failed_at = nullptr;      // first step whose capacitance failed (0: none)
  int* nonfinite_at = nullptr;   // first checked step whose displacement was not finite (0: none)
  // Recorded state entries: entry c is row rec_row[c] of array rec_array[c]
  // (0..5: u, v, a, u_v, v_v, a_v), written after every step at
  // rec[(s * channels + c) * Lp + l] for step first + s of the block.
  const int* rec_array = nullptr;
  const int* rec_row = nullptr;
  int channels = 0;
  double* rec = nullptr;
};

/// u~, v~ of every lane from its state (before the first step).
void predict(const step::StepView& v);
/// Steps first .. first + count - 1 of every lane, one thread per lane;
/// returns when they are done.
void advance(const step::StepView& v, const Extras& x, long first, long count);

}  // namespace driveby::vtbi::cuda::device
