// Crossing solvers: the hot loops one by one and whole paper crossings,
// reference and fast in one binary so that their ratio is measured in one run.
//
//   build/bin/bench_solver --benchmark_counters_tabular=true
//
// The solver benchmarks take the instruction set as their first argument
// (0 = sse2, 1 = avx2, 2 = avx512; skipped where the CPU lacks it), so that
// one run measures every kernel the build carries side by side.
//
// Counters: flops/s (the counted operations of the method, not hardware
// counters, which this VM does not expose), crossings/s (per core: one
// thread), per-lane time of one Newmark step.
#include "kernels/linalg/skyline_cholesky.hpp"
#include "kernels/simd/instruction_set.hpp"
#include "kernels/vtbi/fast_solver.hpp"
#include "kernels/vtbi/fast_solver_lanes.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <deque>
#include <functional>
#include <thread>

using namespace driveby;
using namespace driveby::vtbi;

namespace {

const System& paper_system() {
  static const System s = [] {
    ModelParams p;
    p.bridge.damage.push_back({22.5, 1.2, 0.25});
    return System(p);
  }();
  return s;
}

const irregularity::Profile& paper_profile(std::uint64_t sample) {
  static std::deque<irregularity::Profile> cache;  // deque: references stay valid as it grows
  while (cache.size() <= sample)
    cache.push_back(irregularity::Profile::from_psd(
        irregularity::GermanPsd::low_disturbance(),
        random::Stream({1, random::Purpose::irregularity_phase, 0, cache.size(), 0}), 0.0, 200.0));
  return cache[sample];
}

simd::InstructionSet isa_of(const benchmark::State& state) {
  return static_cast<simd::InstructionSet>(state.range(0));
}

/// Skips the benchmark (true) where the CPU lacks the instruction set.
bool skip_unsupported(benchmark::State& state) {
  if (simd::supported(isa_of(state))) return false;
  state.SkipWithError("instruction set not supported by this CPU");
  return true;
}

void isa_args(benchmark::internal::Benchmark* b, std::initializer_list<long> lanes) {
  for (long isa : {0, 1, 2})
    for (long l : lanes) b->Args({isa, l});
  b->ArgNames({"isa", "lanes"});
}

/// Peak double-precision rate of one core with the kernel's multiply-adds at
/// its widest pack (12 independent accumulators hide the latency). The fused
/// sets only: SSE2's unfused loop is folded by the compiler into nothing.
void BM_PeakFmaFlops(benchmark::State& state) {
  if (skip_unsupported(state)) return;
  const long reps = 1 << 20;
  double flops = 0;
  for (auto _ : state) {
    flops = vtbi::lanes::kernel(isa_of(state)).peak_flops(reps);
    benchmark::DoNotOptimize(flops);
  }
  state.counters["flops"] = benchmark::Counter(flops, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["width"] = double(vtbi::lanes::kernel(isa_of(state)).pack_width(64));
}
BENCHMARK(BM_PeakFmaFlops)->DenseRange(1, 2)->ArgName("isa");

/// Two triangular sweeps of the track-bridge factor for L lanes, from one
/// fixed right-hand side (solving in place again and again would take the
/// solution down to subnormal numbers and zeros, whose timing is not a
/// step's).
void BM_SkylineSolve(benchmark::State& state) {
  if (skip_unsupported(state)) return;
  const std::size_t lanes = static_cast<std::size_t>(state.range(1));
  const System& s = paper_system();
  const NewmarkCoefficients nm{NewmarkOptions{}};
  const int n = s.structure_size();
  const SparseMatrix A = (nm.cM * s.M0() + nm.cC * s.C0() + nm.cK * s.K0()).topLeftCorner(n, n);
  linalg::SkylineCholesky chol;
  chol.factorize(A);
  std::vector<double> b(static_cast<std::size_t>(n) * lanes), x(b.size());
  for (std::size_t k = 0; k < b.size(); ++k) b[k] = std::sin(0.37 * static_cast<double>(k)) * 1e3;
  for (auto _ : state) {
    vtbi::lanes::kernel(isa_of(state)).solve(chol.view(), x.data(), lanes, b.data());
    benchmark::DoNotOptimize(x.data());
  }
  const double flops = (4.0 * chol.stored_off_diagonal() + 3.0 * n) * lanes;
  state.counters["flops"] = benchmark::Counter(flops, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["envelope_max"] = chol.max_envelope();
}
BENCHMARK(BM_SkylineSolve)->Apply([](auto* b) { isa_args(b, {1, 8, 16}); });

/// The moving coupling: positions, shape functions, irregularity and the
/// factored terms of all twelve wheels at one instant.
void BM_CouplingEvaluation(benchmark::State& state) {
  const System& s = paper_system();
  const auto& profile = paper_profile(0);
  std::vector<WheelState> states;
  double t = 1.0;
  for (auto _ : state) {
    s.wheel_states(t, profile, states);
    for (std::size_t i = 0; i < states.size(); ++i) {
      auto terms = s.moving_terms(i, states[i]);
      benchmark::DoNotOptimize(terms);
    }
    t += 1e-6;
  }
}
BENCHMARK(BM_CouplingEvaluation);

/// One Newmark step of the fast solver for L lanes, with the whole train on
/// the track (all twelve wheels coupled, the heaviest update): the time
/// between the progress calls after steps 17 x 256 and 20 x 256 (t = 2.18 to
/// 2.56 s) of one run, / 768. flops: the kernel's counted work in those steps.
void BM_FastNewmarkStep(benchmark::State& state) {
  if (skip_unsupported(state)) return;
  const std::size_t lanes = static_cast<std::size_t>(state.range(1));
  const System& s = paper_system();
  const FastCrossingBatch batch(s, NewmarkOptions{});
  std::vector<const System*> systems(lanes, &s);
  std::vector<const irregularity::Profile*> profiles;
  for (std::size_t l = 0; l < lanes; ++l) profiles.push_back(&paper_profile(l));
  const double dt = NewmarkOptions{}.dt;
  const long first = 17 * 256, last = 20 * 256;  // progress comes every 256 steps
  double flops = 0;
  for (long k = first + 1; k <= last; ++k) flops += batch.flops_per_lane_step(s, static_cast<double>(k) * dt);
  double total = 0;
  for (auto _ : state) {
    std::chrono::steady_clock::time_point start, stop;
    CrossingOptions o;
    o.duration = static_cast<double>(last) * dt;
    o.instruction_set = isa_of(state);
    o.progress = [&](long step, long) {
      if (step == first) start = std::chrono::steady_clock::now();
      if (step == last) stop = std::chrono::steady_clock::now();
    };
    benchmark::DoNotOptimize(batch.run(systems, profiles, o));
    const double per_step = std::chrono::duration<double>(stop - start).count() / static_cast<double>(last - first);
    state.SetIterationTime(per_step);
    total += per_step;
  }
  state.counters["us_per_lane_step"] = 1e6 * total / double(state.iterations()) / double(lanes);
  state.counters["flops"] = benchmark::Counter(flops / static_cast<double>(last - first) * static_cast<double>(lanes),
                                               benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_FastNewmarkStep)->Apply([](auto* b) { isa_args(b, {1, 8, 16}); })->UseManualTime()->Iterations(3)->Unit(benchmark::kMicrosecond);

/// One whole paper crossing: 3 cars, ballasted track, 144 km/h, dt = 0.5 ms
/// (7722 steps), 25 % damage at mid-span, LD irregularity.
void BM_PaperCrossingReference(benchmark::State& state) {
  const System& s = paper_system();
  for (auto _ : state) benchmark::DoNotOptimize(simulate_reference(s, paper_profile(0), CrossingOptions{}));
  state.counters["crossings_per_s"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_PaperCrossingReference)->Iterations(1)->Unit(benchmark::kSecond);

void BM_PaperCrossingFast(benchmark::State& state) {
  if (skip_unsupported(state)) return;
  const std::size_t lanes = static_cast<std::size_t>(state.range(1));
  const System& s = paper_system();
  std::vector<const System*> systems(lanes, &s);
  std::vector<const irregularity::Profile*> profiles;
  for (std::size_t l = 0; l < lanes; ++l) profiles.push_back(&paper_profile(l));
  for (auto _ : state) {
    const FastCrossingBatch batch(s, NewmarkOptions{});  // factorisation counted
    CrossingOptions o;
    o.instruction_set = isa_of(state);
    benchmark::DoNotOptimize(batch.run(systems, profiles, o));
  }
  state.counters["crossings_per_s"] = benchmark::Counter(double(lanes), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_PaperCrossingFast)->Apply([](auto* b) { isa_args(b, {1, 8, 16}); })->Iterations(1)->Unit(benchmark::kSecond);

/// The lanes' set-up (each lane's static equilibrium: two sparse LUs, its
/// vehicle algebra) for a batch of 64 lanes and one time step, on the calling
/// thread (parallel:0) or spread over every core through
/// CrossingOptions::for_each_lane (parallel:1, std::thread here; the engine
/// passes a TBB loop): what a GPU batch of thousands of lanes waits for.
void BM_LaneSetUp(benchmark::State& state) {
  constexpr std::size_t lanes = 64;
  const System& s = paper_system();
  std::vector<const System*> systems(lanes, &s);
  std::vector<const irregularity::Profile*> profiles;
  for (std::size_t l = 0; l < lanes; ++l) profiles.push_back(&paper_profile(l));
  const FastCrossingBatch batch(s, NewmarkOptions{});
  CrossingOptions o;
  o.duration = NewmarkOptions{}.dt;
  if (state.range(0) != 0)
    o.for_each_lane = [](std::size_t n, const std::function<void(std::size_t)>& body) {
      const std::size_t threads = std::max(1u, std::thread::hardware_concurrency());
      std::atomic<std::size_t> next{0};
      std::vector<std::thread> pool;
      for (std::size_t t = 0; t < threads; ++t)
        pool.emplace_back([&] {
          for (std::size_t i = next++; i < n; i = next++) body(i);
        });
      for (auto& t : pool) t.join();
    };
  for (auto _ : state) benchmark::DoNotOptimize(batch.run(systems, profiles, o));
  state.counters["lanes_per_s"] = benchmark::Counter(double(lanes), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_LaneSetUp)->ArgName("parallel")->Arg(0)->Arg(1)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
