// The Monte Carlo engine's structure cache: every (damage, EI) key is
// factorised once, however many threads ask for it at the same time.
#include "montecarlo/engine.hpp"

#include <gtest/gtest.h>

#include <set>
#include <utility>

namespace mc = driveby::montecarlo;

namespace {

/// One car on the bare bridge, flat track (cheap crossings), healthy and one
/// damage case, the baseline reference at several speeds: the baselines of
/// all speeds share one structure and are requested together at the start.
mc::Study small_study() {
  mc::Study st;
  st.seed = 11;
  st.samples = 2;
  st.model.vehicle.model = driveby::vtbi::VehicleModel::car10;
  st.model.vehicle.cars = 1;
  st.model.track.model = driveby::vtbi::TrackModel::none;
  st.speeds_kmh = {140, 150, 160, 170, 180, 190};
  st.track_classes = {mc::TrackClass::none};
  st.damage = {{"healthy", {}, {}, {}}, {"d25", {{22.5, 1.2, 0.25}}, {}, {}}};
  st.features.noise = 0.0;
  return st;
}

/// The keys the engine groups crossings by, from the draws themselves.
std::size_t distinct_structures(const mc::Study& st) {
  std::set<std::pair<int, double>> keys;
  auto add = [&](const mc::CrossingDraw& d) { keys.insert({d.damage, d.ei_factor}); };
  if (st.reference == mc::ReferenceMode::baseline)
    for (std::size_t v = 0; v < st.speeds_kmh.size(); ++v)
      for (std::size_t t = 0; t < st.track_classes.size(); ++t) add(mc::baseline_reference(st, v, t));
  for (std::uint64_t g = 0; g < mc::total_samples(st); ++g) {
    const mc::SampleDraw d = mc::draw_sample(st, g / st.samples, g % st.samples);
    add(d.test);
    if (!d.baseline) add(d.reference);
  }
  return keys.size();
}

}  // namespace

TEST(MontecarloEngine, EachStructureIsFactorisedOnceWhateverTheThreads) {
  for (mc::ReferenceMode mode : {mc::ReferenceMode::baseline, mc::ReferenceMode::fresh}) {
    mc::Study st = small_study();
    st.reference = mode;
    const std::size_t keys = distinct_structures(st);
    ASSERT_GE(keys, 2u);
    // One lane per batch on two threads: many batches of one key start
    // together, the case where both threads could miss the cache.
    for (int repeat = 0; repeat < 2; ++repeat) {
      mc::EngineOptions opt;
      opt.threads = 2;
      opt.lanes = 1;
      std::uint64_t committed = 0, failed = 0;
      const mc::EngineSummary sum = mc::run_study(st, opt, [&](std::span<const mc::SampleResult> rs) {
        for (const auto& r : rs) failed += r.ok ? 0 : 1;
        committed += rs.size();
      });
      EXPECT_EQ(committed, mc::total_samples(st));
      EXPECT_EQ(failed, 0u);
      EXPECT_EQ(sum.structures_factorised, keys) << "reference mode " << static_cast<int>(mode) << ", run " << repeat;
    }
  }
}
