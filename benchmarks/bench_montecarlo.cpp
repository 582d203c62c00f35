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
//
// BM_StudyChannels: the same study recording several cars' channels from
// each crossing, and reading three of them (docs/performance.md, "Several
// channels").
//
// BM_CudaStudy: BM_StudyCrossings with the crossings on the GPU
// (EngineOptions::device = cuda; the noise, MFCC and DI on every core), at
// 1k, 4k and 16k lanes: one full batch each. BM_CudaSolver:
// vtbi::cuda::CrossingBatch::run alone (no features) on that many lanes of
// the paper crossing: crossings/s with the lanes' host set-up (serial within
// a batch) and without it (the device loop). Both report an error and no
// numbers without a GPU (docs/gpu.md); BM_CudaSolver also splits the device
// loop into its copies, kernels and records (CrossingBatch::loop_times).
// BM_CpuStudy: BM_CudaStudy's baseline, BM_StudyCrossings at 16 lanes on
// every core of the machine (registered where it has more than 2).
#include "kernels/cuda/crossing_batch.hpp"
#include "kernels/vtbi/fast_solver.hpp"
#include "montecarlo/engine.hpp"

#include <benchmark/benchmark.h>

#include <chrono>
#include <string>
#include <thread>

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

/// Runs `st` once per iteration (results discarded) and reports the
/// crossings and crossings per wall second of the engine's own clock.
void run_counting_crossings(benchmark::State& state, const mc::Study& st, std::size_t lanes, int threads) {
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
}

void BM_StudyCrossings(benchmark::State& state) {
  const auto lanes = static_cast<std::size_t>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  // Two chunks' worth per thread: 4 x lanes x threads crossings.
  const mc::Study st = paper_study(2 * lanes * static_cast<std::uint64_t>(threads));
  run_counting_crossings(state, st, lanes, threads);
  state.counters["simd_width"] = static_cast<double>(driveby::vtbi::FastCrossingBatch::simd_width());
}

int all_cores() { return static_cast<int>(std::max(1u, std::thread::hardware_concurrency())); }

/// BM_StudyCrossings's study reading several channels of each crossing:
/// channels 0 = the default (car 1's body), 1 = cars 2 and 3 recorded as
/// well but not read (the recording's cost alone), 2 = three variants from
/// the one record (car 1's body, car 3's body, car 1's front bogie: the
/// recording and two more MFCC per crossing).
void BM_StudyChannels(benchmark::State& state) {
  const auto lanes = static_cast<std::size_t>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const int channels = static_cast<int>(state.range(2));
  mc::Study st = paper_study(2 * lanes * static_cast<std::uint64_t>(threads));
  if (channels == 1) st.model.vehicle.recorded_cars = {2, 3};
  if (channels == 2) {
    mc::FeatureVariant lead, trail, bogie;
    lead.name = "car1";
    trail.name = "car3";
    trail.options.car = 3;
    bogie.name = "bogie1";
    bogie.options.channel = "front_bogie_acc";
    st.variants = {lead, trail, bogie};
  }
  run_counting_crossings(state, st, lanes, threads);
}

bool gpu_or_skip(benchmark::State& state) {
  std::string why;
  if (driveby::vtbi::cuda::available(&why)) return true;
  state.SkipWithError(why.c_str());
  return false;
}

void BM_CudaStudy(benchmark::State& state) {
  if (!gpu_or_skip(state)) return;
  const auto lanes = static_cast<std::size_t>(state.range(0));
  const mc::Study st = paper_study(lanes / 2);  // a reference and a test crossing per sample: one full batch
  mc::EngineOptions o;
  o.threads = all_cores();
  o.lanes = lanes;
  o.device = driveby::vtbi::Device::cuda;
  std::uint64_t crossings = 0, failures = 0;
  double wall = 0.0;
  for (auto _ : state) {
    const auto s = mc::run_study(st, o, [](std::span<const mc::SampleResult> r) { benchmark::DoNotOptimize(r.data()); });
    crossings += s.crossings;
    failures += s.failures;
    wall += s.wall_seconds;
  }
  state.counters["crossings"] = static_cast<double>(crossings);
  state.counters["failures"] = static_cast<double>(failures);
  state.counters["crossings_per_s"] = static_cast<double>(crossings) / wall;
  state.counters["threads"] = o.threads;
}

