// The samples writers alone (montecarlo/results.hpp SamplesWriter): write
// time and file size of samples.csv against samples.h5 for N samples of the
// CLI tests' tiny study (one speed, track low, healthy and 25 % cases, 22
// frames, baseline reference), without simulating them: the draws are the
// study's own (draw_sample), the DI per frame synthetic (uniform in
// [0, 0.5), full 53-bit doubles, as real DIs are). Committed 32 samples at a
// time, as the engine's chunks of 2 x 16 lanes. docs/performance.md.
//
//   bench_results_io --benchmark_filter='BM_Write/(csv|hdf5)/(10000|100000)'
#include "montecarlo/results.hpp"

#include <benchmark/benchmark.h>

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace fs = std::filesystem;
namespace mc = driveby::montecarlo;

namespace {

mc::Study tiny_study(std::uint64_t samples_per_scenario) {
  mc::Study st;
  st.seed = 7;
  st.samples = samples_per_scenario;
  st.speeds_kmh = {144.0};
  st.track_classes = {mc::TrackClass::low};
  st.damage = {{"healthy", {}, {}, {}}, {"d25", {{22.5, 1.0, 0.25}}, {}, {}}};
  st.speed_jitter_kmh = {mc::DistributionKind::normal, 0.0, 1.0, 0.0};
  st.payload = {mc::DistributionKind::uniform, 0.95, 1.05, 0.0};
  return st;
}

std::vector<mc::SampleResult> results(const mc::Study& st) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> di(0.0, 0.5);
  const std::size_t F = st.features.frames;
  std::vector<mc::SampleResult> out;
  for (std::uint64_t g = 0; g < mc::total_samples(st); ++g) {
    mc::SampleResult r;
    r.index = g;
    r.draw = mc::draw_sample(st, g / st.samples, g % st.samples);
    for (std::size_t j = 0; j < F; ++j) {
      r.position.push_back(45.0 * static_cast<double>(j) / static_cast<double>(F - 1));
      r.di.push_back(di(rng));
    }
    out.push_back(std::move(r));
  }
  return out;
}

void BM_Write(benchmark::State& state, mc::SamplesFormat format) {
  const auto n = static_cast<std::uint64_t>(state.range(0));
  const mc::Study st = tiny_study(n / 2);
  const std::vector<mc::SampleResult> rs = results(st);
  const fs::path dir = fs::temp_directory_path() / ("driveby_bench_io_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / mc::samples_file_name(format);
  mc::SamplesOutput o;
  o.format = format;
  o.study_hash = "bench";
  o.version = "bench";
  std::uintmax_t bytes = 0;
  for (auto _ : state) {
    fs::remove(file);
    const auto t0 = std::chrono::steady_clock::now();
    auto w = mc::open_samples_writer(file, st, o, {});
    for (std::size_t i = 0; i < rs.size(); i += 32)
      w->append(std::span<const mc::SampleResult>(rs.data() + i, std::min<std::size_t>(32, rs.size() - i)));
    w->close();
    state.SetIterationTime(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    bytes = fs::file_size(file);
  }
  state.counters["file_MB"] = static_cast<double>(bytes) / 1e6;
  state.counters["rows"] = static_cast<double>(n * st.features.frames);
  fs::remove_all(dir);
}

BENCHMARK_CAPTURE(BM_Write, csv, mc::SamplesFormat::csv)
    ->Arg(10000)
    ->Arg(100000)
    ->UseManualTime()
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Write, hdf5, mc::SamplesFormat::hdf5)
    ->Arg(10000)
    ->Arg(100000)
    ->UseManualTime()
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
