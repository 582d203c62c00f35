// Detection thresholds from null samples: order-statistic bound, GPD tail (stats/).
#include "stats/gpd.hpp"
#include "stats/special.hpp"
#include "stats/threshold.hpp"

#include "kernels/random/streams.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <vector>

using namespace driveby::stats;
using driveby::random::Purpose;
using driveby::random::Stream;
using driveby::random::StreamId;

namespace {
std::vector<double> uniforms(std::uint64_t rep, std::size_t n, std::uint64_t scenario = 0) {
  const Stream s(StreamId{2024, Purpose::measurement_noise, scenario, rep, 0});
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = s.uniform_open(i);
  return x;
}
}  // namespace

TEST(StatsThreshold, OrderStatisticRankByHand) {
  // n = 59, p = 0.95: the only bound is the maximum, since 1 - 0.95^59 = 0.9515 >= 0.95
  // while 1 - 0.95^58 = 0.9490 < 0.95.
  EXPECT_EQ(min_n_for_upper_bound(0.95, 0.95), 59u);
  EXPECT_EQ(order_statistic_upper_rank(59, 0.95, 0.95), 59u);
  EXPECT_EQ(order_statistic_upper_rank(58, 0.95, 0.95), 0u);
  // alpha = 0.01 needs n >= 299 (log 0.05 / log 0.99 = 298.07).
  EXPECT_EQ(min_n_for_upper_bound(0.99, 0.95), 299u);
  // Definition: smallest k with P(Bin(n,p) < k) >= c.
  const std::size_t n = 1000;
  const std::size_t k = order_statistic_upper_rank(n, 0.95, 0.95);
  EXPECT_GE(binomial_cdf(static_cast<long long>(k) - 1, n, 0.95), 0.95);
  EXPECT_LT(binomial_cdf(static_cast<long long>(k) - 2, n, 0.95), 0.95);
  // Normal approximation: k ~ n p + z sqrt(n p q) = 950 + 1.645 * 6.89 = 961.3.
  EXPECT_NEAR(static_cast<double>(k), 961.3, 2.0);
}

TEST(StatsThreshold, TooSmallSampleReportsNoBound) {
  const auto x = uniforms(0, 100);
  const auto t = empirical_threshold(x, 0.01);
  EXPECT_FALSE(t.bound_available);
  EXPECT_EQ(t.min_n_for_bound, 299u);
  EXPECT_TRUE(std::isnan(t.upper_bound));
  ASSERT_FALSE(t.warnings.empty());
  // Probabilities in the message read as written (not 0.950000 / 0.010000).
  EXPECT_NE(t.warnings[0].find("distribution-free 0.95 upper bound at alpha = 0.01: need n >= 299, have 100"),
            std::string::npos)
      << t.warnings[0];
}

TEST(StatsThreshold, UpperBoundCoverageBySimulation) {
  // U(0,1) null: the true (1 - alpha) quantile is 1 - alpha. n = 1000, alpha = 0.05,
  // confidence 0.95: exact coverage P(Bin(1000, 0.95) < k) = 0.9567 (k = 962, printed below).
  // 2000 seeded repetitions: binomial sd of the observed coverage sqrt(0.957 * 0.043 / 2000) = 0.0045,
  // so the 93-97 % window is [-5.9, +3.0] sd about the exact value. A bound at the plain
  // empirical quantile would cover only ~50 % and fail.
  const std::size_t n = 1000, reps = 2000;
  const double alpha = 0.05;
  std::size_t covered = 0, covered_point = 0;
  double exact = 0.0;
  for (std::size_t r = 0; r < reps; ++r) {
    const auto t = empirical_threshold(uniforms(r, n, 1), alpha);
    ASSERT_TRUE(t.bound_available);
    exact = t.bound_coverage;
    covered += t.upper_bound >= 1.0 - alpha ? 1 : 0;
    covered_point += t.quantile >= 1.0 - alpha ? 1 : 0;
  }
  const double cov = static_cast<double>(covered) / reps;
  std::printf("exact coverage %.4f, simulated %.4f, point estimate %.4f\n", exact, cov,
              static_cast<double>(covered_point) / reps);
  EXPECT_GE(exact, 0.95);
  EXPECT_GE(cov, 0.93);
  EXPECT_LE(cov, 0.97);
  EXPECT_LT(static_cast<double>(covered_point) / reps, 0.6);
}

