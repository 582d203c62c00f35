// The detectability frontier and the zmax summary at the stats level:
// stats::analyze grouping by (feature, crossings), the frontier's AUC and
// Clopper-Pearson detection interval against values computed here by hand
// (pair counts, a bisection on the binomial tail), crossings_needed's edge
// cases, and stats::zmax_statistics against a naive leave-one-out mean/sd.
#include "stats/analysis.hpp"
#include "stats/zscore.hpp"

#include "analysis_by_hand.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

using namespace driveby::stats;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr auto cp_lower = driveby::test::clopper_pearson_lower;

double auc_by_pairs(const std::vector<double>& pos, const std::vector<double>& neg) {
  double s = 0.0;
  for (double p : pos)
    for (double n : neg) s += p > n ? 1.0 : p == n ? 0.5 : 0.0;
  return s / static_cast<double>(pos.size() * neg.size());
}

/// One frame per record; scenario 0 healthy, 1 and 2 damaged, one condition.
struct Builder {
  AnalysisInput in;
  std::vector<double> pos, di;
  Builder() {
    in.scenarios = {{0, 0.0, kNaN}, {0, 0.1, 10.0}, {0, 0.3, 10.0}};
    in.conditions = 1;
    in.features = {"paper", "matched"};
    in.frames = 1;
  }
  void add(std::size_t scenario, std::size_t feature, std::uint64_t n, const std::vector<double>& v) {
    for (double x : v) {
      AssessmentRecord r{scenario, in.records.size(), x, 10.0};
      r.feature = feature;
      r.crossings = n;
      in.records.push_back(r);
      pos.push_back(10.0);
      di.push_back(x);
    }
  }
  AnalysisResult run(const AnalysisOptions& o) {
    in.frame_position = pos;
    in.frame_di = di;
    return analyze(in, o);
  }
};

/// m values: `hits` of them above every healthy value (1.0 + i), the rest below (i / 1e6).
std::vector<double> damaged(std::size_t m, std::size_t hits) {
  std::vector<double> v;
  for (std::size_t i = 0; i < m; ++i) v.push_back(i < hits ? 1.0 + static_cast<double>(i) : i / 1e6);
  return v;
}

/// m values in [0.1, 0.14): above every miss, below every hit.
std::vector<double> healthy(std::size_t m, double shift = 0.0) {
  std::vector<double> v;
  for (std::size_t i = 0; i < m; ++i) v.push_back(shift + 0.1 + i / 1000.0);
  return v;
}

}  // namespace

TEST(StatsFrontier, CrossingsNeededEdgeCases) {
  auto p = [](std::size_t k, std::size_t m) { return proportion_interval(k, m, 0.95); };
  using Points = std::vector<std::pair<std::uint64_t, Proportion>>;
  // 36 of 36: lower bound 0.025^(1/36) = 0.9027 >= 0.9; 35 of 35: 0.8999 < 0.9.
  EXPECT_FALSE(crossings_needed(Points{{1, p(10, 40)}, {4, p(35, 35)}}, 0.9).has_value());  // none reaches
  EXPECT_EQ(crossings_needed(Points{{1, p(36, 36)}, {4, p(40, 40)}}, 0.9), 1u);              // the first n
  EXPECT_EQ(crossings_needed(Points{{1, p(20, 40)}, {4, p(38, 40)}, {16, p(40, 40)}}, 0.9), 16u);
  EXPECT_EQ(crossings_needed(Points{{1, p(20, 40)}, {4, p(38, 40)}, {16, p(40, 40)}}, 0.8), 4u);
  EXPECT_FALSE(crossings_needed(Points{}, 0.9).has_value());
}

