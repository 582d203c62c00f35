// Which instruction set's lane kernel runs (kernels/vtbi/fast_solver_lanes.hpp).
#include "kernels/vtbi/fast_solver_lanes.hpp"

#include <stdexcept>
#include <string>

namespace driveby::vtbi::lanes {

#define DRIVEBY_DECLARE_KERNEL(isa)                                                    \
  namespace isa {                                                                      \
  void run(LaneBatch& p);                                                              \
  std::size_t pack_width(std::size_t lanes);                                           \
  void scratch_sizes(const LaneBatch& p, std::size_t& doubles, std::size_t& indices);  \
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

#define DRIVEBY_KERNEL(set)                                                                          \
  Kernel {                                                                                           \
    .isa = simd::InstructionSet::set, .run = set::run, .pack_width = set::pack_width,                \
    .scratch_sizes = set::scratch_sizes, .solve = set::solve, .peak_flops = set::peak_flops          \
  }
constexpr Kernel kKernels[] = {
    DRIVEBY_KERNEL(sse2),
#if DRIVEBY_SIMD_DISPATCH
    DRIVEBY_KERNEL(avx2),
    DRIVEBY_KERNEL(avx512),
#endif
};
#undef DRIVEBY_KERNEL

}  // namespace

const Kernel& kernel(simd::InstructionSet isa) {
  if (simd::supported(isa))
    for (const Kernel& k : kKernels)
      if (k.isa == isa) return k;
  throw std::invalid_argument("fast solver: instruction set " + std::string(simd::name(isa)) +
                              " is not supported by this CPU or build");
}

}  // namespace driveby::vtbi::lanes
