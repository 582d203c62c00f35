#include "stats/threshold.hpp"

#include "stats/special.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace driveby::stats {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Short text of a probability in a message (0.95, not 0.950000).
std::string short_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

bool ThresholdOptions::IsValid(Problem* problem) const {
  return (confidence > 0.0 && confidence < 1.0) || fail(problem, "confidence", "must lie in (0, 1)");
}

std::size_t order_statistic_upper_rank(std::size_t n, double p, double confidence) {
  if (!(p > 0.0 && p < 1.0)) throw std::invalid_argument("order_statistic_upper_rank: p must lie in (0, 1)");
  if (!(confidence > 0.0 && confidence < 1.0))
    throw std::invalid_argument("order_statistic_upper_rank: confidence must lie in (0, 1)");
  const auto nn = static_cast<long long>(n);
  // P(Bin(n,p) < k) = P(Bin <= k-1), increasing in k.
  if (n == 0 || binomial_cdf(nn - 1, nn, p) < confidence) return 0;
  long long lo = 1, hi = nn;  // answer in [lo, hi]
  while (lo < hi) {
    const long long mid = lo + (hi - lo) / 2;
    if (binomial_cdf(mid - 1, nn, p) >= confidence) hi = mid; else lo = mid + 1;
  }
  return static_cast<std::size_t>(lo);
}

std::size_t min_n_for_upper_bound(double p, double confidence) {
  if (!(p > 0.0 && p < 1.0)) throw std::invalid_argument("min_n_for_upper_bound: p must lie in (0, 1)");
  if (!(confidence > 0.0 && confidence < 1.0))
    throw std::invalid_argument("min_n_for_upper_bound: confidence must lie in (0, 1)");
  // A bound exists iff P(Bin(n,p) <= n-1) = 1 - p^n >= confidence.
  double n = std::ceil(std::log1p(-confidence) / std::log(p));
  if (n < 1.0) n = 1.0;
  auto ok = [&](double m) { return -std::expm1(m * std::log(p)) >= confidence; };
  while (n > 1.0 && ok(n - 1.0)) n -= 1.0;
  while (!ok(n)) n += 1.0;
  return static_cast<std::size_t>(n);
}

EmpiricalThreshold empirical_threshold(std::span<const double> x, double alpha, const ThresholdOptions& o) {
  // alpha is an argument, not an option: checked before the options.
  if (!(alpha > 0.0 && alpha < 1.0))
    throw std::invalid_argument("threshold: false-alarm rate alpha must lie in (0, 1)");
  require_valid_phrase(o, "threshold");
  const auto s = sorted_copy(x, "threshold: null sample");
  EmpiricalThreshold t;
  t.n = s.size();
  t.alpha = alpha;
  t.confidence = o.confidence;
  const double p = 1.0 - alpha;
  t.quantile = quantile_sorted(s, p, o.quantile_type);
  t.min_n_for_bound = min_n_for_upper_bound(p, o.confidence);
  t.bound_rank = order_statistic_upper_rank(t.n, p, o.confidence);
  t.bound_available = t.bound_rank > 0;
  if (t.bound_available) {
    t.upper_bound = s[t.bound_rank - 1];
    t.bound_coverage = binomial_cdf(static_cast<long long>(t.bound_rank) - 1, static_cast<long long>(t.n), p);
  } else {
    t.upper_bound = kNaN;
    t.bound_coverage = kNaN;
    t.warnings.push_back("sample too small for a distribution-free " + short_number(o.confidence) +
                         " upper bound at alpha = " + short_number(alpha) + ": need n >= " +
                         std::to_string(t.min_n_for_bound) + ", have " + std::to_string(t.n));
  }
  return t;
}

std::size_t far_rank(std::size_t n, double alpha) {
  if (!(alpha > 0.0 && alpha < 1.0)) throw std::invalid_argument("far_rank: alpha must lie in (0, 1)");
  // m = floor(alpha (n+1)) null values may lie above the threshold in
  // expectation. alpha is typed in decimal (0.01 is not exact in binary): a
  // product within 1e-9 of an integer counts as that integer, so 0.01 x 100
  // gives m = 1, not 0.
  const double a = alpha * (static_cast<double>(n) + 1.0);
  const double m = std::floor(a * (1.0 + 1e-9));
  return n + 1 - static_cast<std::size_t>(std::min(m, static_cast<double>(n)));
}