TEST(StatsFrontier, ColumnsAgainstHandComputedValues) {
  Builder b;
  const std::size_t m = 40;
  // paper: 20/40 hits at n = 1, 40/40 at n = 4 and 16 (needed: 4); at
  // 30 % 10/40 at every n (needed: none). matched: 40/40 at n = 1 (needed: 1).
  // Records of one variant interleave with the others', as samples.csv orders them.
  for (std::uint64_t n : {1u, 4u, 16u}) {
    b.add(0, 0, n, healthy(m, n * 1e-5));
    b.add(0, 1, n, healthy(m));
  }
  b.add(1, 0, 1, damaged(m, 20));
  b.add(1, 0, 4, damaged(m, 40));
  b.add(1, 0, 16, damaged(m, 40));
  for (std::uint64_t n : {1u, 4u, 16u}) {
    b.add(2, 0, n, damaged(m, 10));
    b.add(1, 1, n, damaged(m, 40));
    b.add(2, 1, n, damaged(m, 40));
  }
  AnalysisOptions o;
  o.bootstrap_replicates = 0;
  o.far = 0.01;
  const AnalysisResult r = b.run(o);
  ASSERT_EQ(r.variants.size(), 6u);  // (paper|matched) x (1, 4, 16)
  ASSERT_EQ(r.frontier.size(), 4u);  // by feature (paper first), then scenario

  struct Want {
    std::size_t scenario, feature;
    std::vector<std::size_t> hits;  // at n = 1, 4, 16
    std::optional<std::uint64_t> needed;
  };
  const std::vector<Want> want{{1, 0, {20, 40, 40}, 4}, {2, 0, {10, 10, 10}, std::nullopt},
                               {1, 1, {40, 40, 40}, 1}, {2, 1, {40, 40, 40}, 1}};
  for (std::size_t k = 0; k < want.size(); ++k) {
    const FrontierSeries& fs = r.frontier[k];
    SCOPED_TRACE(k);
    EXPECT_EQ(fs.scenario, want[k].scenario);
    EXPECT_EQ(fs.feature, want[k].feature);
    EXPECT_EQ(fs.crossings_needed, want[k].needed);
    ASSERT_EQ(fs.damaged.size(), 3u);
    const std::uint64_t ns[] = {1, 4, 16};
    for (std::size_t j = 0; j < 3; ++j) {
      const DamagedResult& d = r.damaged[fs.damaged[j]];
      EXPECT_EQ(r.cell_variant(d.scenario).crossings, ns[j]);
      EXPECT_EQ(r.cell_variant(d.scenario).feature, want[k].feature);
      EXPECT_EQ(r.cell_scenario(d.scenario), want[k].scenario);
      ASSERT_TRUE(d.detection.has_value());
      const std::size_t h = want[k].hits[j];
      EXPECT_EQ(d.detection->rate.successes, h);
      EXPECT_EQ(d.detection->rate.trials, m);
      EXPECT_NEAR(d.detection->rate.exact_lower, cp_lower(h, m, 0.95), 1e-9);
      // AUC against this variant's own healthy records only.
      const double shift = want[k].feature == 0 ? ns[j] * 1e-5 : 0.0;
      EXPECT_NEAR(d.detection->auc.auc, auc_by_pairs(damaged(m, h), healthy(m, shift)), 1e-12);
      EXPECT_EQ(d.detection->auc.n_neg, m);
    }
  }
  // Each group's threshold comes from its own healthy records only.
  const std::size_t g = r.group_of_cell(r.damaged[r.frontier[0].damaged[2]].scenario, 0);
  EXPECT_DOUBLE_EQ(r.conditions[g].threshold_value(), null_threshold(healthy(m, 16e-5), o.far).recommended);
  EXPECT_EQ(r.conditions[g].n_null, m);

  // A stricter target moves paper's first series past every n.
  o.frontier_pod = 0.95;  // 40/40: lower bound 0.912
  EXPECT_FALSE(b.run(o).frontier[0].crossings_needed.has_value());
  o.frontier_pod = 0.91;
  EXPECT_EQ(b.run(o).frontier[0].crossings_needed, 4u);
}

TEST(StatsFrontier, BadPodOption) {
  for (double v : {0.0, 1.0, -0.5, std::nan("")}) {
    AnalysisOptions o;
    o.frontier_pod = v;
    driveby::Problem why;
    EXPECT_FALSE(o.IsValid(&why)) << v;
    EXPECT_EQ(why.phrase().rfind("pod ", 0), 0u) << why.phrase();
  }
}

