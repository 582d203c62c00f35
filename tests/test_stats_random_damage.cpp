// Damage drawn per sample: the a-hat vs a fit (stats/ahat) on synthetic
// responses of known slope and scatter, and POD against the drawn
// severities of a random damage case (stats/random_damage) on hits of a
// known logistic model.
#include "stats/ahat.hpp"
#include "stats/random_damage.hpp"
#include "stats/special.hpp"

#include "kernels/random/streams.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

using namespace driveby::stats;
using driveby::random::Purpose;
using driveby::random::Stream;
using driveby::random::StreamId;

namespace {

struct Synthetic {
  std::vector<double> a, ahat;
};

/// a ~ U(0.05, 0.30); ln ahat = b0 + b1 ln a + curve (ln a - c)^2 + tau (1 + hetero (ln a - c)) z.
Synthetic simulate(double b0, double b1, double tau, std::size_t n, double curve = 0.0, double hetero = 0.0) {
  const Stream s(StreamId{77, Purpose::damage_state, 1, 2, 3});
  const double c = std::log(0.15);
  Synthetic d;
  for (std::size_t i = 0; i < n; ++i) {
    const double a = 0.05 + 0.25 * s.uniform_open(2 * i);
    const double x = std::log(a) - c;
    const double z = s.normal(4 * n + i);
    d.a.push_back(a);
    d.ahat.push_back(std::exp(b0 + b1 * std::log(a) + curve * x * x + tau * (1.0 + hetero * x) * z));
  }
  return d;
}

}  // namespace

TEST(StatsAhat, RecoversSlopeScatterAndA90) {
  // ln ahat = 1 + 2 ln a + N(0, 0.25^2); decision ahat_dec = 0.04:
  // mu = (ln 0.04 - 1)/2, sigma = 0.125, a90 = exp(mu + 1.2816 sigma).
  const double b0 = 1.0, b1 = 2.0, tau = 0.25, dec = 0.04;
  const Synthetic d = simulate(b0, b1, tau, 4000);
  const AhatFit f = fit_ahat(d.a, d.ahat, dec);
  ASSERT_TRUE(f.estimable());
  EXPECT_EQ(f.n, 4000u);
  // Each estimate within 4 of its own standard error (a two-sided normal event of 6e-5 per check).
  EXPECT_NEAR(f.b1, b1, 4.0 * std::sqrt(f.cov[4]));
  EXPECT_NEAR(f.b0, b0, 4.0 * std::sqrt(f.cov[0]));
  EXPECT_NEAR(f.tau, tau, 4.0 * std::sqrt(f.cov[8]));
  const double mu = (std::log(dec) - b0) / b1, sigma = tau / b1;
  const double a90 = std::exp(mu + normal_quantile(0.9) * sigma);
  EXPECT_NEAR(std::log(f.a_p), std::log(a90), 4.0 * f.se_log_a_p);
  EXPECT_GT(f.a_p_conf, f.a_p);
  EXPECT_NEAR(std::log(f.a_p_conf / f.a_p), normal_quantile(0.95) * f.se_log_a_p, 1e-12);
  // The delta-method standard error of ln a90 for this design, by hand:
  // Var(mu) + z^2 Var(sigma) + 2 z Cov, from Var(b) = tau^2 (X'X)^-1 and Var(tau) = tau^2 / 2n.
  EXPECT_GT(f.se_log_a_p, 0.0);
  EXPECT_LT(f.se_log_a_p, 0.05);
  EXPECT_NEAR(ahat_pod_at(f, f.a_p), 0.9, 1e-12);
  // The residual checks pass on a model that holds.
  EXPECT_GT(f.residuals.normality_p, 1e-3);
  EXPECT_GT(f.residuals.curvature_p, 1e-3);
  EXPECT_GT(f.residuals.variance_p, 1e-3);
  EXPECT_TRUE(f.warnings.empty());
  ASSERT_EQ(f.curve.size(), 101u);
  for (const auto& p : f.curve) {
    EXPECT_LE(p.lower, p.pod);
    EXPECT_GE(p.upper, p.pod);
  }
}

