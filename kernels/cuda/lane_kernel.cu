// The GPU backend's kernels: the shared per-lane Newmark step
// (kernels/vtbi/lane_step.hpp), one thread per lane, lanes in
// structure-of-arrays with the lane index fastest (a warp reads 32
// consecutive doubles of each item). Compiled with --fmad=false: the only
// fused multiply-adds are the step's explicit fma, as in the CPU kernel.
#include "kernels/cuda/device.hpp"

#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

namespace driveby::vtbi::cuda::device {
namespace {

constexpr int kThreads = 128;

void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess) throw std::runtime_error(std::string("CUDA: ") + what + ": " + cudaGetErrorString(e));
}

__global__ void predict_kernel(step::StepView v) {
  const std::int64_t l = static_cast<std::int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (l < v.Lp) step::predict_structure(v, l);
}

__device__ bool displacement_finite(const step::StepView& v, std::int64_t l) {
  for (int i = 0; i < v.ns; ++i)
    if (!step::finite(v.u[i * v.Lp + l])) return false;
  for (int j = 0; j < v.nv; ++j)
    if (!step::finite(v.u_v[j * v.Lp + l])) return false;
  return true;
}

__global__ void advance_kernel(step::StepView v, Extras x, long first, long count) {
  const std::int64_t l = static_cast<std::int64_t>(blockIdx.x) * blockDim.x + threadIdx.x;
  if (l >= v.Lp) return;
  const step::Layout layout(v.W, v.R, v.nv);
  const double* arrays[6] = {v.u, v.v, v.a, v.u_v, v.v_v, v.a_v};
  for (long s = 0; s < count; ++s) {
    const long n = first + s;
    step::advance(v, layout, l, n);
    if (v.failed[l] && x.failed_at[l] == 0) x.failed_at[l] = static_cast<int>(n);
    // The CPU checks finiteness every 256 steps and at the lane's last.
    if ((n % 256 == 0 || n == x.steps[l]) && x.nonfinite_at[l] == 0 && !displacement_finite(v, l))
      x.nonfinite_at[l] = static_cast<int>(n);
    for (int c = 0; c < x.channels; ++c)
      x.rec[(s * x.channels + c) * v.Lp + l] = arrays[x.rec_array[c]][x.rec_row[c] * v.Lp + l];
  }
}

unsigned blocks(std::int64_t lanes) { return static_cast<unsigned>((lanes + kThreads - 1) / kThreads); }

}  // namespace

int count(std::string* why) {
  int n = 0;
  const cudaError_t e = cudaGetDeviceCount(&n);
  if (e != cudaSuccess) {
    if (why) *why = std::string("no CUDA device: ") + cudaGetErrorString(e);
    return 0;
  }
  if (n == 0 && why) *why = "no CUDA device";
  return n;
}

std::string name() {
  cudaDeviceProp prop{};
  check(cudaGetDeviceProperties(&prop, 0), "cudaGetDeviceProperties");
  return prop.name;
}

void memory(std::size_t& free_bytes, std::size_t& total_bytes) {
  check(cudaMemGetInfo(&free_bytes, &total_bytes), "cudaMemGetInfo");
}

void* allocate(std::size_t bytes) {
  void* p = nullptr;
  check(cudaMalloc(&p, bytes == 0 ? 8 : bytes), "cudaMalloc");
  return p;
}

void release(void* p) noexcept { cudaFree(p); }

void to_device(void* dst, const void* src, std::size_t bytes) {
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyHostToDevice), "copy to the device");
}

void to_host(void* dst, const void* src, std::size_t bytes) {
  check(cudaMemcpy(dst, src, bytes, cudaMemcpyDeviceToHost), "copy from the device");
}

void zero(void* dst, std::size_t bytes) { check(cudaMemset(dst, 0, bytes), "cudaMemset"); }

void predict(const step::StepView& v) {
  predict_kernel<<<blocks(v.Lp), kThreads>>>(v);
  check(cudaGetLastError(), "predictor kernel");
  check(cudaDeviceSynchronize(), "predictor kernel");
}

void advance(const step::StepView& v, const Extras& x, long first, long count) {
  advance_kernel<<<blocks(v.Lp), kThreads>>>(v, x, first, count);
  check(cudaGetLastError(), "step kernel");
  check(cudaDeviceSynchronize(), "step kernel");
}

}  // namespace driveby::vtbi::cuda::device
