#include "kernels/cuda/crossing_runner.hpp"

namespace driveby::vtbi {

CrossingRunner::CrossingRunner(Device device, const FastCrossingBatch& batch)
    : batch_(batch), gpu_(device == Device::cuda ? std::make_unique<cuda::CrossingBatch>(batch) : nullptr) {}

CrossingRunner::~CrossingRunner() = default;

std::vector<CrossingResult> CrossingRunner::run(std::span<const System* const> lanes,
                                                std::span<const irregularity::Profile* const> profiles,
                                                const CrossingOptions& options) const {
  if (gpu_) return gpu_->run(lanes, profiles, options);
  return batch_.run(lanes, profiles, options, /*simd=*/lanes.size() > 1);
}

}  // namespace driveby::vtbi
