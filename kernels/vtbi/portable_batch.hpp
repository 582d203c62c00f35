#pragma once
// The fast solver's time loop run by the shared per-lane step
// (kernels/vtbi/lane_step.hpp) on the host, lane after lane: the arithmetic
// the CUDA kernel runs, checked on any CPU. Its records are bit-identical
// to FastCrossingBatch::run with a fused instruction set (AVX2, AVX-512;
// docs/gpu.md says why). Slow (scalar, one lane at a time): for tests and
// as the reference of the GPU backend, not for studies.
#include "kernels/vtbi/fast_solver.hpp"
#include "kernels/vtbi/lane_step.hpp"

#include <cstdint>
#include <span>
#include <vector>

namespace driveby::vtbi {

/// What a StepView points at besides a lanes::LaneBatch's own arrays: the
/// lanes' irregularity grids (one copy per distinct profile, concatenated)
/// and the step's scratch.
struct StepData {
  std::vector<irregularity::Sample> nodes;
  std::vector<std::int64_t> node_first, node_count;
  std::vector<double> node_x0, node_h;
  std::vector<double> vectors;  // u~, v~, r, y, a_new: (ns + 1) x Lp each
  std::vector<double> d;        // step::Layout::doubles x Lp
  std::vector<std::int32_t> i;  // step::Layout::indices x Lp
};

/// A view of `p` (set up by FastCrossingBatch::run_with_loop, one lane per
/// lane) for the shared step; fills `data` (allocates).
step::StepView step_view(lanes::LaneBatch& p, StepData& data);

/// FastCrossingBatch::run with the shared step as the time loop (no
/// observer). Same contract and records as run().
std::vector<CrossingResult> run_portable(const FastCrossingBatch& batch, std::span<const System* const> lanes,
                                         std::span<const irregularity::Profile* const> profiles,
                                         const CrossingOptions& options);

}  // namespace driveby::vtbi
