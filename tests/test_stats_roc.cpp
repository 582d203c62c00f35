// ROC, AUC, DeLong and bootstrap intervals (stats/roc.hpp).
#include "stats/records.hpp"
#include "stats/roc.hpp"
#include "stats/special.hpp"

#include "kernels/random/streams.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <vector>

using namespace driveby::stats;
using driveby::random::Purpose;
using driveby::random::Stream;
using driveby::random::StreamId;

namespace {
std::vector<double> normals(std::uint64_t rep, std::uint32_t sub, std::size_t n, double shift) {
  const Stream s(StreamId{99, Purpose::measurement_noise, 0, rep, sub});
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = shift + s.normal(i);
  return x;
}
// Direct O(mn) DeLong placement values (DeLong, DeLong & Clarke-Pearson 1988, eq. for V10, V01).
double delong_se_direct(const std::vector<double>& x, const std::vector<double>& y) {
  const double m = x.size(), n = y.size();
  auto psi = [](double a, double b) { return a > b ? 1.0 : (a == b ? 0.5 : 0.0); };
  std::vector<double> v10(x.size(), 0.0), v01(y.size(), 0.0);
  double auc = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i)
    for (std::size_t j = 0; j < y.size(); ++j) {
      const double p = psi(x[i], y[j]);
      v10[i] += p / n;
      v01[j] += p / m;
      auc += p / (m * n);
    }
  double s10 = 0, s01 = 0;
  for (double v : v10) s10 += (v - auc) * (v - auc) / (m - 1);
  for (double v : v01) s01 += (v - auc) * (v - auc) / (n - 1);
  return std::sqrt(s10 / m + s01 / n);
}
}  // namespace

