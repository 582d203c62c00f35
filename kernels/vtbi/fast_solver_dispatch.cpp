// Which instruction set's lane kernel runs (kernels/vtbi/fast_solver_lanes.hpp).
#include "kernels/vtbi/fast_solver_lanes.hpp"

#include <stdexcept>
#include <string>

namespace driveby::vtbi::lanes {

#define DRIVEBY_DECLARE_KERNEL(isa)                                                    \
  namespace isa {                                                                      \
  void run(Problem& p);                                                                \
  std::size_t pack_width(std::size_t lanes);                                           \
  void scratch_sizes(const Problem& p, std::size_t& doubles, std::size_t& indices);    \
  void solve(const linalg::SkylineView& factor, double* x, std::size_t lanes,          \
             const double* rhs);                                                       \
  double peak_flops(long reps);                                                        \
  }
DRIVEBY_DECLARE_KERNEL(sse2)
#if DRIVEBY_SIMD_DISPATCH
DRIVEBY_DECLARE_KERNEL(avx2)
DRIVEBY_DECLARE_KERNEL(avx512)
#endif
#undef DRIVEBY_DECLARE_KERNEL

namespace {

/// Calls f with the kernel namespace's functions of `isa` (refusing one the
/// CPU lacks: its code would stop at an illegal instruction).
template <class F>
decltype(auto) with_kernel(simd::InstructionSet isa, F&& f) {
  if (!simd::supported(isa))
    throw std::invalid_argument("fast solver: instruction set " + std::string(simd::name(isa)) +
                                " is not supported by this CPU or build");
#if DRIVEBY_SIMD_DISPATCH
  if (isa == simd::InstructionSet::avx512)
    return f(avx512::run, avx512::pack_width, avx512::scratch_sizes, avx512::solve, avx512::peak_flops);
  if (isa == simd::InstructionSet::avx2)
    return f(avx2::run, avx2::pack_width, avx2::scratch_sizes, avx2::solve, avx2::peak_flops);
#endif
  return f(sse2::run, sse2::pack_width, sse2::scratch_sizes, sse2::solve, sse2::peak_flops);
}

}  // namespace

void run(simd::InstructionSet isa, Problem& p) {
  with_kernel(isa, [&](auto run, auto, auto, auto, auto) { run(p); });
}

std::size_t pack_width(simd::InstructionSet isa, std::size_t lanes) {
  return with_kernel(isa, [&](auto, auto width, auto, auto, auto) { return width(lanes); });
}

void scratch_sizes(simd::InstructionSet isa, const Problem& p, std::size_t& doubles, std::size_t& indices) {
  with_kernel(isa, [&](auto, auto, auto sizes, auto, auto) { sizes(p, doubles, indices); });
}

void solve(simd::InstructionSet isa, const linalg::SkylineView& factor, double* x, std::size_t lanes,
           const double* rhs) {
  with_kernel(isa, [&](auto, auto, auto, auto sweep, auto) { sweep(factor, x, lanes, rhs); });
}

}  // namespace driveby::vtbi::lanes

namespace driveby::vtbi::lanes {
double peak_flops(simd::InstructionSet isa, long reps) {
  return with_kernel(isa, [&](auto, auto, auto, auto, auto peak) { return peak(reps); });
}
}  // namespace driveby::vtbi::lanes
