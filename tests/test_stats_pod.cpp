// Hit/miss POD versus severity: logistic and probit maximum likelihood, a90, a90/95.
#include "stats/pod.hpp"
#include "stats/records.hpp"
#include "stats/special.hpp"

#include "kernels/random/streams.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>
#include <cstdio>
#include <stdexcept>
#include <vector>

using namespace driveby::stats;
using driveby::random::Purpose;
using driveby::random::Stream;
using driveby::random::StreamId;

namespace {
// n hit/miss trials, severity log-uniform on [0.2, 5], POD = F(b0 + b1 log a).
std::vector<HitMiss> simulate(PodLink link, double b0, double b1, std::size_t n, std::uint64_t rep) {
  const Stream s(StreamId{555, Purpose::damage_state, static_cast<std::uint64_t>(link), rep, 0});
  std::vector<HitMiss> d(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double x = std::log(0.2) + (std::log(5.0) - std::log(0.2)) * s.uniform_open(2 * i);
    const double eta = b0 + b1 * x;
    const double p = link == PodLink::logit ? 1.0 / (1.0 + std::exp(-eta)) : normal_cdf(eta);
    d[i] = {std::exp(x), s.uniform_open(2 * i + 1) < p};
  }
  return d;
}
}  // namespace

TEST(StatsPod, LogisticRecoversParameters) {
  // True b0 = 0.3, b1 = 2 (mu = -0.15, sigma = 0.5 on log a); a90 = exp((log 9 - 0.3)/2) = 2.586.
  // n = 2000. Each estimate within 3.5 of its own (observed-information) SE: a two-sided
  // normal event of probability 4.7e-4 per check.
  const double b0 = 0.3, b1 = 2.0;
  const auto d = simulate(PodLink::logit, b0, b1, 2000, 0);
  const auto f = fit_pod(d);
  ASSERT_EQ(f.status, PodStatus::ok) << to_string(f.status);
  const double se0 = std::sqrt(f.cov[0]), se1 = std::sqrt(f.cov[3]);
  EXPECT_NEAR(f.beta0, b0, 3.5 * se0);
  EXPECT_NEAR(f.beta1, b1, 3.5 * se1);
  EXPECT_GT(se1, 0.0);
  EXPECT_LT(se1, 0.3);  // Fisher information: se(b1) ~ 0.1 at this design
  const double a90 = std::exp((std::log(9.0) - b0) / b1);
  EXPECT_NEAR(std::log(f.a_p), std::log(a90), 3.5 * f.se_log_a_p);
  EXPECT_GE(f.a_p_conf, f.a_p);
  EXPECT_GE(f.a_p_conf_band, f.a_p);
  // The two a90/95 constructions are asymptotically equivalent: close at n = 2000.
  EXPECT_NEAR(std::log(f.a_p_conf_band), std::log(f.a_p_conf), 0.05);
  EXPECT_NEAR(pod_at(f, f.a_p), 0.9, 1e-12);
  EXPECT_NEAR(f.mu, -f.beta0 / f.beta1, 1e-15);
  // Curve: band brackets the estimate; the lower bound crosses 0.9 at a_p_conf_band.
  ASSERT_EQ(f.curve.size(), 101u);
  for (const auto& c : f.curve) {
    EXPECT_LE(c.lower, c.pod);
    EXPECT_GE(c.upper, c.pod);
  }
}

TEST(StatsPod, ProbitRecoversParameters) {
  const double b0 = -0.2, b1 = 1.5;
  const auto d = simulate(PodLink::probit, b0, b1, 2000, 1);
  const auto f = fit_pod(d, {.link = PodLink::probit});
  ASSERT_EQ(f.status, PodStatus::ok) << to_string(f.status);
  EXPECT_NEAR(f.beta0, b0, 3.5 * std::sqrt(f.cov[0]));
  EXPECT_NEAR(f.beta1, b1, 3.5 * std::sqrt(f.cov[3]));
  const double a90 = std::exp((normal_quantile(0.9) - b0) / b1);
  EXPECT_NEAR(std::log(f.a_p), std::log(a90), 3.5 * f.se_log_a_p);
  EXPECT_GE(f.a_p_conf, f.a_p);
  EXPECT_GE(f.a_p_conf_band, f.a_p);
}