TEST(StatsRoc, HandComputedTiesAndTrapezoid) {
  // pos {1,2,2,3}, neg {1,1,2}: pairs won + 1/2 tied: pos 1 -> 0 + 2/2 = 1; each pos 2 -> 2 + 1/2;
  // pos 3 -> 3. Sum 9 of 12 pairs: AUC = 0.75.
  // ROC vertices: s >= 3: (0, 1/4); s >= 2: (1/3, 3/4) (diagonal through the tie at 2);
  // s >= 1: (1, 1). Trapezoid: (1/3)(1/4 + 3/4)/2 + (2/3)(3/4 + 1)/2 = 1/6 + 7/12 = 3/4.
  const std::vector<double> pos{1, 2, 2, 3}, neg{1, 1, 2};
  const auto roc = roc_curve(pos, neg);
  ASSERT_EQ(roc.points.size(), 4u);
  EXPECT_EQ(roc.points[0].fpr, 0.0);
  EXPECT_EQ(roc.points[0].tpr, 0.0);
  EXPECT_DOUBLE_EQ(roc.points[1].tpr, 0.25);
  EXPECT_DOUBLE_EQ(roc.points[2].fpr, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(roc.points[2].tpr, 0.75);
  EXPECT_EQ(roc.points[3].fpr, 1.0);
  EXPECT_EQ(roc.points[3].tpr, 1.0);
  EXPECT_DOUBLE_EQ(auc_mann_whitney(pos, neg), 0.75);
  EXPECT_DOUBLE_EQ(roc_area(roc), 0.75);
  EXPECT_DOUBLE_EQ(auc_with_ci(pos, neg, {.bootstrap_replicates = 0}).auc, 0.75);
  // TPR at FPR 0.5: best vertex with FPR <= 0.5 is (1/3, 3/4); on the segment to (1,1):
  // 3/4 + (0.5 - 1/3)/(2/3) * 1/4 = 0.8125.
  const auto op = tpr_at_fpr(roc, 0.5);
  EXPECT_DOUBLE_EQ(op.tpr, 0.75);
  EXPECT_DOUBLE_EQ(op.threshold, 2.0);
  EXPECT_DOUBLE_EQ(op.tpr_interpolated, 0.8125);
}

TEST(StatsRoc, AllTiesGiveDiagonal) {
  const std::vector<double> pos(7, 1.5), neg(5, 1.5);
  const auto roc = roc_curve(pos, neg);
  ASSERT_EQ(roc.points.size(), 2u);  // (0,0) -> (1,1): one diagonal segment
  EXPECT_DOUBLE_EQ(roc_area(roc), 0.5);
  const auto r = auc_with_ci(pos, neg, {.bootstrap_replicates = 100});
  EXPECT_DOUBLE_EQ(r.auc, 0.5);
  EXPECT_DOUBLE_EQ(r.delong_se, 0.0);
  EXPECT_EQ(r.interval, AucInterval::clamp);  // zero variance: logit undefined, reported
  EXPECT_FALSE(r.warnings.empty());
  EXPECT_DOUBLE_EQ(r.bootstrap_lower, 0.5);
}

TEST(StatsRoc, HanleyMcNeilCtData) {
  // Hanley & McNeil (1982), Radiology 143:29, Table 1: CT ratings 1..5 of 58 normal and
  // 51 abnormal patients. Normal: 33, 6, 6, 11, 2; abnormal: 3, 2, 2, 11, 33.
  // Pairs won + 1/2 tied, by abnormal rating: 3*16.5 + 2*(33+3) + 2*(39+3) + 11*(45+5.5)
  // + 33*(56+1) = 2642 of 58*51 = 2958 pairs: AUC = 0.8932 (published 0.893, SE 0.032).
  std::vector<double> neg, pos;
  const int nn[5] = {33, 6, 6, 11, 2}, na[5] = {3, 2, 2, 11, 33};
  for (int r = 0; r < 5; ++r) {
    neg.insert(neg.end(), nn[r], r + 1.0);
    pos.insert(pos.end(), na[r], r + 1.0);
  }
  const auto res = auc_with_ci(pos, neg, {.bootstrap_replicates = 0});
  EXPECT_DOUBLE_EQ(res.auc, 2642.0 / 2958.0);
  EXPECT_NEAR(res.auc, 0.893, 0.0005);
  EXPECT_NEAR(res.hanley_mcneil_se, 0.032, 0.0005);
  EXPECT_NEAR(roc_area(roc_curve(pos, neg)), res.auc, 1e-15);
  EXPECT_NEAR(res.delong_se, delong_se_direct(pos, neg), 1e-14);
}

TEST(StatsRoc, DeLongMatchesDirectPlacementsWithTies) {
  auto x = normals(5, 0, 37, 0.7), y = normals(5, 1, 23, 0.0);
  for (auto& v : x) v = std::round(2.0 * v);  // heavy ties
  for (auto& v : y) v = std::round(2.0 * v);
  const auto r = auc_with_ci(x, y, {.bootstrap_replicates = 0});
  EXPECT_NEAR(r.delong_se, delong_se_direct(x, y), 1e-14);
}

TEST(StatsRoc, NormalSamplesAucWithinCi) {
  // N(d,1) vs N(0,1): AUC = Phi(d / sqrt 2).
  const double d = 1.0, truth = normal_cdf(d / std::sqrt(2.0));
  const auto pos = normals(1, 0, 300, d), neg = normals(1, 1, 300, 0.0);
  const auto r = auc_with_ci(pos, neg, {.bootstrap_replicates = 2000, .seed = 17});
  EXPECT_LE(r.delong_lower, truth);
  EXPECT_GE(r.delong_upper, truth);
  EXPECT_LE(r.bootstrap_lower, truth);
  EXPECT_GE(r.bootstrap_upper, truth);
  // Bootstrap and DeLong SEs estimate the same quantity; the bootstrap SE's own relative
  // error is ~ 1/sqrt(2B) = 1.6 %, plus the O(1/n) difference of the estimators: 15 % is generous.
  EXPECT_NEAR(r.bootstrap_se / r.delong_se, 1.0, 0.15);
  // Seeded: same seed, same interval; another seed, another one.
  const auto again = auc_with_ci(pos, neg, {.bootstrap_replicates = 2000, .seed = 17});
  EXPECT_EQ(again.bootstrap_lower, r.bootstrap_lower);
  const auto other = auc_with_ci(pos, neg, {.bootstrap_replicates = 2000, .seed = 18});
  EXPECT_NE(other.bootstrap_lower, r.bootstrap_lower);
}

TEST(StatsRoc, DeLongIntervalCoverage) {
  // 200 seeded repetitions, m = n = 100, d = 1 (AUC 0.760). Binomial sd of the coverage at 0.95
  // is sqrt(0.95 0.05 / 200) = 0.015: the window [0.90, 0.99] is [-3.2, +2.6] sd.
  const double d = 1.0, truth = normal_cdf(d / std::sqrt(2.0));
  int covered = 0;
  const int reps = 200;
  for (int r = 0; r < reps; ++r) {
    const auto res = auc_with_ci(normals(100 + r, 0, 100, d), normals(100 + r, 1, 100, 0.0),
                                 {.bootstrap_replicates = 0});
    covered += (res.delong_lower <= truth && truth <= res.delong_upper) ? 1 : 0;
  }
  const double c = static_cast<double>(covered) / reps;
  std::printf("DeLong logit-interval coverage %.3f\n", c);
  EXPECT_GE(c, 0.90);
  EXPECT_LE(c, 0.99);
}

TEST(StatsRoc, SeparatedSamplesAndBadInput) {
  const std::vector<double> pos{3, 4, 5}, neg{0, 1, 2};
  const auto r = auc_with_ci(pos, neg, {.bootstrap_replicates = 0});
  EXPECT_EQ(r.auc, 1.0);
  EXPECT_EQ(r.interval, AucInterval::clamp);
  EXPECT_EQ(tpr_at_fpr(roc_curve(pos, neg), 0.0).tpr, 1.0);
  const std::vector<double> empty;
  EXPECT_THROW(roc_curve(empty, neg), std::invalid_argument);
  EXPECT_THROW(auc_with_ci(pos, empty), std::invalid_argument);
  EXPECT_THROW(auc_with_ci(pos, neg, {.confidence = 0.0}), std::invalid_argument);
  EXPECT_THROW(tpr_at_fpr(roc_curve(pos, neg), 1.5), std::invalid_argument);
}


TEST(StatsRoc, OperatingPointTakesTheLowestFprAmongEqualBestTpr) {
  // Healthy {1, 2, 3, 4, 10}, damaged {5, 5.5}, FPR target 0.5. By hand, the
  // vertices (alarm iff score >= t): t = 10: (0.2, 0); 5.5: (0.2, 0.5);
  // 5: (0.2, 1); 4: (0.4, 1); 3: (0.6, 1) ... The best TPR within FPR <= 0.5
  // is 1, reached at t = 5 with FPR 0.2 and at t = 4 with FPR 0.4: the rule
  // of FPR 0.2 gives the same detections for half the false alarms.
  const std::vector<double> healthy{1, 2, 3, 4, 10}, damaged{5, 5.5};
  const auto op = tpr_at_fpr(roc_curve(damaged, healthy), 0.5);
  EXPECT_DOUBLE_EQ(op.tpr, 1.0);
  EXPECT_DOUBLE_EQ(op.fpr, 0.2);
  EXPECT_DOUBLE_EQ(op.threshold, 5.0);
}
