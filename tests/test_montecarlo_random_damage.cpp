// Damage drawn per sample (a random damage case): the draws are pure
// functions of (seed, scenario, sample, region), every sample's crossings
// run on its own damaged structure (the same numbers as a fixed case of
// that damage), and the results do not depend on threads, lanes or resume.
#include "montecarlo/engine.hpp"
#include "montecarlo/results.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <set>
#include <string>

namespace mc = driveby::montecarlo;

namespace {

mc::Distribution uniform(double lo, double hi, double quantum = 0.0) {
  return {mc::DistributionKind::uniform, lo, hi, quantum};
}

mc::DamageCase random_case() {
  mc::DamageCase dc;
  dc.name = "random";
  dc.random_regions.push_back({uniform(4.5, 40.5), mc::Distribution::fixed_at(1.2), uniform(0.05, 0.30)});
  return dc;
}

/// One car on the bare bridge, flat track, no noise: cheap crossings.
mc::Study small_study(std::uint64_t samples = 3) {
  mc::Study st;
  st.seed = 5;
  st.samples = samples;
  st.model.vehicle.model = driveby::vtbi::VehicleModel::car10;
  st.model.vehicle.cars = 1;
  st.model.track.model = driveby::vtbi::TrackModel::none;
  st.speeds_kmh = {160};
  st.track_classes = {mc::TrackClass::none};
  st.damage = {{"healthy", {}, {}, {}}, random_case()};
  st.features.noise = 0.01;
  return st;
}

std::string run_text(const mc::Study& st, int threads, std::size_t lanes, std::uint64_t first = 0,
                     mc::EngineSummary* summary = nullptr) {
  mc::EngineOptions o;
  o.threads = threads;
  o.lanes = lanes;
  o.first = first;
  std::string text;
  const mc::EngineSummary s = mc::run_study(st, o, [&](std::span<const mc::SampleResult> rs) {
    for (const auto& r : rs) {
      EXPECT_TRUE(r.ok) << r.message;
      mc::append_sample_rows(text, st, r);
    }
  });
  if (summary) *summary = s;
  return text;
}

}  // namespace

TEST(MontecarloRandomDamage, DrawsArePureFunctionsOfTheSampleAndStayInTheirSupport) {
  const mc::Study st = small_study(50);
  std::set<double> severities;
  for (std::uint64_t k = 0; k < st.samples; ++k) {
    const mc::SampleDraw d = mc::draw_sample(st, 1, k);
    EXPECT_EQ(d.test.damage_state.purpose, driveby::random::Purpose::damage_state);
    const auto regions = mc::crossing_damage(st, d.test);
    ASSERT_EQ(regions.size(), 1u);
    EXPECT_GE(regions[0].position, 4.5);
    EXPECT_LE(regions[0].position, 40.5);
    EXPECT_EQ(regions[0].length, 1.2);
    EXPECT_GE(regions[0].severity, 0.05);
    EXPECT_LE(regions[0].severity, 0.30);
    severities.insert(regions[0].severity);
    // Every test crossing of the sample has the sample's damage; references none.
    EXPECT_EQ(mc::crossing_damage(st, mc::draw_crossing(st, 1, k, mc::Role::test, 7)), regions);
    EXPECT_TRUE(mc::crossing_damage(st, d.reference).empty());
    EXPECT_EQ(mc::crossing_damage(st, mc::draw_sample(st, 1, k).test), regions);
    EXPECT_EQ(mc::crossing_model(st, d.test).bridge.damage, regions);
  }
  EXPECT_EQ(severities.size(), st.samples);  // a fresh draw per sample
  EXPECT_TRUE(mc::crossing_damage(st, mc::draw_sample(st, 0, 0).test).empty());
  // Another seed, other draws.
  mc::Study other = st;
  other.seed = 6;
  EXPECT_NE(mc::crossing_damage(other, mc::draw_sample(other, 1, 0).test),
            mc::crossing_damage(st, mc::draw_sample(st, 1, 0).test));
}

TEST(MontecarloRandomDamage, CountDrawsARandomNumberOfRegions) {
  mc::Study st = small_study(200);
  st.damage[1].count = uniform(-0.5, 3.49);
  EXPECT_FALSE(st.damage[1].IsValidFor(st.model.bridge));  // can draw -0.5 < 0
  st.damage[1].count = uniform(0.0, 3.49);
  EXPECT_TRUE(st.damage[1].IsValidFor(st.model.bridge));
  std::set<std::size_t> counts;
  for (std::uint64_t k = 0; k < st.samples; ++k) {
    const auto n = mc::crossing_damage(st, mc::draw_sample(st, 1, k).test).size();
    EXPECT_LE(n, 3u);
    counts.insert(n);
  }
  EXPECT_EQ(counts, (std::set<std::size_t>{0, 1, 2, 3}));
}

