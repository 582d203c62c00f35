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

namespace {

// The joint detector on the paper bank's whole vector: F = 22 frames x K = 47
// coefficients (drop_zero_coefficient) = 1034 features, N training crossings
// (256 or 4096), Ledoit-Wolf on standardised features, order 1.
void BM_LearnJoint(benchmark::State& state) {
  const Eigen::MatrixXd x = draws(state.range(1), state.range(0), 1);
  const Eigen::MatrixXd z = draws(state.range(1), 2, 2);
  nv::JointOptions o;
  o.residual.shrinkage = nv::Shrinkage::diagonal;
  for (auto _ : state) benchmark::DoNotOptimize(nv::learn_joint(x, z, o));
}

// Scoring 10^4 assessments of n = 16 crossings each (one call per assessment,
// as the engine does): the figure issue 27 asks to compare with the crossings'
// cost (10^4 x 16 crossings at ~1 thread-second each).
void BM_ScoreJoint10k(benchmark::State& state) {
  const Eigen::Index p = state.range(0);
  const Eigen::MatrixXd x = draws(256, p, 1);
  const Eigen::MatrixXd z = draws(256, 2, 2);
  nv::JointOptions o;
  o.residual.shrinkage = nv::Shrinkage::diagonal;
  const nv::JointModel model = nv::learn_joint(x, z, o);
  const Eigen::VectorXd v = draws(1, p, 3).row(0).transpose();
  const Eigen::MatrixXd zt = draws(16, 2, 4);
  for (auto _ : state)
    for (int a = 0; a < 10000; ++a) benchmark::DoNotOptimize(nv::score(model, v, zt));
}

}  // namespace

BENCHMARK(BM_LearnJoint)->Name("learn_joint")->ArgsProduct({{1034}, {256, 4096}})->ArgNames({"p", "N"})
    ->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_ScoreJoint10k)->Name("score_joint_10k_assessments")->Arg(1034)->ArgName("p")
    ->Unit(benchmark::kMillisecond)->Iterations(1);