TEST(StatsPod, A9095CoversTrueA90) {
  // 200 seeded studies of n = 400: a90/95 >= true a90 in ~95 % (one-sided Wald bound on
  // log a90). Binomial sd 0.015: window [0.90, 0.99] is [-3.2, +2.6] sd; the delta method
  // at n = 400 is close to nominal.
  const double b0 = 0.3, b1 = 2.0, a90 = std::exp((std::log(9.0) - b0) / b1);
  int covered = 0, ordered = 0;
  for (int r = 0; r < 200; ++r) {
    const auto f = fit_pod(simulate(PodLink::logit, b0, b1, 400, 100 + r));
    ASSERT_EQ(f.status, PodStatus::ok);
    covered += f.a_p_conf >= a90 ? 1 : 0;
    ordered += f.a_p_conf >= f.a_p ? 1 : 0;
  }
  std::printf("a90/95 coverage %.3f\n", covered / 200.0);
  EXPECT_EQ(ordered, 200);
  EXPECT_GE(covered / 200.0, 0.90);
  EXPECT_LE(covered / 200.0, 0.99);
}

TEST(StatsPod, SeparationAndDegenerateDataAreReported) {
  std::vector<HitMiss> d{{0.1, false}, {0.2, false}, {0.3, false}, {0.5, true}, {0.8, true}};
  auto f = fit_pod(d);
  EXPECT_EQ(f.status, PodStatus::complete_separation);
  EXPECT_FALSE(f.estimable());
  EXPECT_NEAR(f.separation_severity, std::exp(0.5 * (std::log(0.3) + std::log(0.5))), 1e-12);
  EXPECT_TRUE(std::isnan(f.a_p));
  d.push_back({0.3, true});  // hits and misses meet at 0.3 only
  EXPECT_EQ(fit_pod(d).status, PodStatus::quasi_separation);
  d.push_back({0.8, false});  // now overlapping: estimable
  EXPECT_EQ(fit_pod(d).status, PodStatus::ok);
  EXPECT_EQ(fit_pod(std::vector<HitMiss>{{1, true}, {2, true}}).status, PodStatus::no_variation);
  EXPECT_EQ(fit_pod(std::vector<HitMiss>{{1, true}, {1, false}}).status, PodStatus::single_severity);
  // Decreasing POD.
  std::vector<HitMiss> dec{{0.1, true}, {0.2, true}, {0.3, false}, {0.4, true}, {0.5, false}, {0.6, false}};
  EXPECT_EQ(fit_pod(dec).status, PodStatus::nonpositive_slope);
}

TEST(StatsPod, BadInputThrows) {
  EXPECT_THROW(fit_pod(std::vector<HitMiss>{}), std::invalid_argument);
  EXPECT_THROW(fit_pod(std::vector<HitMiss>{{0.0, true}, {1.0, false}}), std::invalid_argument);
  EXPECT_THROW(fit_pod(std::vector<HitMiss>{{-1.0, true}, {1.0, false}}), std::invalid_argument);
  const std::vector<HitMiss> ok{{1.0, true}, {2.0, false}};
  EXPECT_THROW(fit_pod(ok, {.pod_level = 1.0}), std::invalid_argument);
  EXPECT_THROW(fit_pod(ok, {.confidence = 0.0}), std::invalid_argument);
  try {
    fit_pod(std::vector<HitMiss>{{0.0, true}});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("severity"), std::string::npos);
  }
  const std::vector<double> sev{1, 2}, di{0.5};
  EXPECT_THROW(fit_pod(sev, di, 0.1), std::invalid_argument);
}