TEST(MontecarloRandomDamage, WholeSupportChecksNameTheKey) {
  const mc::Study st = small_study();
  const auto& b = st.model.bridge;  // 45 m, mesh 0.6 m
  auto problem = [&](mc::RandomDamageRegion r) {
    mc::DamageCase dc;
    dc.random_regions = {r};
    driveby::Problem p;
    return dc.IsValidFor(b, &p) ? std::string() : p.message();
  };
  const mc::RandomDamageRegion ok{uniform(4.5, 40.5), mc::Distribution::fixed_at(1.2), uniform(0.05, 0.3)};
  EXPECT_EQ(problem(ok), "");
  auto r = ok;
  r.position = uniform(0.0, 40.0);  // a region centred at 0 reaches -0.6 m
  EXPECT_EQ(problem(r).rfind("regions[1].position: ", 0), 0u) << problem(r);
  r = ok;
  r.position = {mc::DistributionKind::normal, 22.5, 3.0, 0.0};  // 22.5 + 8.6 x 3 > 45
  EXPECT_EQ(problem(r).rfind("regions[1].position: ", 0), 0u) << problem(r);
  r = ok;
  r.length = mc::Distribution::fixed_at(0.6);  // one element: some positions hold no centre
  EXPECT_EQ(problem(r).rfind("regions[1].length: ", 0), 0u) << problem(r);
  r = ok;
  r.position = mc::Distribution::fixed_at(22.5);
  r.length = mc::Distribution::fixed_at(0.6);  // a fixed position on an element centre holds it
  EXPECT_EQ(problem(r), "");
  r = ok;
  r.severity = uniform(0.5, 1.0);
  EXPECT_EQ(problem(r).rfind("regions[1].severity: ", 0), 0u) << problem(r);
  r = ok;
  r.severity = uniform(0.05, 0.96, 0.1);  // quantised: 0.96 rounds to 1.0
  EXPECT_EQ(problem(r).rfind("regions[1].severity: ", 0), 0u) << problem(r);
  r = ok;
  r.length = uniform(-1.0, 2.0);
  EXPECT_EQ(problem(r).rfind("regions[1].length: ", 0), 0u) << problem(r);
}

TEST(MontecarloRandomDamage, EachSampleRunsOnItsOwnDamage) {
  const mc::Study st = small_study(3);
  mc::EngineSummary sum;
  const std::string text = run_text(st, 1, 1, 0, &sum);
  // One factorisation, of the healthy structure the random lanes are grouped
  // on: every sample's damage rides as a low-rank update of it.
  EXPECT_EQ(sum.structures_factorised, 1u);
  std::vector<mc::SampleResult> results;
  mc::EngineOptions o;
  o.threads = 1;
  (void)mc::run_study(st, o, [&](std::span<const mc::SampleResult> rs) { results.assign(rs.begin(), rs.end()); });
  for (std::uint64_t k = 0; k < st.samples; ++k) {
    // The same sample as a fixed case of the damage it drew: the same streams,
    // and the same DI up to the rounding that separates the update from a
    // factorisation of the damaged system (~1e-10 of the car-body signal,
    // tests/test_vtbi_lane_kernels.cpp); 1e-7 of the largest DI leaves room.
    mc::Study fixed = st;
    fixed.damage[1] = mc::DamageCase{};
    fixed.damage[1].name = "fixed";
    fixed.damage[1].regions = mc::crossing_damage(st, mc::draw_sample(st, 1, k).test);
    mc::EngineOptions one;
    one.first = st.samples + k;
    one.stop_after = 1;
    std::vector<double> di;
    (void)mc::run_study(fixed, one, [&](std::span<const mc::SampleResult> rs) { di = rs.front().di; });
    std::vector<double> mine;
    o.first = st.samples + k;
    o.stop_after = 1;
    (void)mc::run_study(st, o, [&](std::span<const mc::SampleResult> rs) { mine = rs.front().di; });
    ASSERT_FALSE(di.empty());
    ASSERT_EQ(mine.size(), di.size());
    double peak = 0;
    for (double x : di) peak = std::max(peak, std::abs(x));
    for (std::size_t f = 0; f < di.size(); ++f) EXPECT_NEAR(mine[f], di[f], 1e-7 * peak) << "sample " << k << " frame " << f;
  }
}

TEST(MontecarloRandomDamage, OutputsDoNotDependOnThreadsLanesOrResume) {
  const mc::Study st = small_study(4);
  const std::string one = run_text(st, 1, 1);
  EXPECT_EQ(run_text(st, 2, 4), one);
  EXPECT_EQ(run_text(st, 2, 2), one);
  // Resume after the first three samples: the head of one run plus the rest of another.
  mc::EngineOptions o;
  o.threads = 2;
  o.lanes = 4;
  o.stop_after = 3;
  std::string head;
  (void)mc::run_study(st, o, [&](std::span<const mc::SampleResult> rs) {
    for (const auto& r : rs) mc::append_sample_rows(head, st, r);
  });
  EXPECT_EQ(head + run_text(st, 1, 2, 3), one);
  // The drawn damage is in the rows of the random case.
  EXPECT_NE(mc::samples_header(st).find("damage_regions,damage_count,damage_severity,damage_position,damage_length"),
            std::string::npos);
  EXPECT_NE(mc::crossings_header(st).find("damage_severity"), std::string::npos);
}

TEST(MontecarloRandomDamage, StudiesWithoutRandomDamageKeepTheirColumns) {
  mc::Study st = small_study();
  st.damage[1] = mc::DamageCase{};
  st.damage[1].name = "d25";
  st.damage[1].regions = {{22.5, 1.2, 0.25}};
  EXPECT_EQ(mc::samples_header(st), mc::samples_header());
  EXPECT_EQ(mc::crossings_header(st), mc::crossings_header());
  EXPECT_EQ(mc::samples_header(st).find("damage_"), std::string::npos);
}
