// stats::analyze: the grouping `driveby analyze` relies on (a condition's
// healthy records are the null sample of each of its damaged scenarios; a
// scenario's bootstrap stream is keyed on its index; POD per condition with
// that condition's threshold; localisation over all and over the detected
// records) and its refusals.
#include "stats/analysis.hpp"

#include "kernels/random/streams.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <vector>

using namespace driveby::stats;
using driveby::random::Purpose;
using driveby::random::Stream;
using driveby::random::StreamId;

namespace {

std::vector<double> normals(std::uint64_t rep, std::size_t n, double shift) {
  const Stream s(StreamId{7, Purpose::measurement_noise, 0, rep, 0});
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = shift + std::abs(s.normal(i));
  return x;
}

/// One frame per record: the profile is the summary DI itself at x = 0.
struct Builder {
  AnalysisInput in;
  std::vector<double> pos, di;
  std::size_t add_scenario(std::size_t condition, double severity, double position = 10.0) {
    in.scenarios.push_back({condition, severity, severity > 0 ? position : std::numeric_limits<double>::quiet_NaN()});
    in.conditions = std::max(in.conditions, condition + 1);
    return in.scenarios.size() - 1;
  }
  void add(std::size_t scenario, const std::vector<double>& v, double peak = 10.0) {
    for (double x : v) {
      in.records.push_back({scenario, in.records.size(), x, peak});
      pos.push_back(0.0);
      di.push_back(x);
    }
  }
  const AnalysisInput& input() {
    in.frames = 1;
    in.frame_position = pos;
    in.frame_di = di;
    return in;
  }
};

}  // namespace

TEST(StatsAnalysis, EachDamagedScenarioAgainstTheNullOfItsCondition) {
  Builder b;
  const auto h = b.add_scenario(0, 0.0), d = b.add_scenario(0, 0.2), lone = b.add_scenario(1, 0.3);
  const auto neg = normals(1, 60, 0.0), pos = normals(2, 50, 1.0);
  b.add(h, neg);
  b.add(d, pos);
  b.add(lone, {1.0, 2.0});  // condition 1 has no healthy record
  AnalysisOptions o;
  o.far = 0.05;
  o.bootstrap_replicates = 200;
  const AnalysisResult r = analyze(b.input(), o);
  ASSERT_EQ(r.damaged.size(), 2u);
  ASSERT_TRUE(r.damaged[0].detection);
  EXPECT_DOUBLE_EQ(r.damaged[0].detection->auc.auc, auc_mann_whitney(pos, neg));
  EXPECT_LE(r.damaged[0].detection->at_far.fpr, 0.05);
  EXPECT_FALSE(r.damaged[1].detection);  // no null sample for its condition: no ROC
  EXPECT_FALSE(r.conditions[1].threshold);
  EXPECT_TRUE(r.conditions[1].has_damaged);
  EXPECT_EQ(r.conditions[0].n_null, 60u);
}

TEST(StatsAnalysis, BootstrapStreamIsKeyedOnTheScenarioIndex) {
  // Scenario 1's interval is the same whether or not scenario 2 is there.
  auto run = [](bool with_other) {
    Builder b;
    b.add_scenario(0, 0.0);
    b.add_scenario(0, 0.2);
    b.add(0, normals(1, 40, 0.0));
    b.add(1, normals(2, 40, 0.5));
    if (with_other) {
      b.add_scenario(0, 0.4);
      b.add(2, normals(3, 40, 1.0));
    }
    AnalysisOptions o;
    o.bootstrap_replicates = 300;
    o.seed = 5;
    return analyze(b.input(), o).damaged[0].detection->auc;
  };
  const AucResult a = run(false), b = run(true);
  EXPECT_EQ(a.bootstrap_lower, b.bootstrap_lower);
  EXPECT_EQ(a.bootstrap_upper, b.bootstrap_upper);
}

TEST(StatsAnalysis, PodPerConditionWithItsOwnThreshold) {
  Builder b;
  // Condition 0: healthy DI in [0, 1), so its threshold is below 1; condition 1:
  // healthy DI up to 10, so nothing damaged there is detected.
  b.add_scenario(0, 0.0);
  b.add_scenario(0, 0.1);
  b.add_scenario(0, 0.3);
  b.add_scenario(1, 0.0);
  b.add_scenario(1, 0.1);
  b.add_scenario(1, 0.3);
  std::vector<double> low(50), high(50);
  for (int i = 0; i < 50; ++i) low[i] = i / 50.0, high[i] = i / 5.0;
  b.add(0, low);
  b.add(1, std::vector<double>(20, 0.5));
  b.add(2, std::vector<double>(20, 5.0));
  b.add(3, high);
  b.add(4, std::vector<double>(20, 0.5));
  b.add(5, std::vector<double>(20, 5.0));
  AnalysisOptions o;
  o.far = 0.05;
  o.bootstrap_replicates = 0;
  const AnalysisResult r = analyze(b.input(), o);
  ASSERT_TRUE(r.conditions[0].pod && r.conditions[1].pod);
  EXPECT_LT(r.conditions[0].threshold_value(), 1.0);
  EXPECT_GT(r.conditions[1].threshold_value(), 5.0);
  EXPECT_EQ(r.conditions[0].pod->fit.n, 40u);
  EXPECT_EQ(r.conditions[0].pod->fit.n_hits, 20u);
  EXPECT_EQ(r.conditions[1].pod->fit.n_hits, 0u);
  ASSERT_EQ(r.conditions[0].pod->bins.size(), 2u);
  EXPECT_EQ(r.conditions[0].pod->bins[1].hits, 20u);
}

TEST(StatsAnalysis, LocalisationOverAllAndOverTheDetected) {
  Builder b;
  b.add_scenario(0, 0.0);
  b.add_scenario(0, 0.2, 10.0);
  b.add(0, {0.1, 0.2, 0.3});
  b.add(1, {3.0}, 12.0);   // detected, 2 m off
  b.add(1, {0.05}, 10.5);  // not detected
  AnalysisOptions o;
  o.tolerance = 1.0;
  o.bootstrap_replicates = 0;
  const AnalysisResult r = analyze(b.input(), o);
  ASSERT_EQ(r.damaged.size(), 1u);
  EXPECT_EQ(r.damaged[0].localisation.n, 2u);
  ASSERT_TRUE(r.damaged[0].detected);
  EXPECT_EQ(r.damaged[0].detected->n, 1u);
  EXPECT_DOUBLE_EQ(r.damaged[0].detected->mean_error, 2.0);
  EXPECT_EQ(r.tolerance, 1.0);
}

TEST(StatsAnalysis, RefusesBadInputAndOptions) {
  Builder b;
  b.add_scenario(0, 0.2);
  b.add(0, {1.0, 2.0});
  EXPECT_THROW(analyze(b.input(), {}), std::invalid_argument);  // no healthy record
  driveby::Problem why;
  AnalysisOptions o;
  o.bootstrap_replicates = AnalysisOptions::kMaxBootstrapReplicates + 1;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.phrase().find("bootstrap"), std::string::npos) << why.phrase();
  o = {};
  o.far = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.phrase().find("far nan"), std::string::npos) << why.phrase();
  o = {};
  o.tolerance = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_TRUE(AnalysisOptions{}.IsValid(&why));
}