TEST(StatsThreshold, BadInputThrows) {
  const std::vector<double> empty;
  const auto x = uniforms(0, 50);
  EXPECT_THROW(empirical_threshold(empty, 0.05), std::invalid_argument);
  EXPECT_THROW(empirical_threshold(x, 0.0), std::invalid_argument);
  EXPECT_THROW(empirical_threshold(x, 1.0), std::invalid_argument);
  EXPECT_THROW(empirical_threshold(x, -0.1), std::invalid_argument);
  EXPECT_THROW(empirical_threshold(x, 0.05, {.confidence = 1.0}), std::invalid_argument);
  EXPECT_THROW(fit_gpd_exceedances(std::vector<double>{1.0, -1.0, 2.0}), std::invalid_argument);
  EXPECT_THROW(fit_gpd_tail(empty), std::invalid_argument);
  try {
    empirical_threshold(x, 2.0);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("alpha"), std::string::npos);
  }
}

TEST(StatsGpd, DistributionFunctionsContinuousAtZeroShape) {
  for (double y : {0.1, 1.0, 5.0}) {
    EXPECT_NEAR(gpd_cdf(y, 0.0, 2.0), 1.0 - std::exp(-y / 2.0), 1e-15);
    EXPECT_NEAR(gpd_cdf(y, 1e-9, 2.0), gpd_cdf(y, 0.0, 2.0), 1e-9);
    EXPECT_NEAR(gpd_cdf(y, 0.3, 2.0), 1.0 - std::pow(1.0 + 0.3 * y / 2.0, -1.0 / 0.3), 1e-14);
    EXPECT_NEAR(gpd_cdf(gpd_quantile(0.7, -0.2, 1.5), -0.2, 1.5), 0.7, 1e-14);
  }
  EXPECT_EQ(gpd_cdf(10.0, -0.5, 1.0), 1.0);  // beyond the end point sigma/|xi| = 2
}

TEST(StatsGpd, RecoversShapeAndScale) {
  // n = 5000 exceedances of GPD(xi, sigma = 1). Asymptotic covariance (Davison & Smith 1990,
  // xi > -1/2): n Var(xi) = (1+xi)^2, n Var(sigma) = 2 sigma^2 (1+xi), n Cov = -sigma (1+xi).
  const std::size_t n = 5000;
  for (double xi : {0.2, 0.0, -0.2}) {
    const auto u = uniforms(7, n, 10);
    std::vector<double> y(n);
    for (std::size_t i = 0; i < n; ++i) y[i] = gpd_quantile(u[i], xi, 1.0);
    const auto f = fit_gpd_exceedances(y);
    ASSERT_EQ(f.status, GpdStatus::ok);
    const double se_xi = (1.0 + xi) / std::sqrt(static_cast<double>(n));
    const double se_sigma = std::sqrt(2.0 * (1.0 + xi) / static_cast<double>(n));
    EXPECT_NEAR(f.xi, xi, 3.0 * se_xi) << xi;
    EXPECT_NEAR(f.sigma, 1.0, 3.0 * se_sigma) << xi;
    // Observed-information SEs agree with the asymptotic ones to within their O(n^-1/2) noise.
    EXPECT_NEAR(f.se_xi / se_xi, 1.0, 0.1);
    EXPECT_NEAR(f.se_sigma / se_sigma, 1.0, 0.1);
    EXPECT_LT(f.cov[1], 0.0);
    EXPECT_FALSE(f.poor_fit) << f.anderson_darling;
    EXPECT_FALSE(f.few_exceedances);
    // The MLE maximises the likelihood: small moves lower it.
    for (double d : {-1e-3, 1e-3}) {
      EXPECT_LE(gpd_log_likelihood(y, f.xi + d, f.sigma), f.log_likelihood);
      EXPECT_LE(gpd_log_likelihood(y, f.xi, f.sigma + d), f.log_likelihood);
    }
  }
}