TEST(StatsAhat, ResidualChecksFlagCurvatureAndChangingScatter) {
  const AhatFit curved = fit_ahat(simulate(1.0, 2.0, 0.1, 4000, 1.5).a, simulate(1.0, 2.0, 0.1, 4000, 1.5).ahat, 0.04);
  EXPECT_LT(curved.residuals.curvature_p, 1e-6);
  EXPECT_FALSE(curved.warnings.empty());
  const Synthetic h = simulate(1.0, 2.0, 0.2, 4000, 0.0, 1.2);
  const AhatFit hetero = fit_ahat(h.a, h.ahat, 0.04);
  EXPECT_LT(hetero.residuals.variance_p, 1e-6);
  EXPECT_GT(hetero.residuals.variance_ratio, 1.0);
  EXPECT_FALSE(hetero.warnings.empty());
}

TEST(StatsAhat, LeavesOutNonPositiveResponsesAndRefusesBadInput) {
  Synthetic d = simulate(1.0, 2.0, 0.25, 200);
  d.ahat[0] = 0.0;
  d.ahat[1] = -1.0;
  const AhatFit f = fit_ahat(d.a, d.ahat, 0.04);
  EXPECT_EQ(f.left_out, 2u);
  EXPECT_EQ(f.n, 198u);
  EXPECT_THROW(fit_ahat(d.a, d.ahat, 0.0), std::invalid_argument);
  const std::vector<double> one{0.1, 0.1, 0.1}, r{1.0, 2.0, 3.0};
  EXPECT_EQ(fit_ahat(one, r, 1.0).status, AhatStatus::single_severity);
  const std::vector<double> a{0.1, 0.2, 0.3}, down{3.0, 2.0, 1.0};
  EXPECT_EQ(fit_ahat(a, down, 1.0).status, AhatStatus::nonpositive_slope);
}

namespace {

/// Least squares of ln ahat on ln a by hand (sums), for the checks below.
struct HandFit {
  double b0, b1, tau, sxx, xm, sse, lo, hi;
};
HandFit by_hand(const std::vector<double>& a, const std::vector<double>& ahat) {
  HandFit h{};
  const double n = static_cast<double>(a.size());
  double sx = 0, sy = 0;
  h.lo = a[0];
  h.hi = a[0];
  for (std::size_t i = 0; i < a.size(); ++i) {
    sx += std::log(a[i]);
    sy += std::log(ahat[i]);
    h.lo = std::min(h.lo, a[i]);
    h.hi = std::max(h.hi, a[i]);
  }
  h.xm = sx / n;
  const double ym = sy / n;
  double sxy = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double dx = std::log(a[i]) - h.xm;
    h.sxx += dx * dx;
    sxy += dx * (std::log(ahat[i]) - ym);
  }
  h.b1 = sxy / h.sxx;
  h.b0 = ym - h.b1 * h.xm;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double e = std::log(ahat[i]) - h.b0 - h.b1 * std::log(a[i]);
    h.sse += e * e;
  }
  h.tau = std::sqrt(h.sse / n);
  return h;
}

double phi(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

}  // namespace

// a90 and a90/95 are reported only inside the severities fitted and with a
// significant slope (the hit/miss POD's rule and vocabulary, PodApStatus).
TEST(StatsAhat, ReportsA90InsideTheData) {
  // ln ahat = 1 + 2 ln a + N(0, 0.25^2), ahat_dec = 0.04: a90 ~ 0.142 inside U(0.05, 0.30).
  const Synthetic d = simulate(1.0, 2.0, 0.25, 200);
  const AhatFit f = fit_ahat(d.a, d.ahat, 0.04);
  ASSERT_TRUE(f.estimable());
  const HandFit h = by_hand(d.a, d.ahat);
  const double mu = (std::log(0.04) - h.b0) / h.b1, sigma = h.tau / h.b1;
  const double a90 = std::exp(mu + normal_quantile(0.9) * sigma);
  EXPECT_NEAR(f.a_p, a90, 1e-12 * a90);
  EXPECT_DOUBLE_EQ(f.severity_min, h.lo);
  EXPECT_DOUBLE_EQ(f.severity_max, h.hi);
  ASSERT_GT(a90, h.lo);
  ASSERT_LT(f.a_p_conf, h.hi);  // the design puts both inside
  EXPECT_EQ(f.a_p_status, PodApStatus::ok);
  EXPECT_LT(f.slope_p_value, 1e-10);
  const AhatReported r = ahat_reported(f);
  EXPECT_EQ(r.a_p, f.a_p);
  EXPECT_EQ(r.a_p_conf, f.a_p_conf);
}

