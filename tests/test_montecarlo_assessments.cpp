// The engine's assessments of several crossings against an independent
// computation: each crossing of a sample simulated alone (draw_crossing, one
// lane), its features computed through the feature pipeline, averaged here
// in crossing order, and Eq. 9 applied; for the MFCC mean and the energy
// mean, with a fresh multi-crossing reference and two variants.
#include "montecarlo/engine.hpp"

#include "kernels/signal/feature_pipeline.hpp"
#include "kernels/vtbi/crossing.hpp"
#include "kernels/vtbi/crossing_framing.hpp"
#include "kernels/vtbi/fast_solver.hpp"
#include "kernels/vtbi/system.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace mc = driveby::montecarlo;
namespace sig = driveby::signal;
namespace vtbi = driveby::vtbi;

namespace {

mc::Study small_study(mc::AverageKind average) {
  mc::Study st;
  st.seed = 5;
  st.samples = 2;
  st.reference = mc::ReferenceMode::fresh;
  st.share_profile = false;
  st.model.vehicle.model = vtbi::VehicleModel::car10;
  st.model.vehicle.cars = 1;
  st.model.track.model = vtbi::TrackModel::none;
  st.model.bridge.span = 15.0;
  st.speeds_kmh = {144.0};
  st.track_classes = {mc::TrackClass::none};
  st.damage = {{"d25", {{7.5, 1.2, 0.25}}, {}, {}}};
  st.speed_jitter_kmh = {mc::DistributionKind::normal, 0.0, 1.0, 0.0};
  st.features.frames = 4;
  mc::FeatureVariant a, b;
  a.name = "paper";
  a.options = st.features;
  b.name = "low";
  b.options = st.features;
  b.options.mfcc.n_points = 20;
  b.options.mfcc.f_max = 15.0;
  st.variants = {a, b};
  st.assessment.crossings = {1, 3};
  st.assessment.reference_crossings = 2;
  st.assessment.average = average;
  return st;
}

/// One crossing alone: its features of variant v (MFCC, or mel energies).
Eigen::MatrixXd features_alone(const mc::Study& st, const mc::CrossingDraw& d, std::size_t v, bool energies,
                               std::size_t* window) {
  const vtbi::System sys(mc::crossing_model(st, d));
  const auto profile = mc::crossing_profile(st, d, mc::profile_end(st));
  const vtbi::FastCrossingBatch batch(sys, st.newmark);
  vtbi::CrossingOptions o;
  o.newmark = st.newmark;
  const vtbi::System* lanes[] = {&sys};
  const driveby::irregularity::Profile* profiles[] = {&profile};
  const auto res = batch.run(lanes, profiles, o, false);
  EXPECT_TRUE(res[0].status.ok);
  const sig::FeatureOptions& f = st.variants[v].options;
  const sig::FeaturePipeline p(1.0 / st.newmark.dt, f);
  const std::vector<double> a = res[0].record.column(f.channel);
  const auto bf = vtbi::crossing_framing(sys, p.fs(), a.size(), f.bridge_framing());
  *window = bf.framing.window;
  sig::FeatureWorkspace ws;
  Eigen::MatrixXd out;
  if (energies) p.compute_energies(a, bf.framing, d.noise, ws, out);
  else p.compute(a, bf.framing, d.noise, ws, out);
  return out;
}

/// Coefficients of the mean over crossings [0, n) of a role.
Eigen::MatrixXd mean_alone(const mc::Study& st, mc::Role role, std::uint64_t n, std::size_t v) {
  const bool energies = st.assessment.average == mc::AverageKind::energy;
  Eigen::MatrixXd sum;
  std::size_t window = 0;
  for (std::uint32_t k = 0; k < n; ++k) {
    std::size_t w = 0;
    const Eigen::MatrixXd x = features_alone(st, mc::draw_crossing(st, 0, 1, role, k), v, energies, &w);
    if (k == 0) {
      sum = x;
      window = w;
    } else {
      sum += x;
    }
  }
  const Eigen::MatrixXd mean = sum / static_cast<double>(n);
  if (!energies) return mean;
  const sig::FeaturePipeline p(1.0 / st.newmark.dt, st.variants[v].options);
  sig::FeatureWorkspace ws;
  Eigen::MatrixXd c;
  p.cepstrum(window, mean, ws, c);
  return c;
}

void expect_engine_equals_alone(mc::AverageKind average) {
  const mc::Study st = small_study(average);
  mc::check_study(st);
  std::vector<mc::SampleResult> got;
  mc::EngineOptions o;
  o.threads = 2;
  o.lanes = 2;
  mc::run_study(st, o, [&](std::span<const mc::SampleResult> rs) { got.insert(got.end(), rs.begin(), rs.end()); });
  ASSERT_EQ(got.size(), 2u);
  const mc::SampleResult& r = got[1];  // sample 1
  ASSERT_TRUE(r.ok) << r.message;
  ASSERT_EQ(r.assessments.size(), 4u);
  for (const auto& a : r.assessments) {
    const Eigen::MatrixXd ref = mean_alone(st, mc::Role::reference, 2, a.variant);
    const Eigen::MatrixXd test = mean_alone(st, mc::Role::test, a.crossings, a.variant);
    const Eigen::VectorXd di = sig::FeaturePipeline::damage_index(ref, test);
    ASSERT_EQ(a.di.size(), static_cast<std::size_t>(di.size()));
    for (Eigen::Index j = 0; j < di.size(); ++j)
      EXPECT_EQ(a.di[static_cast<std::size_t>(j)], di[j]) << "variant " << a.variant << ", n " << a.crossings << ", frame " << j;
  }
}

}  // namespace