TEST(StatsGpd, ExtrapolatedThresholdOfParetoTail) {
  // Pareto null P(X > x) = x^-4 (x >= 1): exceedances over any u are exactly GPD(0.25, u/4).
  // n = 10000, u = 90 % quantile (1000 exceedances), alpha = 1e-6 << 1/n: true threshold 10^1.5.
  const std::size_t n = 10000;
  const auto u = uniforms(3, n, 20);
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = std::pow(u[i], -0.25);
  const auto r = null_threshold(x, 1e-6);
  ASSERT_EQ(r.tail_fit.status, GpdStatus::ok);
  ASSERT_TRUE(r.tail.has_value());
  EXPECT_EQ(r.recommended_source, "gpd");
  EXPECT_TRUE(r.tail->extrapolated);
  EXPECT_EQ(r.tail_fit.n_exceed, 1000u);
  const double truth = std::pow(10.0, 1.5);
  EXPECT_NEAR(r.tail->threshold, truth, 3.0 * r.tail->se);  // delta-method se (xi, sigma, zeta)
  EXPECT_GT(r.tail->upper_bound, r.tail->threshold);
  EXPECT_NEAR(r.tail_fit.xi, 0.25, 3.0 * r.tail_fit.se_xi);
  // Within the sample, the empirical threshold is recommended.
  const auto r2 = null_threshold(x, 0.01);
  EXPECT_EQ(r2.recommended_source, "order_statistic");
  EXPECT_NEAR(r2.tail->threshold, r2.empirical.quantile, 0.05 * r2.empirical.quantile);
}

TEST(StatsGpd, PoorFitAndFewExceedancesAreFlagged) {
  // Exceedances from a two-component mixture (half Exp(mean 0.1), half U(2, 3)) are far from
  // any GPD: A^2 is large (observed >> 10 versus a 95 % point near 1).
  const auto u = uniforms(5, 2000, 30);
  std::vector<double> y(1000);
  for (std::size_t i = 0; i < y.size(); ++i)
    y[i] = i % 2 ? -0.1 * std::log(u[i]) : 2.0 + u[1000 + i];
  const auto f = fit_gpd_exceedances(y);
  ASSERT_EQ(f.status, GpdStatus::ok);
  EXPECT_TRUE(f.poor_fit) << f.anderson_darling;
  EXPECT_LT(f.ks_p_value, 1e-6);
  // 30 exceedances: fitted, but flagged.
  std::vector<double> few(30);
  for (std::size_t i = 0; i < few.size(); ++i) few[i] = gpd_quantile(u[i], 0.1, 1.0);
  const auto g = fit_gpd_exceedances(few);
  EXPECT_EQ(g.status, GpdStatus::ok);
  EXPECT_TRUE(g.few_exceedances);
  const auto h = fit_gpd_exceedances(std::vector<double>(few.begin(), few.begin() + 5));
  EXPECT_EQ(h.status, GpdStatus::too_few_exceedances);
  EXPECT_THROW(gpd_threshold(h, 1e-4), std::invalid_argument);
}

// ---------------------------------------------------------------- the FAR of the recommended threshold
namespace {
/// Independent of the code under test: the smallest integer k in 1..n with
/// E FAR(x_(k)) = (n + 1 - k)/(n + 1) <= alpha, by exact integer arithmetic on
/// alpha = num/den (n + 1 when none exists).
std::size_t rank_by_hand(std::size_t n, long long num, long long den) {
  for (std::size_t k = 1; k <= n; ++k)
    if (static_cast<long long>(n + 1 - k) * den <= num * static_cast<long long>(n + 1)) return k;
  return n + 1;
}
}  // namespace

TEST(StatsThreshold, FarRankIsTheSmallestCertifyingOrderStatistic) {
  for (std::size_t n : {1u, 10u, 40u, 98u, 99u, 100u, 120u, 199u, 200u, 299u, 1000u, 4999u}) {
    EXPECT_EQ(far_rank(n, 0.01), rank_by_hand(n, 1, 100)) << n;
    EXPECT_EQ(far_rank(n, 0.05), rank_by_hand(n, 5, 100)) << n;
    EXPECT_EQ(far_rank(n, 0.1), rank_by_hand(n, 1, 10)) << n;
  }
  EXPECT_EQ(min_n_for_far(0.01), 99u);  // 1/alpha - 1
  EXPECT_EQ(min_n_for_far(0.05), 19u);
  EXPECT_EQ(min_n_for_far(0.1), 9u);
}

