#pragma once
// The paper's bridge-aligned framing of a crossing record
// (docs/signal-processing.md, "Framing"): frame j is centred on the instant the instrumented
// car body's centre passes x_j = j L / (F - 1) on the bridge. The one place
// that turns a System's geometry and speed into that framing.
#include "kernels/signal/framing.hpp"
#include "kernels/vtbi/system.hpp"

namespace driveby::vtbi {

/// Framing of a record of `samples` samples at `fs` (sample 0 at t = 0);
/// `options` usually comes from signal::FeatureOptions::bridge_framing();
/// `car` (1-based, 0 = the instrumented car) is the car whose body centre
/// the frames follow. Throws std::invalid_argument if a frame runs outside the record.
inline signal::BridgeFraming crossing_framing(const System& system, double fs, std::size_t samples,
                                              const signal::BridgeFramingOptions& options = {}, int car = 0) {
  return signal::bridge_aligned_framing(fs, system.body_centre_time(system.bridge_start(), car),
                                        system.body_centre_time(system.bridge_end(), car),
                                        system.bridge_end() - system.bridge_start(), samples, options);
}

}  // namespace driveby::vtbi
