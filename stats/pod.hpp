#pragma once
// Hit/miss probability of detection versus damage severity (MIL-HDBK-1823A, ch. 3 / App. G):
// POD(a) = F(beta0 + beta1 log a), F logistic, standard normal or complementary
// log-log (1 - exp(-exp(eta))), fitted by maximum likelihood.
#include "kernels/common/problem.hpp"
#include <array>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace driveby::stats {

struct HitMiss {
  double severity = 0.0;  ///< damage size a > 0 (any unit; the fit uses log a)
  bool hit = false;
};

enum class PodLink { logit, probit, cloglog };

const char* to_string(PodLink link);
/// The link of a name (logit, probit, cloglog); false when unknown.
bool parse_pod_link(const std::string& name, PodLink* link);

struct PodOptions {
  PodLink link = PodLink::logit;
  double pod_level = 0.9;     ///< p of a_p (0.9 gives a90)
  double confidence = 0.95;   ///< one-sided level of a_p/conf (0.95 gives a90/95)
  int max_iterations = 100;
  double tolerance = 1e-10;   ///< convergence on the Newton step (max |delta beta|)
  std::size_t curve_points = 101;
  /// Curve severity range; both 0: the range of the data. Log-spaced.
  double curve_min = 0.0, curve_max = 0.0;
  bool IsValid(Problem* problem = nullptr) const;
};

enum class PodStatus {
  ok,
  no_variation,         ///< all hits or all misses: nothing to fit
  single_severity,      ///< fewer than 2 distinct severities
  complete_separation,  ///< a severity cut splits hits from misses: MLE does not exist
  quasi_separation,     ///< hits and misses overlap at one severity only: MLE does not exist
  not_converged,
  nonpositive_slope,    ///< fitted POD does not increase with severity: a_p undefined
};

const char* to_string(PodStatus s);

/// What a fit supports about a_p within the severities studied [min, max]
/// (docs/statistics.md): a number is only reported inside the data.
enum class PodApStatus {
  ok,                     ///< a_p and its likelihood-ratio bound a_p/conf both inside [min, max]
  bound_above_data,       ///< a_p inside, a_p/conf above the largest severity studied
  a_p_above_data,         ///< POD pod_level not reached within the severities studied
  a_p_below_data,         ///< POD above pod_level already at the smallest severity studied
  slope_not_significant,  ///< likelihood-ratio test of beta1 = 0 not rejected at 1 - confidence
  no_fit,                 ///< the fit itself has no estimate (PodFit::status)
};
const char* to_string(PodApStatus s);

struct PodCurvePoint {
  double severity = 0.0;
  double pod = 0.0;
  double lower = 0.0;  ///< one-sided lower confidence bound (level `confidence`), pointwise
  double upper = 0.0;  ///< one-sided upper confidence bound, pointwise
};

struct PodFit {
  PodStatus status = PodStatus::ok;
  PodLink link = PodLink::logit;
  std::size_t n = 0, n_hits = 0;
  double beta0 = 0.0, beta1 = 0.0;  ///< linear predictor beta0 + beta1 log a
  std::array<double, 4> cov{};      ///< inverse observed information, (beta0, beta1), row major
  double mu = 0.0, sigma = 0.0;     ///< 1823A parameters: POD = F((log a - mu)/sigma)
  double log_likelihood = 0.0;
  int iterations = 0;
  double pod_level = 0.0, confidence = 0.0;
  double a_p = 0.0;         ///< a90: POD(a_p) = pod_level
  double se_log_a_p = 0.0;  ///< delta-method standard error of log a_p
  double a_p_conf = 0.0;    ///< a90/95: exp(log a_p + z_conf se_log_a_p) (Wald / delta method)
  /// a90/95 by the likelihood ratio (MIL-HDBK-1823A's method): the largest log a_p
  /// whose profile deviance 2 (l_max - l_p(log a_p)) stays <= z_conf^2; NaN when
  /// the slope is not significant (the profile never reaches it: the bound is infinite).
  double a_p_conf_lr = 0.0;
  double log_likelihood_null = 0.0;  ///< intercept only (beta1 = 0)
  /// One-sided likelihood-ratio p-value of beta1 <= 0 (from the signed root of the deviance).
  double slope_p_value = 0.0;
  double severity_min = 0.0, severity_max = 0.0;  ///< range of the data
  PodApStatus a_p_status = PodApStatus::no_fit;
  /// Where the pointwise lower bound of the POD curve reaches pod_level (Fieller-type bound);
  /// NaN when the slope is not significant at `confidence` (band never reaches the level).
  double a_p_conf_band = 0.0;
  double separation_severity = 0.0;  ///< for separation: the boundary severity (else NaN)
  std::vector<PodCurvePoint> curve;
  std::vector<std::string> warnings;
  bool estimable() const { return status == PodStatus::ok; }
};

/// Throws std::invalid_argument for empty data, severity <= 0 or non-finite, or bad options.
PodFit fit_pod(std::span<const HitMiss> data, const PodOptions& options = {});
/// Hits from DI values: hit iff di > threshold.
PodFit fit_pod(std::span<const double> severity, std::span<const double> di, double threshold,
               const PodOptions& options = {});
/// The a_p values a fit supports (NaN where it does not, see PodApStatus): a_p
/// when it lies inside the severities studied, its bounds when they do too.
struct PodReported {
  double a_p = 0.0, a_p_conf_lr = 0.0, a_p_conf_wald = 0.0, a_p_conf_band = 0.0;
};
PodReported pod_reported(const PodFit& fit);
/// One status per fit, as analyze's tables print it: the fit's own when it
/// has no estimate, else what it supports about a_p (a_p_status).
const char* reported_status(const PodFit& fit);

/// The profile log-likelihood of log a_p = t: max over beta1 of the likelihood
/// with beta0 = F^-1(pod_level) - beta1 t (fit must hold estimates).
double pod_profile_log_likelihood(std::span<const HitMiss> data, const PodFit& fit, double t);
/// POD of a fitted model at severity a > 0.
double pod_at(const PodFit& fit, double severity);

}  // namespace driveby::stats
