#pragma once
// Damage localisation from the DI peak: error e = peak position - true position.
#include "kernels/common/problem.hpp"
#include "stats/proportion.hpp"

#include <cstddef>
#include <span>
#include <utility>
#include <vector>

namespace driveby::stats {

struct LocalisationOptions {
  double tolerance = 1.0;  ///< |e| <= tolerance counts as located (same unit as positions, >= 0)
  std::vector<double> abs_error_probabilities{0.5, 0.9, 0.95};  ///< quantiles of |e| reported
  double confidence = 0.95;  ///< two-sided level of the P(|e| <= tolerance) intervals
  bool IsValid(Problem* problem = nullptr) const;
};

struct LocalisationSummary {
  std::size_t n = 0;
  double mean_error = 0.0;    ///< bias
  double sd_error = 0.0;      ///< sample sd (n-1); NaN if n < 2
  double median_error = 0.0;  ///< type-7 median of e
  double rmse = 0.0;          ///< sqrt(mean e^2)
  double max_abs_error = 0.0;
  /// (p, type-7 quantile of |e| at p) for each requested p.
  std::vector<std::pair<double, double>> abs_error_quantiles;
  double tolerance = 0.0;
  Proportion within_tolerance;  ///< P(|e| <= tolerance): estimate, Wilson and Clopper-Pearson
};

/// Error vector e_i = peak_i - true_i (equal lengths, finite; std::invalid_argument otherwise).
std::vector<double> localisation_errors(std::span<const double> true_position,
                                        std::span<const double> peak_position);
LocalisationSummary localisation_summary(std::span<const double> true_position,
                                         std::span<const double> peak_position,
                                         const LocalisationOptions& options = {});

}  // namespace driveby::stats