TEST(StatsThreshold, RecommendedThresholdHasFarAtMostAlpha) {
  // For a continuous null, F(x_(k)) ~ Beta(k, n + 1 - k), so the expected FAR of
  // "alarm iff x > x_(k)" is (n + 1 - k)/(n + 1). Checked by a seeded Monte Carlo
  // over R = 4000 U(0,1) samples, where FAR(t) = 1 - t exactly: the mean FAR
  // must not exceed alpha by more than 4 of its standard errors (FAR's sd is at
  // most sqrt(alpha(1-alpha)/(n+2)), so se <= that / sqrt(R)), and must match
  // the Beta mean of the order statistic counted by hand. On the old code (the
  // type-7 quantile, interpolated below the maximum when alpha < 1/n) the mean
  // FAR at n = 40, alpha = 0.01 is 1 - 39.61/41 = 0.034: far outside.
  const std::size_t reps = 4000;
  struct Case { std::size_t n; long long num, den; };
  for (const Case cs : {Case{40, 1, 100}, Case{120, 1, 100}, Case{200, 1, 100}, Case{30, 5, 100}}) {
    const double alpha = static_cast<double>(cs.num) / static_cast<double>(cs.den);
    double sum = 0.0, in_sample = 0.0;
    for (std::size_t r = 0; r < reps; ++r) {
      const auto x = uniforms(r, cs.n, 100 + cs.n);
      const auto t = null_threshold(x, alpha);
      sum += 1.0 - t.recommended;
      std::size_t above = 0;
      for (double v : x) above += v > t.recommended ? 1 : 0;
      in_sample += static_cast<double>(above) / static_cast<double>(cs.n);
      if (r == 0) {
        const std::size_t k = rank_by_hand(cs.n, cs.num, cs.den);
        if (k <= cs.n) {
          EXPECT_EQ(t.recommended_source, "order_statistic");
          EXPECT_TRUE(t.certified);
          EXPECT_EQ(t.rank, k);
          EXPECT_LE(static_cast<double>(above), alpha * static_cast<double>(cs.n) + 1e-12);  // in-sample
        } else {
          // n < 1/alpha - 1 and no GPD (too few exceedances): the true maximum, flagged.
          EXPECT_EQ(t.recommended_source, "sample_max");
          EXPECT_FALSE(t.certified);
          EXPECT_EQ(t.far_status, "not_certified");
          EXPECT_EQ(t.recommended, *std::max_element(x.begin(), x.end()));
          EXPECT_EQ(above, 0u);
          // Beta(1, n): E = 1/(n+1), c-quantile 1 - (1-c)^(1/n).
          EXPECT_DOUBLE_EQ(t.far.expected_far, 1.0 / static_cast<double>(cs.n + 1));
          EXPECT_NEAR(t.far.far_upper_bound, 1.0 - std::pow(0.05, 1.0 / static_cast<double>(cs.n)), 1e-12);
          EXPECT_EQ(t.n_for_expected, 99u);
          EXPECT_EQ(t.n_for_bound, 299u);
        }
      }
    }
    const double mean = sum / reps;
    const std::size_t k = std::min(rank_by_hand(cs.n, cs.num, cs.den), cs.n);
    const double beta_mean = static_cast<double>(cs.n + 1 - k) / static_cast<double>(cs.n + 1);
    const double se = std::sqrt(beta_mean * (1.0 - beta_mean) / static_cast<double>(cs.n + 2) / reps);
    std::printf("n %zu alpha %g: mean FAR %.5f (Beta mean %.5f, se %.5f), in-sample %.5f\n", cs.n, alpha, mean,
                beta_mean, se, in_sample / reps);
    EXPECT_NEAR(mean, beta_mean, 4.0 * se) << cs.n;
    if (rank_by_hand(cs.n, cs.num, cs.den) <= cs.n) {
      EXPECT_LE(mean, alpha + 4.0 * se) << cs.n;
      EXPECT_LE(in_sample / reps, alpha) << cs.n;
    }
  }
}