// ---------------------------------------------------------------- what a fit supports
namespace {
/// Severity groups (severity, trials, hits) as hit/miss data.
std::vector<HitMiss> groups(const std::vector<std::array<double, 3>>& g) {
  std::vector<HitMiss> d;
  for (const auto& [a, n, h] : g)
    for (int i = 0; i < static_cast<int>(n); ++i) d.push_back({a, i < static_cast<int>(h)});
  return d;
}
/// Written in the test: F of each link, and the log-likelihood.
double cdf_by_hand(PodLink l, double eta) {
  if (l == PodLink::logit) return 1.0 / (1.0 + std::exp(-eta));
  if (l == PodLink::probit) return 0.5 * std::erfc(-eta / std::sqrt(2.0));
  return 1.0 - std::exp(-std::exp(eta));
}
double quantile_by_hand(PodLink l, double p) {
  if (l == PodLink::logit) return std::log(p / (1 - p));
  if (l == PodLink::probit) {  // bisection on the erfc form
    double lo = -10, hi = 10;
    for (int i = 0; i < 200; ++i) ((cdf_by_hand(l, 0.5 * (lo + hi)) < p) ? lo : hi) = 0.5 * (lo + hi);
    return 0.5 * (lo + hi);
  }
  return std::log(-std::log(1 - p));
}
double ll_by_hand(PodLink l, const std::vector<HitMiss>& d, double b0, double b1) {
  double s = 0;
  for (const auto& h : d) {
    const double p = cdf_by_hand(l, b0 + b1 * std::log(h.severity));
    s += h.hit ? std::log(p) : std::log1p(-p);
  }
  return s;
}
double golden(const std::function<double(double)>& f, double a, double b) {
  const double r = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - r * (b - a), e = a + r * (b - a), fc = f(c), fe = f(e);
  for (int i = 0; i < 90; ++i) {
    if (fc >= fe) {
      b = e; e = c; fe = fc; c = b - r * (b - a); fc = f(c);
    } else {
      a = c; c = e; fc = fe; e = a + r * (b - a); fe = f(e);
    }
  }
  return 0.5 * (a + b);
}
/// The profile over log a90 = t (beta0 = F^-1(0.9) - beta1 t, best beta1 by golden section), its
/// maximum, and the likelihood-ratio bound: the t > argmax where the deviance reaches z_0.95^2.
double lr_bound_by_hand(PodLink l, const std::vector<HitMiss>& d, double b1_scale, double t_guess) {
  const double zp = quantile_by_hand(l, 0.9);
  auto prof = [&](double t) {
    auto f = [&](double b1) { return ll_by_hand(l, d, zp - b1 * t, b1); };
    return f(golden(f, 0.0, 20.0 * b1_scale));
  };
  const double that = golden(prof, t_guess - 2.0, t_guess + 2.0), lmax = prof(that);
  const double crit = 1.6448536269514722 * 1.6448536269514722;
  double lo = that, hi = that + 0.5;
  while (2 * (lmax - prof(hi)) < crit) hi += 0.5;
  for (int i = 0; i < 100; ++i) ((2 * (lmax - prof(0.5 * (lo + hi))) < crit) ? lo : hi) = 0.5 * (lo + hi);
  return std::exp(0.5 * (lo + hi));
}
}  // namespace

TEST(StatsPod, LikelihoodRatioBoundMatchesAProfileComputedHere) {
  // Eight severities 0.05..0.5, 30 trials each, rising hit counts; for every link the
  // library's LR a90/95 equals the bound from the test's own profile likelihood
  // (to the golden sections' resolution, 1e-6 on log a), lies above the Wald-free
  // point estimate, and differs from the Wald bound (they are different constructions).
  const auto d = groups({{0.05, 30, 1}, {0.1, 30, 5}, {0.15, 30, 12}, {0.2, 30, 19}, {0.25, 30, 25}, {0.3, 30, 27},
                         {0.4, 30, 29}, {0.5, 30, 29}});
  for (PodLink l : {PodLink::logit, PodLink::probit, PodLink::cloglog}) {
    const auto f = fit_pod(d, {.link = l});
    ASSERT_EQ(f.status, PodStatus::ok) << to_string(l);
    // The MLE: the test's likelihood does not rise along either coordinate.
    for (double e : {-1e-4, 1e-4}) {
      EXPECT_LE(ll_by_hand(l, d, f.beta0 + e, f.beta1), f.log_likelihood + 1e-9) << to_string(l);
      EXPECT_LE(ll_by_hand(l, d, f.beta0, f.beta1 + e), f.log_likelihood + 1e-9) << to_string(l);
    }
    EXPECT_NEAR(ll_by_hand(l, d, f.beta0, f.beta1), f.log_likelihood, 1e-9);
    const double lr = lr_bound_by_hand(l, d, f.beta1, std::log(f.a_p));
    std::printf("%s: a90 %.5f, a90/95 LR %.5f (by hand %.5f), Wald %.5f\n", to_string(l), f.a_p, f.a_p_conf_lr, lr,
                f.a_p_conf);
    EXPECT_NEAR(std::log(f.a_p_conf_lr), std::log(lr), 1e-6) << to_string(l);
    EXPECT_GT(f.a_p_conf_lr, f.a_p);
    EXPECT_NEAR(cdf_by_hand(l, f.beta0 + f.beta1 * std::log(f.a_p)), 0.9, 1e-12);
    EXPECT_EQ(f.a_p_status, PodApStatus::ok) << to_string(f.a_p_status);
    const auto rep = pod_reported(f);
    EXPECT_EQ(rep.a_p, f.a_p);
    EXPECT_EQ(rep.a_p_conf_lr, f.a_p_conf_lr);
  }
}

