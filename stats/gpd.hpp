#pragma once
// Generalised Pareto tail fit by maximum likelihood (Coles 2001, ch. 4).
// G(y; xi, sigma) = 1 - (1 + xi y / sigma)^(-1/xi), y > 0 (xi = 0: 1 - exp(-y/sigma)).
#include "kernels/common/problem.hpp"
#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace driveby::stats {

/// GPD distribution function, quantile and log density (xi = 0 handled continuously).
double gpd_cdf(double y, double xi, double sigma);
double gpd_quantile(double p, double xi, double sigma);
double gpd_log_pdf(double y, double xi, double sigma);
/// Log-likelihood of exceedances y (> 0); -inf outside the support.
double gpd_log_likelihood(std::span<const double> y, double xi, double sigma);

struct GpdOptions {
  /// Threshold u = type-7 quantile at this probability (used when `threshold` is unset).
  double threshold_probability = 0.9;
  std::optional<double> threshold;  ///< explicit u
  std::size_t min_exceedances = 10;  ///< fewer: fit refused (status too_few_exceedances)
  std::size_t warn_exceedances = 50; ///< fewer: few_exceedances warning
  /// Anderson-Darling A^2 above this sets poor_fit. Default: about the 95 % point of A^2 with
  /// both parameters estimated for xi near 0 (0.95-1.0 by our simulation; ~0.85 at xi = 0.5,
  /// ~1.1-1.2 at xi = -0.3; table in docs/statistics.md).
  double ad_critical = 1.0;
  double xi_min = -1.0;  ///< lower limit of the shape (likelihood unbounded below -1)
  double xi_max = 5.0;   ///< upper limit of the shape searched
  bool IsValid(Problem* problem = nullptr) const;
};

enum class GpdStatus { ok, too_few_exceedances, degenerate, failed };

struct GpdFit {
  GpdStatus status = GpdStatus::failed;
  double u = 0.0;                 ///< threshold (0 when fitting exceedances directly)
  std::size_t n_total = 0;        ///< sample size the exceedances came from
  std::size_t n_exceed = 0;       ///< k = #{x > u}
  double zeta = 0.0;              ///< k / n_total: P(X > u) estimate
  double xi = 0.0, sigma = 0.0;   ///< MLE shape and scale
  /// Inverse observed information, order (xi, sigma); NaN if not positive definite.
  std::array<double, 4> cov{};    ///< row major: [var xi, cov, cov, var sigma]
  double se_xi = 0.0, se_sigma = 0.0;
  double log_likelihood = 0.0;
  double anderson_darling = 0.0;  ///< A^2 of the exceedances against the fitted GPD
  double ks = 0.0;                ///< Kolmogorov-Smirnov D
  double ks_p_value = 0.0;        ///< asymptotic Kolmogorov p-value (conservative: parameters estimated)
  bool poor_fit = false;          ///< A^2 > ad_critical
  bool few_exceedances = false;   ///< k < warn_exceedances
  bool shape_at_bound = false;    ///< MLE at xi_min or xi_max
  std::vector<std::string> warnings;
};

/// Fit to exceedances y_i > 0 directly (u = 0, n_total = y.size()).
GpdFit fit_gpd_exceedances(std::span<const double> y, const GpdOptions& options = {});
/// Peaks over threshold: u from options, exceedances x_i - u for x_i > u.
GpdFit fit_gpd_tail(std::span<const double> sample, const GpdOptions& options = {});

struct GpdQuantile {
  double alpha = 0.0;
  double threshold = 0.0;     ///< x_alpha = u + sigma/xi ((alpha/zeta)^(-xi) - 1): P(X > x_alpha) = alpha
  double se = 0.0;            ///< delta-method standard error (xi, sigma, zeta)
  double upper_bound = 0.0;   ///< threshold + z_confidence se
  double confidence = 0.0;
  bool extrapolated = false;  ///< alpha < 1 / n_total (beyond the sample)
  std::vector<std::string> warnings;
};

/// Threshold exceeded with probability alpha under the fitted tail; requires alpha < zeta.
GpdQuantile gpd_threshold(const GpdFit& fit, double alpha, double confidence = 0.95);

}  // namespace driveby::stats