void BM_CudaSolver(benchmark::State& state) {
  namespace vtbi = driveby::vtbi;
  namespace irr = driveby::irregularity;
  if (!gpu_or_skip(state)) return;
  const auto lanes = static_cast<std::size_t>(state.range(0));
  vtbi::ModelParams m;
  m.vehicle.speed = 144 / 3.6;
  const vtbi::System system(m);
  const irr::Profile profile = irr::Profile::from_psd(
      irr::GermanPsd::low_disturbance(), driveby::random::Stream({1, driveby::random::Purpose::irregularity_phase, 0, 0, 0}),
      0.0, system.front_position(system.crossing_end_time()) + 5.0);
  const vtbi::CrossingOptions options;
  const vtbi::FastCrossingBatch batch(system, options.newmark);
  const vtbi::cuda::CrossingBatch gpu(batch);
  const std::vector<const vtbi::System*> s(lanes, &system);
  const std::vector<const irr::Profile*> p(lanes, &profile);
  double wall = 0.0, loop = 0.0;
  vtbi::cuda::CrossingBatch::LoopTimes parts;
  long steps = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto r = gpu.run(s, p, options);
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    loop += gpu.loop_seconds();
    const auto t = gpu.loop_times();
    parts.uploads += t.uploads, parts.kernels += t.kernels, parts.copies_back += t.copies_back;
    parts.records += t.records;
    steps = r.front().steps;
    if (!r.front().status.ok) state.SkipWithError(r.front().status.message.c_str());
  }
  const double n = static_cast<double>(lanes * state.iterations());
  state.counters["crossings_per_s"] = n / wall;                 // set-up included
  state.counters["loop_crossings_per_s"] = n / loop;            // the device loop alone
  state.counters["lane_steps_per_s"] = n * static_cast<double>(steps) / loop;
  const double runs = static_cast<double>(state.iterations());
  state.counters["setup_s"] = (wall - loop) / runs;
  state.counters["upload_s"] = parts.uploads / runs;
  state.counters["kernel_s"] = parts.kernels / runs;
  state.counters["copy_s"] = parts.copies_back / runs;
  state.counters["records_s"] = parts.records / runs;
}

}  // namespace

BENCHMARK(BM_CudaStudy)->Arg(1024)->Arg(4096)->Arg(16384)->ArgNames({"lanes"})->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(BM_CudaSolver)->Arg(1024)->Arg(4096)->Arg(16384)->ArgNames({"lanes"})->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

BENCHMARK(BM_StudyCrossings)
    ->ArgsProduct({{1, 2, 4, 8, 16}, {1, 2}})
    ->ArgNames({"lanes", "threads"})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

BENCHMARK(BM_StudyChannels)
    ->ArgsProduct({{16}, {2}, {0, 1, 2}})
    ->ArgNames({"lanes", "threads", "channels"})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

BENCHMARK(BM_StudyDamage)
    ->ArgsProduct({{16}, {1, 2}, {0, 1}})
    ->ArgNames({"lanes", "threads", "random"})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

// Past the 2 threads above only, so that no case runs twice.
[[maybe_unused]] const bool cpu_study_registered =
    all_cores() > 2 && benchmark::RegisterBenchmark("BM_CpuStudy", BM_StudyCrossings)
                           ->Args({16, all_cores()})
                           ->ArgNames({"lanes", "threads"})
                           ->Iterations(1)
                           ->Unit(benchmark::kSecond)
                           ->UseRealTime();

BENCHMARK_MAIN();