TEST(StatsThreshold, FarCertificateOfAnyThresholdByHand) {
  // Ten values 1..10; t = 7.5 leaves j = 7 at or below: in-sample 3/10, expected
  // 4/11, upper bound the 0.95 quantile of Beta(4, 7) = I^-1(0.95; 4, 7), checked
  // through the binomial identity P(Beta(a, b) <= p) = P(Bin(a+b-1, p) >= a).
  std::vector<double> x(10);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<double>(10 - i);
  const auto c = far_certificate(x, 7.5, 0.95);
  EXPECT_EQ(c.below, 7u);
  EXPECT_DOUBLE_EQ(c.in_sample_far, 0.3);
  EXPECT_DOUBLE_EQ(c.expected_far, 4.0 / 11.0);
  EXPECT_NEAR(1.0 - binomial_cdf(3, 10, c.far_upper_bound), 0.95, 1e-9);
  EXPECT_EQ(far_certificate(x, 0.5, 0.95).far_upper_bound, 1.0);
}

namespace {
/// GPD log-likelihood written out in the test (not the library's): the sum
/// of log[(1/s)(1 + xi y/s)^(-1/xi - 1)] over the support, -inf outside.
double ll_by_hand(const std::vector<double>& y, double xi, double s) {
  double l = 0.0;
  for (double v : y) {
    if (xi == 0.0) {  // the exponential limit
      l += -std::log(s) - v / s;
      continue;
    }
    const double z = 1.0 + xi * v / s;
    if (z < 0.0 || (z == 0.0 && xi != -1.0)) return -INFINITY;
    l += -std::log(s) + (xi == -1.0 ? 0.0 : (-1.0 / xi - 1.0) * std::log(z));
  }
  return l;
}
/// Profile of the likelihood over xi in [-1, 0.5]: for each xi on a grid the
/// best sigma by golden section on log sigma above the support's edge.
double profile_max_by_hand(const std::vector<double>& y, double* xi_at) {
  const double ymax = *std::max_element(y.begin(), y.end());
  double best = -INFINITY;
  for (int i = 0; i <= 300; ++i) {
    const double xi = -1.0 + 1.5 * i / 300.0;
    double a = std::log(xi < 0 ? -xi * ymax : 1e-3 * ymax) + (xi == -1.0 ? 0.0 : 1e-12), b = a + std::log(1e4);
    const double r = 0.5 * (std::sqrt(5.0) - 1.0);
    for (int it = 0; it < 200; ++it) {
      const double c = b - r * (b - a), d = a + r * (b - a);
      if (ll_by_hand(y, xi, std::exp(c)) >= ll_by_hand(y, xi, std::exp(d))) b = d; else a = c;
    }
    const double l = ll_by_hand(y, xi, std::exp(0.5 * (a + b)));
    if (l > best) { best = l; *xi_at = xi; }
  }
  return best;
}
}  // namespace

TEST(StatsGpd, ShapeBoundMinusOneIsTheConstrainedMaximum) {
  // Exceedances from a law whose shape lies below -1 (GPD xi = -1.3, sigma 1:
  // density rising to its end point): the likelihood over xi >= -1 is largest
  // on the edge xi = -1, where it is -k log sigma with sigma >= ymax, so the
  // constrained MLE is sigma = ymax exactly. The fit must reach the maximum of
  // an independent profile computed here (within the grid's resolution) and
  // -k log ymax; the old fit, on the theta profile's end, lay 0.05-0.42 below it.
  for (std::uint64_t rep : {0u, 1u, 2u, 3u, 4u}) {
    const auto u = uniforms(rep, 60, 40);
    std::vector<double> y(u.size());
    for (std::size_t i = 0; i < y.size(); ++i) y[i] = gpd_quantile(u[i], -1.3, 1.0);
    const double ymax = *std::max_element(y.begin(), y.end());
    const auto f = fit_gpd_exceedances(y);
    ASSERT_EQ(f.status, GpdStatus::ok);
    double xi_hand = 0.0;
    const double best = profile_max_by_hand(y, &xi_hand);
    EXPECT_EQ(xi_hand, -1.0) << rep;
    EXPECT_NEAR(best, -60.0 * std::log(ymax), 1e-9) << rep;
    EXPECT_GE(f.log_likelihood, best - 1e-9) << rep;
    EXPECT_DOUBLE_EQ(f.xi, -1.0) << rep;
    EXPECT_DOUBLE_EQ(f.sigma, ymax) << rep;
    EXPECT_TRUE(f.shape_at_bound);
  }
}
