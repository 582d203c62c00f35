#pragma once
// Signal-response ("a-hat vs a") probability of detection (MIL-HDBK-1823A,
// ch. 3 / App. G): ln ahat = b0 + b1 ln a + e, e ~ N(0, tau^2), fitted by
// least squares (tau by maximum likelihood, divisor n). With the decision
// threshold ahat_dec, POD(a) = P(ahat > ahat_dec) = Phi((ln a - mu) / sigma),
// mu = (ln ahat_dec - b0) / b1, sigma = tau / b1. The bound a_p/conf comes
// from the covariance of (mu, sigma), by the delta method from that of
// (b0, b1, tau): Var(b) = tau^2 (X'X)^-1, Var(tau) = tau^2 / (2n),
// independent of b. What the data support about a_p is said as for hit/miss
// (PodApStatus): a number only inside the severities fitted, and only when
// the slope is significant (one-sided t test of b1 <= 0).
#include "stats/pod.hpp"

#include <array>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace driveby::stats {

struct AhatOptions {
  double pod_level = 0.9;    ///< p of a_p, in (0, 1)
  double confidence = 0.95;  ///< one-sided level of a_p/conf, in (0, 1)
  std::size_t curve_points = 101;
  /// Curve severity range; both 0: the range of the data. Log-spaced.
  double curve_min = 0.0, curve_max = 0.0;
  bool IsValid(Problem* problem = nullptr) const;
};

enum class AhatStatus {
  ok,
  too_few,             ///< fewer than 3 usable points
  single_severity,     ///< fewer than 2 distinct severities
  nonpositive_slope,   ///< ahat does not grow with a: a_p undefined
};

const char* to_string(AhatStatus s);

/// Checks of the fit's assumptions on its residuals r_i = ln ahat_i - fit.
struct AhatResiduals {
  double skewness = 0.0;         ///< of r (moment estimator)
  double excess_kurtosis = 0.0;  ///< of r (moment estimator)
  /// Jarque-Bera normality test: n/6 (S^2 + K^2/4), p-value exp(-JB/2) (chi-square, 2 df).
  double jarque_bera = 0.0, normality_p = 0.0;
  /// Constant variance: residual variance of the upper half of ln a over
  /// that of the lower half (Goldfeld-Quandt), and its two-sided F p-value.
  double variance_ratio = 0.0, variance_p = 0.0;
  /// Linearity: t statistic of a (ln a)^2 term added to the fit, and its
  /// two-sided p-value (Student t, n - 3 df).
  double curvature_t = 0.0, curvature_p = 0.0;
};

struct AhatFit {
  AhatStatus status = AhatStatus::ok;
  std::size_t n = 0;               ///< points fitted
  std::size_t left_out = 0;        ///< points with ahat <= 0 or a <= 0 (no logarithm)
  double b0 = 0.0, b1 = 0.0, tau = 0.0;
  std::array<double, 9> cov{};     ///< of (b0, b1, tau), row major
  double r_squared = 0.0;
  AhatResiduals residuals;
  double decision = 0.0;           ///< ahat_dec
  double mu = 0.0, sigma = 0.0;
  std::array<double, 4> cov_mu_sigma{};
  double pod_level = 0.0, confidence = 0.0;
  double a_p = 0.0, se_log_a_p = 0.0, a_p_conf = 0.0;
  /// One-sided p-value of b1 <= 0: Student t, n - 2 df, on the unbiased
  /// residual variance SSE / (n - 2) (NaN with fewer than 3 points or one severity).
  double slope_p_value = 0.0;
  double severity_min = 0.0, severity_max = 0.0;  ///< range of the severities fitted
  /// What the fit supports about a_p within [severity_min, severity_max]:
  /// the hit/miss vocabulary (ok, a90_above_data, a90_below_data,
  /// a90_95_above_data, slope_not_significant; no_fit when status is not ok).
  PodApStatus a_p_status = PodApStatus::no_fit;
  /// The model's POD at severity_max and its one-sided lower bound (level
  /// `confidence`, Wald on (mu, sigma)): what the data say where a_p is not
  /// reached; NaN without an estimate.
  double pod_at_max = 0.0, pod_at_max_lower = 0.0;
  std::vector<PodCurvePoint> curve;  ///< POD(a) and its pointwise one-sided bounds (Wald on (mu, sigma))
  std::vector<std::string> warnings;
  bool estimable() const { return status == AhatStatus::ok; }
};

/// Fits ln ahat on ln a. a and ahat: equal lengths, finite; decision > 0.
/// std::invalid_argument otherwise (or for bad options).
AhatFit fit_ahat(std::span<const double> a, std::span<const double> ahat, double decision,
                 const AhatOptions& options = {});

/// POD of a fitted a-hat model at severity a > 0.
double ahat_pod_at(const AhatFit& fit, double a);

/// The a_p values an a-hat fit supports (NaN where it does not, see
/// a_p_status): a_p when it lies inside the severities fitted and the slope
/// is significant, a_p_conf (Wald / delta method) when it does too.
struct AhatReported {
  double a_p = 0.0, a_p_conf = 0.0;
};
AhatReported ahat_reported(const AhatFit& fit);
/// One status per fit, as ahat.csv prints it: the fit's own when it has no
/// estimate, else what it supports about a_p (a_p_status).
const char* reported_status(const AhatFit& fit);

}  // namespace driveby::stats
