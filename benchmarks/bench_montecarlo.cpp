// End-to-end Monte Carlo throughput: crossings per second of the paper
// configuration (three ICE3 cars, ballasted track, 45 m bridge, 144 km/h,
// dt = 0.0005 s, low-disturbance track, 5 % noise, MFCC + DI) through
// montecarlo::run_study, versus lanes per batch (1, 2, 4, 8) and TBB
// threads (1, 2). Full crossings (no shortened duration): every healthy
// sample is a fresh reference + test pair in one structure group, so every
// batch is full; the count includes the features. Results are discarded.
//
// BM_StudyDamage: the same study with one damage case, fixed (15 % over
// 1.2 m at mid-span: every test crossing on one damaged structure) or
// random (severity U(0.05, 0.30) over 1.2 m at a uniform position on the
// central 80 % of the span, drawn per sample: every sample's test crossings
// on a damage of their own), at equal lanes and threads. The ratio of the
// two crossings_per_s is what the fast solver's damage update must keep
// high: the random case runs every sample's damage as a low-rank update of
// the one healthy factorisation (two more columns per damaged element in
// each lane's capacitance), the fixed case on a factorisation of its own.
#include "kernels/vtbi/fast_solver.hpp"
#include "montecarlo/engine.hpp"

#include <benchmark/benchmark.h>

namespace mc = driveby::montecarlo;

namespace {

mc::Study paper_study(std::uint64_t samples) {
  mc::Study st;
  st.seed = 1;
  st.samples = samples;
  st.reference = mc::ReferenceMode::fresh;
  st.share_profile = false;
  st.speeds_kmh = {144.0};
  st.track_classes = {mc::TrackClass::low};
  st.damage = {{"healthy", {}, {}, {}}};
  st.speed_jitter_kmh = {mc::DistributionKind::normal, 0.0, 1.0, 0.0};
  return st;
}

void BM_StudyDamage(benchmark::State& state) {
  const auto lanes = static_cast<std::size_t>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const bool random = state.range(2) != 0;
  mc::Study st = paper_study(2 * lanes * static_cast<std::uint64_t>(threads));
  mc::DamageCase dc;
  dc.name = "damaged";
  if (random)
    dc.random_regions.push_back({{mc::DistributionKind::uniform, 4.5, 40.5, 0.0},
                                 mc::Distribution::fixed_at(1.2),
                                 {mc::DistributionKind::uniform, 0.05, 0.30, 0.0}});
  else
    dc.regions.push_back({22.5, 1.2, 0.15});
  st.damage = {dc};
  mc::EngineOptions o;
  o.threads = threads;
  o.lanes = lanes;
  std::uint64_t crossings = 0;
  double wall = 0.0;
  std::size_t factorised = 0;
  for (auto _ : state) {
    const auto s = mc::run_study(st, o, [](std::span<const mc::SampleResult> r) { benchmark::DoNotOptimize(r.data()); });
    crossings += s.crossings;
    wall += s.wall_seconds;
    factorised += s.structures_factorised;
  }
  state.counters["crossings"] = static_cast<double>(crossings);
  state.counters["crossings_per_s"] = static_cast<double>(crossings) / wall;
  state.counters["factorised"] = static_cast<double>(factorised);
}

void BM_StudyCrossings(benchmark::State& state) {
  const auto lanes = static_cast<std::size_t>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  // Two chunks' worth per thread: 4 x lanes x threads crossings.
  const mc::Study st = paper_study(2 * lanes * static_cast<std::uint64_t>(threads));
  mc::EngineOptions o;
  o.threads = threads;
  o.lanes = lanes;
  std::uint64_t crossings = 0;
  double wall = 0.0;
  for (auto _ : state) {
    const auto s = mc::run_study(st, o, [](std::span<const mc::SampleResult> r) { benchmark::DoNotOptimize(r.data()); });
    crossings += s.crossings;
    wall += s.wall_seconds;
  }
  state.counters["crossings"] = static_cast<double>(crossings);
  state.counters["crossings_per_s"] = static_cast<double>(crossings) / wall;
  state.counters["simd_width"] = static_cast<double>(driveby::vtbi::FastCrossingBatch::simd_width());
}

}  // namespace

BENCHMARK(BM_StudyCrossings)
    ->ArgsProduct({{1, 2, 4, 8, 16}, {1, 2}})
    ->ArgNames({"lanes", "threads"})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

BENCHMARK(BM_StudyDamage)
    ->ArgsProduct({{16}, {1, 2}, {0, 1}})
    ->ArgNames({"lanes", "threads", "random"})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

BENCHMARK_MAIN();