TEST(StatsAhat, MasksA90BeyondTheData) {
  // The same responses against ahat_dec = 1: mu = (0 - 1)/2, a90 ~ 0.71, far above the 0.30 drawn.
  const Synthetic d = simulate(1.0, 2.0, 0.25, 200);
  const AhatFit f = fit_ahat(d.a, d.ahat, 1.0);
  ASSERT_TRUE(f.estimable());
  const HandFit h = by_hand(d.a, d.ahat);
  const double mu = -h.b0 / h.b1, sigma = h.tau / h.b1;
  ASSERT_GT(std::exp(mu + normal_quantile(0.9) * sigma), 2.0 * h.hi);
  EXPECT_EQ(f.a_p_status, PodApStatus::a_p_above_data);
  EXPECT_STREQ(to_string(f.a_p_status), "a90_above_data");
  const AhatReported r = ahat_reported(f);
  EXPECT_TRUE(std::isnan(r.a_p));
  EXPECT_TRUE(std::isnan(r.a_p_conf));
  // What the data do say: the model's POD at the largest severity fitted.
  EXPECT_NEAR(f.pod_at_max, phi((std::log(h.hi) - mu) / sigma), 1e-12);
  EXPECT_LT(f.pod_at_max_lower, f.pod_at_max);
  EXPECT_LT(f.pod_at_max, 0.9);
  // And below: ahat_dec so small that POD is above 0.9 at the smallest severity.
  const AhatFit low = fit_ahat(d.a, d.ahat, 1e-4);
  EXPECT_EQ(low.a_p_status, PodApStatus::a_p_below_data);
  EXPECT_TRUE(std::isnan(ahat_reported(low).a_p));
}

TEST(StatsAhat, MasksA90WhenTheSlopeIsNotSignificant) {
  // Four points, b1 = 0.088 > 0 but t = 0.19 on 2 df: P(T > t) = 1/2 - t / (2 sqrt(2 + t^2)) (closed form, 2 df).
  const std::vector<double> a{0.10, 0.15, 0.20, 0.25}, ahat{1.0, 0.7, 1.3, 0.9};
  const AhatFit f = fit_ahat(a, ahat, 0.8);
  ASSERT_TRUE(f.estimable());
  const HandFit h = by_hand(a, ahat);
  ASSERT_GT(h.b1, 0.0);
  const double t = h.b1 / std::sqrt(h.sse / 2.0 / h.sxx);
  EXPECT_NEAR(f.slope_p_value, 0.5 - t / (2.0 * std::sqrt(2.0 + t * t)), 1e-12);
  EXPECT_GT(f.slope_p_value, 0.05);
  EXPECT_EQ(f.a_p_status, PodApStatus::slope_not_significant);
  EXPECT_TRUE(std::isnan(ahat_reported(f).a_p));
  EXPECT_TRUE(std::isnan(ahat_reported(f).a_p_conf));
  // Three points: 1 df, P(T > t) = 1/2 - atan(t)/pi (Cauchy).
  const std::vector<double> a3{0.10, 0.20, 0.30}, y3{1.0, 1.5, 1.2};
  const AhatFit f3 = fit_ahat(a3, y3, 1.0);
  const HandFit h3 = by_hand(a3, y3);
  const double t3 = h3.b1 / std::sqrt(h3.sse / 1.0 / h3.sxx);
  EXPECT_NEAR(f3.slope_p_value, 0.5 - std::atan(t3) / std::acos(-1.0), 1e-12);
  // No estimate, no a90 status of its own.
  const std::vector<double> down{3.0, 2.0, 1.0};
  EXPECT_EQ(fit_ahat(a3, down, 1.0).a_p_status, PodApStatus::no_fit);
}