namespace {

struct ZInput {
  AnalysisInput in;
  std::vector<double> pos, di;
};

/// One condition, healthy scenario 0 and damaged scenario 1; F frames at x = 2 f.
ZInput z_input(std::size_t healthy_n, std::size_t damaged_n, std::size_t F) {
  ZInput z;
  z.in.scenarios = {{0, 0.0, kNaN}, {0, 0.2, 4.0}};
  z.in.conditions = 1;
  z.in.frames = F;
  std::uint64_t seed = 12345;
  auto next = [&] {  // a small LCG: any spread of values does
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(seed >> 11) / 9007199254740992.0;
  };
  for (std::size_t i = 0; i < healthy_n + damaged_n; ++i) {
    const bool h = i < healthy_n;
    z.in.records.push_back({h ? 0u : 1u, i, 0.0, 0.0});
    for (std::size_t f = 0; f < F; ++f) {
      z.pos.push_back(2.0 * f);
      z.di.push_back(next() + (!h && f == 2 ? 3.0 : 0.0));
    }
  }
  z.in.frame_position = z.pos;
  z.in.frame_di = z.di;
  return z;
}

}  // namespace

TEST(StatsZmax, AgainstNaiveLeaveOneOut) {
  const std::size_t H = 7, D = 3, F = 5;
  ZInput z = z_input(H, D, F);
  const ZmaxResult res = zmax_statistics(z.in);
  ASSERT_EQ(res.records.size(), H + D);
  EXPECT_EQ(res.skipped_frames, 0u);
  for (std::size_t i = 0; i < H + D; ++i) {
    double best = -1e300, at = kNaN;
    for (std::size_t f = 0; f < F; ++f) {
      std::vector<double> ref;
      for (std::size_t j = 0; j < H; ++j)
        if (j != i) ref.push_back(z.di[j * F + f]);  // a healthy record never in its own reference
      double mu = 0.0;
      for (double x : ref) mu += x;
      mu /= ref.size();
      double ss = 0.0;
      for (double x : ref) ss += (x - mu) * (x - mu);
      const double zf = (z.di[i * F + f] - mu) / std::sqrt(ss / (ref.size() - 1));
      if (zf > best) {
        best = zf;
        at = z.pos[i * F + f];
      }
    }
    SCOPED_TRACE(i);
    EXPECT_NEAR(res.records[i].value, best, 1e-9 * std::max(1.0, std::fabs(best)));
    EXPECT_EQ(res.records[i].peak_position, at);
  }
  // The damaged records peak where their DI was raised.
  for (std::size_t i = H; i < H + D; ++i) EXPECT_EQ(res.records[i].peak_position, 4.0);
}

TEST(StatsZmax, GroupsByVariant) {
  // Two variants of the same records: a variant's reference holds only its own healthy records.
  ZInput z = z_input(4, 1, 3);
  const ZmaxResult alone = zmax_statistics(z.in);
  ZInput two = z_input(4, 1, 3);
  const auto base = two.in.records;
  for (auto r : base) {
    r.crossings = 4;
    two.in.records.push_back(r);
  }
  std::vector<double> di = two.di, pos = two.pos;
  for (double& x : std::vector<double>(two.di)) di.push_back(x * 2.0 + 1.0);  // an affine copy: same z
  pos.insert(pos.end(), two.pos.begin(), two.pos.end());
  two.in.frame_di = di;
  two.in.frame_position = pos;
  const ZmaxResult both = zmax_statistics(two.in);
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_NEAR(both.records[i].value, alone.records[i].value, 1e-9);
    EXPECT_NEAR(both.records[i + 5].value, alone.records[i].value, 1e-9);
  }
}

TEST(StatsZmax, TooFewHealthyOrNoVariation) {
  ZInput z = z_input(ZmaxOptions::kMinHealthy - 1, 2, 3);
  try {
    zmax_statistics(z.in);
    FAIL() << "accepted 3 healthy records";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("has 3 healthy records; zmax needs at least 4"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(zmax_statistics(z_input(ZmaxOptions::kMinHealthy, 2, 3).in));

  // A frame where every healthy DI is equal is skipped (never a NaN); a record
  // with no frame left is refused.
  ZInput c = z_input(5, 1, 3);
  for (std::size_t i = 0; i < 5; ++i) c.di[i * 3 + 1] = 0.25;
  c.in.frame_di = c.di;
  const ZmaxResult r = zmax_statistics(c.in);
  EXPECT_EQ(r.skipped_frames, 6u);
  for (const auto& s : r.records) {
    EXPECT_TRUE(std::isfinite(s.value));
    EXPECT_NE(s.peak_position, 2.0);
  }
  for (std::size_t i = 0; i < 5; ++i)
    for (std::size_t f = 0; f < 3; ++f) c.di[i * 3 + f] = 0.25;
  c.in.frame_di = c.di;
  EXPECT_THROW(zmax_statistics(c.in), std::invalid_argument);
}