TEST(MontecarloAssessments, MfccMeanEqualsTheMeanOfEachCrossingsMfcc) {
  expect_engine_equals_alone(mc::AverageKind::mfcc);
}

TEST(MontecarloAssessments, EnergyMeanEqualsTheCepstrumOfTheMeanEnergies) {
  expect_engine_equals_alone(mc::AverageKind::energy);
}

// One record, two stages: the cepstrum of a record's energies is its MFCC
// bit for bit (an energy mean of one crossing is the paper's DI).
TEST(MontecarloAssessments, CepstrumOfEnergiesIsTheMfcc) {
  const mc::Study st = small_study(mc::AverageKind::energy);
  std::size_t w = 0;
  const mc::CrossingDraw d = mc::draw_crossing(st, 0, 0, mc::Role::test, 0);
  const Eigen::MatrixXd e = features_alone(st, d, 0, true, &w);
  const Eigen::MatrixXd m = features_alone(st, d, 0, false, &w);
  const sig::FeaturePipeline p(1.0 / st.newmark.dt, st.variants[0].options);
  sig::FeatureWorkspace ws;
  Eigen::MatrixXd c;
  p.cepstrum(w, e, ws, c);
  ASSERT_EQ(c.rows(), m.rows());
  for (Eigen::Index j = 0; j < c.rows(); ++j)
    for (Eigen::Index k = 0; k < c.cols(); ++k) EXPECT_EQ(c(j, k), m(j, k));
}

// Crossing k of a role is the k-th stream of its purpose; crossing 0 is the
// single crossing of the paper's pairing.
TEST(MontecarloAssessments, CrossingCounterSelectsTheStream) {
  mc::Study st = small_study(mc::AverageKind::mfcc);
  const mc::SampleDraw s = mc::draw_sample(st, 0, 1);
  const mc::CrossingDraw t0 = mc::draw_crossing(st, 0, 1, mc::Role::test, 0);
  const mc::CrossingDraw t1 = mc::draw_crossing(st, 0, 1, mc::Role::test, 1);
  EXPECT_EQ(t0.speed_kmh, s.test.speed_kmh);
  EXPECT_EQ(t0.noise.crossing, 0u);
  EXPECT_EQ(t1.noise.crossing, 1u);
  EXPECT_EQ(t1.noise.substream, 1u);
  EXPECT_NE(t1.speed_kmh, t0.speed_kmh);
  EXPECT_EQ(t1.paired_noise.crossing, 1u);  // reference crossing 1 mod 2
  EXPECT_EQ(t1.paired_noise.substream, 0u);
  const mc::CrossingDraw t2 = mc::draw_crossing(st, 0, 1, mc::Role::test, 2);
  EXPECT_EQ(t2.paired_noise.crossing, 0u);
  st.share_profile = true;
  EXPECT_EQ(mc::draw_crossing(st, 0, 1, mc::Role::test, 2).profile.crossing, 0u);
  EXPECT_EQ(mc::draw_crossing(st, 0, 1, mc::Role::reference, 1).profile.crossing, 0u);
  // The counter word: crossing 0 is the stream without one.
  driveby::random::StreamId a{9, driveby::random::Purpose::measurement_noise, 2, 3, 1};
  driveby::random::StreamId b = a;
  b.crossing = 1;
  EXPECT_NE(driveby::random::Stream(a).normal(0), driveby::random::Stream(b).normal(0));
  EXPECT_EQ(driveby::random::Stream(a).block(0).v[0],
            (r123::Philox4x64{}({{2, 3, std::uint64_t{1} << 32, 0}}, {{9, 2}})).v[0]);
}

TEST(MontecarloAssessments, CrossingWindowsAreTheKernelsFramingAtEverySpeed) {
  // crossings.csv's windows come from the nominal system's geometry; the
  // engine frames each crossing on its own system (vtbi::crossing_framing).
  // Three cars (each variant follows another car), a fixed window, speeds
  // drawn over +-30 km/h: the same number of samples per frame every time.
  mc::Study st = small_study(mc::AverageKind::mfcc);
  st.model.vehicle.cars = 3;
  st.variants[0].options.car = 0;
  st.variants[1].options.car = 3;
  mc::FeatureVariant c = st.variants[0];
  c.name = "fixed";
  c.options.car = 2;
  c.options.fixed_window = 40;
  st.variants.push_back(c);
  const mc::CrossingWindows windows(st);
  vtbi::CrossingOptions o;
  o.newmark = st.newmark;
  std::size_t distinct = 0, last = 0;
  for (int i = 0; i < 60; ++i) {
    mc::CrossingDraw d;
    d.speed_kmh = 114.0 + 60.0 * ((i * 0.6180339887498949) - std::floor(i * 0.6180339887498949));
    d.payload = 0.9 + 0.01 * i;
    const vtbi::System sys(mc::crossing_model(st, d));
    const auto samples = static_cast<std::size_t>(vtbi::crossing_steps(sys, o) + 1);
    const std::vector<std::uint64_t> got = windows.at(d.speed_kmh);
    ASSERT_EQ(got.size(), 3u);
    for (std::size_t v = 0; v < 3; ++v) {
      const auto& f = st.variants[v].options;
      EXPECT_EQ(got[v], vtbi::crossing_framing(sys, 1.0 / st.newmark.dt, samples, f.bridge_framing(), f.car).framing.window)
          << "variant " << v << " at " << d.speed_kmh << " km/h";
    }
    EXPECT_EQ(got[2], 40u);
    distinct += got[0] != last;
    last = got[0];
  }
  EXPECT_GT(distinct, 20u);  // the paper's window steps with the speed
}