TEST(StatsPod, StatusesSayWhatTheDataSupport) {
  // Two severities: the two-parameter model fits both hit rates exactly, so the
  // MLE, its log-likelihood and the intercept-only one are closed forms.
  auto closed = [](double n1, double h1, double n2, double h2) {
    auto term = [](double n, double h) { return h * std::log(h / n) + (n - h) * std::log1p(-h / n); };
    return std::pair{term(n1, h1) + term(n2, h2), term(n1 + n2, h1 + h2)};
  };
  {  // Hit rates 0.2 and 0.6 at 0.1 and 0.2: logit(0.9) is reached at 0.4 (twice the largest severity).
    const auto f = fit_pod(groups({{0.1, 40, 8}, {0.2, 40, 24}}));
    ASSERT_EQ(f.status, PodStatus::ok);
    const auto [lhat, l0] = closed(40, 8, 40, 24);
    EXPECT_NEAR(f.log_likelihood, lhat, 1e-9);
    EXPECT_NEAR(f.log_likelihood_null, l0, 1e-9);
    EXPECT_NEAR(f.slope_p_value, 0.5 * std::erfc(std::sqrt(2 * (lhat - l0)) / std::sqrt(2.0)), 1e-12);
    EXPECT_NEAR(f.a_p, 0.4, 1e-8);
    EXPECT_EQ(f.a_p_status, PodApStatus::a_p_above_data);
    EXPECT_STREQ(to_string(f.a_p_status), "a90_above_data");
    const auto rep = pod_reported(f);
    EXPECT_TRUE(std::isnan(rep.a_p) && std::isnan(rep.a_p_conf_lr) && std::isnan(rep.a_p_conf_wald));
  }
  {  // 5/20 and 6/20: the slope is far from significant (deviance 0.13 < 1.645^2).
    const auto f = fit_pod(groups({{0.1, 20, 5}, {0.25, 20, 6}}));
    ASSERT_EQ(f.status, PodStatus::ok);
    const auto [lhat, l0] = closed(20, 5, 20, 6);
    EXPECT_LT(2 * (lhat - l0), 1.645 * 1.645);
    EXPECT_EQ(f.a_p_status, PodApStatus::slope_not_significant);
    EXPECT_TRUE(std::isnan(f.a_p_conf_lr));  // the profile never reaches the critical deviance
    EXPECT_TRUE(std::isnan(pod_reported(f).a_p));
  }
  {  // 0.5 and 0.95: a90 = exp(log 0.1 + logit(0.9)/((logit(0.95) - 0)/log 2)) inside, its bound beyond 0.2.
    const auto f = fit_pod(groups({{0.1, 40, 20}, {0.2, 40, 38}}));
    ASSERT_EQ(f.status, PodStatus::ok);
    const double a90 = std::exp(std::log(0.1) + std::log(9.0) * std::log(2.0) / std::log(19.0));
    EXPECT_NEAR(f.a_p, a90, 1e-8);
    EXPECT_GT(f.a_p_conf_lr, 0.2);
    EXPECT_EQ(f.a_p_status, PodApStatus::bound_above_data);
    const auto rep = pod_reported(f);
    EXPECT_NEAR(rep.a_p, a90, 1e-8);
    EXPECT_TRUE(std::isnan(rep.a_p_conf_lr));
  }
  {  // No variation and separation: no estimate at all.
    const auto none = fit_pod(groups({{0.1, 10, 0}, {0.2, 10, 0}}));
    EXPECT_EQ(none.status, PodStatus::no_variation);
    EXPECT_TRUE(std::isnan(pod_reported(none).a_p));
    const auto sep = fit_pod(groups({{0.1, 10, 0}, {0.2, 10, 10}}));
    EXPECT_EQ(sep.status, PodStatus::complete_separation);
    EXPECT_TRUE(std::isnan(pod_reported(sep).a_p));
    EXPECT_NEAR(sep.separation_severity, std::sqrt(0.02), 1e-15);
  }
  PodLink l = PodLink::logit;
  EXPECT_TRUE(parse_pod_link("cloglog", &l));
  EXPECT_EQ(l, PodLink::cloglog);
  EXPECT_FALSE(parse_pod_link("loglog", &l));
}
