// The novelty detectors' cost (stats/novelty): learning from m training
// vectors of K coefficients and scoring one vector, for the K of the
// examples' banks (18: 20 points to 15 Hz; 48: the paper's 50 points) and
// m = 16 (n = 16 of 256 training crossings) or 256 (n = 1). A study scores
// frames x kinds x variants x n vectors per sample and learns them once per
// (speed, track class); compare with a crossing's cost (bench_montecarlo).
#include "kernels/random/streams.hpp"
#include "stats/novelty.hpp"

#include <benchmark/benchmark.h>

namespace nv = driveby::stats::novelty;
namespace rnd = driveby::random;

namespace {

Eigen::MatrixXd draws(Eigen::Index m, Eigen::Index k, std::uint64_t seed) {
  const rnd::Stream s(rnd::StreamId{seed, rnd::Purpose::bootstrap, 9, 0, 0});
  Eigen::MatrixXd x(m, k);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index j = 0; j < k; ++j) x(i, j) = s.normal(static_cast<std::uint64_t>(i * k + j));
  return x;
}

template <int Kind>
void BM_Learn(benchmark::State& state) {
  const Eigen::MatrixXd x = draws(state.range(1), state.range(0), 1);
  const Eigen::MatrixXd z = draws(state.range(1), 2, 2);
  for (auto _ : state) {
    if constexpr (Kind == 0) benchmark::DoNotOptimize(nv::learn_mahalanobis(x));
    if constexpr (Kind == 1) benchmark::DoNotOptimize(nv::learn_pca(x));
    if constexpr (Kind == 2) benchmark::DoNotOptimize(nv::learn_regressed(x, z));
  }
}

template <int Kind>
void BM_Score(benchmark::State& state) {
  const Eigen::MatrixXd x = draws(state.range(1), state.range(0), 1);
  const Eigen::MatrixXd z = draws(state.range(1), 2, 2);
  const Eigen::VectorXd v = draws(1, state.range(0), 3).row(0).transpose();
  const Eigen::VectorXd c = z.row(0).transpose();
  const auto maha = nv::learn_mahalanobis(x);
  const auto pca = nv::learn_pca(x);
  const auto reg = nv::learn_regressed(x, z);
  for (auto _ : state) {
    if constexpr (Kind == 0) benchmark::DoNotOptimize(nv::score(maha, v));
    if constexpr (Kind == 1) benchmark::DoNotOptimize(nv::score(pca, v));
    if constexpr (Kind == 2) benchmark::DoNotOptimize(nv::score(reg, v, c));
  }
}

}  // namespace

#define DRIVEBY_NOVELTY_ARGS ArgsProduct({{18, 48}, {16, 256}})->ArgNames({"K", "m"})
BENCHMARK(BM_Learn<0>)->Name("learn_mahalanobis")->DRIVEBY_NOVELTY_ARGS;
BENCHMARK(BM_Learn<1>)->Name("learn_pca")->DRIVEBY_NOVELTY_ARGS;
BENCHMARK(BM_Learn<2>)->Name("learn_regressed")->DRIVEBY_NOVELTY_ARGS;
BENCHMARK(BM_Score<0>)->Name("score_mahalanobis")->DRIVEBY_NOVELTY_ARGS;
BENCHMARK(BM_Score<1>)->Name("score_pca")->DRIVEBY_NOVELTY_ARGS;
BENCHMARK(BM_Score<2>)->Name("score_regressed")->DRIVEBY_NOVELTY_ARGS;

BENCHMARK_MAIN();
