#pragma once
// The crossing the fast-solver tests run: the paper bridge with two damage
// regions (15 % at 11.25 m, 25 % at 22.5 m, 1.2 m each), three cars, on a
// high-disturbance track profile drawn from stream `sample`.
#include "kernels/irregularity/profile.hpp"
#include "kernels/vtbi/system.hpp"

#include <cstdint>

namespace driveby::test {

inline vtbi::ModelParams paper_two_damages(double kmh) {
  vtbi::ModelParams p;
  p.vehicle.speed = kmh / 3.6;
  p.bridge.damage.push_back({11.25, 1.2, 0.15});
  p.bridge.damage.push_back({22.5, 1.2, 0.25});
  return p;
}

inline irregularity::Profile high_profile(const vtbi::System& s, std::uint64_t sample) {
  return irregularity::Profile::from_psd(irregularity::GermanPsd::high_disturbance(),
                                         random::Stream({5, random::Purpose::irregularity_phase, 0, sample, 0}), 0.0,
                                         s.front_position(s.crossing_end_time()) + 5.0);
}

}  // namespace driveby::test
