#pragma once
// Where a structure's crossings are integrated, chosen in one place for the
// Monte Carlo engine and `driveby simulate` alike: the CPU's lane kernel
// (the instruction set of CrossingOptions::instruction_set, else
// simd::active(): the table of kernels/vtbi/fast_solver_lanes.hpp) or the
// GPU backend (crossing_batch.hpp). Either gives the same records, bit for
// bit, on a CPU with a fused kernel (docs/gpu.md).
#include "kernels/cuda/crossing_batch.hpp"

#include <memory>
#include <span>
#include <vector>

namespace driveby::vtbi {

class CrossingRunner {
 public:
  /// Keeps a reference to `batch` (which must outlive this); on the GPU its
  /// constant data go to the device at the first run.
  CrossingRunner(Device device, const FastCrossingBatch& batch);
  ~CrossingRunner();
  CrossingRunner(const CrossingRunner&) = delete;
  CrossingRunner& operator=(const CrossingRunner&) = delete;

  Device device() const { return gpu_ ? Device::cuda : Device::cpu; }

  /// FastCrossingBatch::run's contract (no observer on the GPU): on the CPU
  /// several lanes ride in packs, one lane alone in the scalar loop; on the
  /// GPU a thread per lane. Throws std::runtime_error when the GPU backend is
  /// unavailable or the device fails.
  std::vector<CrossingResult> run(std::span<const System* const> lanes,
                                  std::span<const irregularity::Profile* const> profiles,
                                  const CrossingOptions& options) const;

 private:
  const FastCrossingBatch& batch_;
  std::unique_ptr<cuda::CrossingBatch> gpu_;
};

}  // namespace driveby::vtbi