std::size_t min_n_for_far(double alpha) {
  if (!(alpha > 0.0 && alpha < 1.0)) throw std::invalid_argument("min_n_for_far: alpha must lie in (0, 1)");
  auto n = static_cast<std::size_t>(std::max(0.0, std::floor(1.0 / alpha - 1.0) - 1.0));
  while (far_rank(n, alpha) > n) ++n;
  return n;
}

FarCertificate far_certificate(std::span<const double> x, double threshold, double confidence) {
  if (x.empty()) throw std::invalid_argument("far_certificate: empty null sample");
  if (!(confidence > 0.0 && confidence < 1.0)) throw std::invalid_argument("far_certificate: confidence must lie in (0, 1)");
  FarCertificate c;
  c.confidence = confidence;
  for (double v : x) c.below += v <= threshold ? 1 : 0;
  const double n = static_cast<double>(x.size()), j = static_cast<double>(c.below);
  c.in_sample_far = (n - j) / n;
  c.expected_far = (n + 1.0 - j) / (n + 1.0);
  c.far_upper_bound = c.below == 0 ? 1.0 : incomplete_beta_inverse(confidence, n + 1.0 - j, j);
  return c;
}

ThresholdReport null_threshold(std::span<const double> x, double alpha, const ThresholdOptions& o,
                               const GpdOptions& g) {
  ThresholdReport r;
  r.empirical = empirical_threshold(x, alpha, o);
  r.warnings = r.empirical.warnings;
  r.tail_fit = fit_gpd_tail(x, g);
  if (r.tail_fit.status == GpdStatus::ok && alpha < r.tail_fit.zeta) {
    r.tail = gpd_threshold(r.tail_fit, alpha, o.confidence);
    for (const auto& w : r.tail_fit.warnings) r.warnings.push_back("GPD: " + w);
  } else if (r.tail_fit.status != GpdStatus::ok) {
    r.warnings.push_back("GPD tail fit unavailable");
  }
  const std::size_t n = r.empirical.n;
  const std::size_t k = far_rank(n, alpha);
  r.n_for_expected = min_n_for_far(alpha);
  r.n_for_bound = r.empirical.min_n_for_bound;
  const auto s = sorted_copy(x, "threshold: null sample");
  if (k <= n) {
    r.recommended = s[k - 1];
    r.recommended_source = "order_statistic";
    r.rank = k;
    r.certified = true;
    r.far_status = "certified";
  } else if (r.tail) {
    r.recommended = r.tail->threshold;
    r.recommended_source = "gpd";
    r.far_status = "model_based";
  } else {
    r.recommended = s.back();
    r.recommended_source = "sample_max";
    r.rank = n;
    r.far_status = "not_certified";
  }
  r.far = far_certificate(x, r.recommended, o.confidence);
  // The GPD matters only where it sets the threshold.
  if (r.certified) r.warnings = r.empirical.warnings;
  if (!r.certified) {
    // One warning says it all: the order-statistic bound's own "sample too
    // small" is part of it.
    r.warnings.clear();
    char e[32];
    std::snprintf(e, sizeof e, "%.3g", 1.0 / static_cast<double>(n + 1));
    r.warnings.push_back(std::to_string(n) + " healthy values cannot certify FAR " + short_number(alpha) +
                         " (the sample maximum's expected FAR is 1/" + std::to_string(n + 1) + " = " + e + "); " +
                         (r.tail ? "the threshold is the GPD tail model's" : "the threshold is the sample maximum") +
                         "; certifying " + short_number(alpha) + " needs n >= " + std::to_string(r.n_for_expected) +
                         " (in expectation) or " + std::to_string(r.n_for_bound) + " (at confidence " +
                         short_number(o.confidence) + ")");
    if (r.tail)
      for (const auto& w : r.tail_fit.warnings) r.warnings.push_back("GPD: " + w);
  }
  return r;
}

}  // namespace driveby::stats
