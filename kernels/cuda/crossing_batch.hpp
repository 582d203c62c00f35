#pragma once
// The GPU backend of the fast solver, behind a plain C++ interface: no CUDA
// header here, so the engine and the command line include this in any build.
// A build without the backend (no nvcc, or DRIVEBY_CUDA=OFF) has the same
// interface, reporting "this build has no CUDA backend". docs/gpu.md
// describes the design.
//
// A CrossingBatch runs FastCrossingBatch's set-up and records with the
// shared per-lane step (kernels/vtbi/lane_step.hpp) on the device, one
// thread per crossing: the records are those of run_portable, bit for bit
// (and so of the fused CPU kernels).
#include "kernels/vtbi/fast_solver.hpp"

#include <cstddef>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace driveby::vtbi {

/// Where a study's or a simulation's crossings are integrated.
enum class Device { cpu, cuda };
/// "cpu", "cuda".
std::string_view device_name(Device d);
std::optional<Device> parse_device(std::string_view name);

namespace cuda {

/// Crossings per batch on the GPU unless the caller says otherwise (a thread
/// each: enough to fill an H100's 132 SMs), and the most a caller may ask for.
inline constexpr std::size_t kDefaultLanes = 8192;
inline constexpr std::size_t kMaxLanes = 65536;

/// Whether this build has the backend and the runtime sees a device; if not,
/// why not in `why`.
bool available(std::string* why = nullptr);
/// Name of the device the backend uses ("NVIDIA H100 80GB HBM3"); empty when
/// none is available.
std::string device_name();
/// Device memory a batch of `lanes` crossings like those of `system` needs,
/// with irregularity grids of `profile_nodes` nodes each (an estimate from
/// the sizes the set-up derives; the constant data counted once).
std::size_t bytes_needed(const System& system, std::size_t lanes, std::size_t profile_nodes);
/// Whether such a batch fits the device's free memory; if not, why not.
bool fits(const System& system, std::size_t lanes, std::size_t profile_nodes, std::string* why);

class CrossingBatch {
 public:
  /// Keeps a reference to `batch` (which must outlive this); its constant
  /// data (factor, K and C, the inverse block) go to the device once, at the
  /// first run.
  explicit CrossingBatch(const FastCrossingBatch& batch);
  ~CrossingBatch();
  CrossingBatch(const CrossingBatch&) = delete;
  CrossingBatch& operator=(const CrossingBatch&) = delete;

  /// FastCrossingBatch::run's contract (no observer), the time loop on the
  /// device. Throws std::runtime_error when the backend is unavailable or the
  /// device fails (out of memory included). Thread-safe: batches of several
  /// threads take the device in turn.
  std::vector<CrossingResult> run(std::span<const System* const> lanes,
                                  std::span<const irregularity::Profile* const> profiles,
                                  const CrossingOptions& options) const;

  /// Seconds the last run() spent in its time loop on the device (uploads,
  /// kernels, copies back, records), without the lanes' host set-up.
  double loop_seconds() const;
  /// Where the last run()'s loop_seconds went, in seconds: copies to the
  /// device (the lanes' data; the constant data too at the first run), the
  /// kernels (each launch waited for), the copies back of the recorded
  /// entries, and the host's replay of them into the records. The rest of
  /// loop_seconds is the host's preparation and the device memory's release.
  struct LoopTimes {
    double uploads = 0.0, kernels = 0.0, copies_back = 0.0, records = 0.0;
  };
  LoopTimes loop_times() const;

  struct Resident;  // the constant data on the device (crossing_batch.cpp)

 private:
  const FastCrossingBatch& batch_;
  std::unique_ptr<Resident> resident_;
};

}  // namespace cuda
}  // namespace driveby::vtbi
