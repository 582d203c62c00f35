#pragma once
// Functions shared by host code and CUDA device code (the fast solver's
// per-lane step, kernels/vtbi/lane_step.hpp, and what it calls) carry
// DRIVEBY_HOST_DEVICE: __host__ __device__ under nvcc, nothing otherwise,
// so the C++ compilers see plain inline functions.
#if defined(__CUDACC__)
#define DRIVEBY_HOST_DEVICE __host__ __device__
#else
#define DRIVEBY_HOST_DEVICE
#endif