TEST(StatsRandomDamage, PodFromDrawnSeveritiesMatchesKnownLogisticModel) {
  // Scenario 0 healthy (DI uniform in (0, 1): the 1 % threshold lies near
  // 0.99), scenario 1 a random case whose records drew a ~ U(0.05, 0.30)
  // and are hits (DI 5) with probability logistic(6 + 3 ln a), else 0.5.
  const double b0 = 6.0, b1 = 3.0;
  const Stream s(StreamId{91, Purpose::damage_state, 0, 0, 0});
  AnalysisInput in;
  in.scenarios = {{0, 0.0}, {0, 0.3, 22.5}};
  in.conditions = 1;
  std::vector<double> severity, position;
  for (std::size_t i = 0; i < 2000; ++i) {
    in.records.push_back({0, i, s.uniform_open(i), 22.5});
    severity.push_back(std::nan(""));
    position.push_back(std::nan(""));
  }
  const std::size_t n = 3000;
  for (std::size_t i = 0; i < n; ++i) {
    const double a = 0.05 + 0.25 * s.uniform_open(10000 + 3 * i);
    const double x = 4.5 + 36.0 * s.uniform_open(10000 + 3 * i + 1);
    const bool hit = s.uniform_open(10000 + 3 * i + 2) < 1.0 / (1.0 + std::exp(-(b0 + b1 * std::log(a))));
    in.records.push_back({1, i, hit ? 5.0 : 0.5, x + (hit ? 0.5 : -10.0)});
    severity.push_back(a);
    position.push_back(x);
  }
  std::vector<double> fx, fdi;
  for (const auto& r : in.records) {
    fx.push_back(r.peak_position);
    fdi.push_back(r.di);
  }
  in.frames = 1;
  in.frame_position = fx;
  in.frame_di = fdi;
  AnalysisOptions o;
  o.bootstrap_replicates = 0;
  o.tolerance = 1.0;
  const AnalysisResult res = analyze(in, o);
  const auto groups = analyze_random_damage(in, res, severity, position, o);
  ASSERT_EQ(groups.size(), 1u);
  const RandomDamageGroup& g = groups.front();
  EXPECT_EQ(g.records.size(), n);
  ASSERT_TRUE(g.pod.has_value());
  const PodFit& f = *g.pod;
  ASSERT_TRUE(f.estimable());
  EXPECT_EQ(f.n, n);
  EXPECT_NEAR(f.beta1, b1, 4.0 * std::sqrt(f.cov[3]));
  EXPECT_NEAR(f.beta0, b0, 4.0 * std::sqrt(f.cov[0]));
  const double a90 = std::exp((std::log(9.0) - b0) / b1);
  EXPECT_NEAR(std::log(f.a_p), std::log(a90), 4.0 * f.se_log_a_p);
  EXPECT_GT(f.a_p_conf, f.a_p);
  // Localisation: hits peak 0.5 m right of the drawn position, misses 10 m left.
  ASSERT_TRUE(g.localisation.has_value());
  EXPECT_EQ(g.localisation->n, n);
  ASSERT_EQ(g.bins.size(), 6u);
  std::size_t total = 0;
  for (const auto& b : g.bins) {
    total += b.n;
    EXPECT_LT(b.lo, b.hi);
  }
  EXPECT_EQ(total, n);
  EXPECT_NEAR(g.localisation->within_tolerance.estimate, static_cast<double>(f.n_hits) / static_cast<double>(n), 1e-12);
  // Severity bands: five equal bands over the drawn range, hits counted
  // here by hand from the records, and the detection rate near the model's
  // mean POD over each band (3000 records: ~600 a band, sd of a rate <= 0.02).
  ASSERT_EQ(g.bands.size(), 5u);
  const double lo_a = *std::min_element(severity.begin() + 2000, severity.end());
  const double hi_a = *std::max_element(severity.begin() + 2000, severity.end());
  std::size_t banded = 0;
  for (std::size_t b = 0; b < 5; ++b) {
    const SeverityBand& band = g.bands[b];
    ASSERT_TRUE(band.detection.has_value());
    std::size_t count = 0, hits = 0;
    double mean_pod = 0;
    for (std::size_t i = 2000; i < in.records.size(); ++i) {
      const std::size_t at = std::min<std::size_t>(4, static_cast<std::size_t>((severity[i] - lo_a) / ((hi_a - lo_a) / 5)));
      if (at != b) continue;
      ++count;
      if (in.records[i].di > g.threshold) ++hits;
      mean_pod += 1.0 / (1.0 + std::exp(-(b0 + b1 * std::log(severity[i]))));
    }
    EXPECT_EQ(band.detection->trials, count);
    EXPECT_EQ(band.detection->successes, hits);
    EXPECT_NEAR(band.detection->estimate, mean_pod / static_cast<double>(count), 0.06) << "band " << b;
    EXPECT_LE(band.detection->exact_lower, band.detection->estimate);
    banded += count;
  }
  EXPECT_EQ(banded, n);
  EXPECT_LT(g.bands.front().detection->estimate, g.bands.back().detection->estimate);
}
