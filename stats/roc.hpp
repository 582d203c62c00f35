#pragma once
// Empirical ROC, AUC (Mann-Whitney), DeLong and bootstrap confidence intervals.
// "positives" are the damaged scores, "negatives" the healthy ones; a larger
// score means "more damaged". Definitions: docs/statistics.md.
#include "kernels/common/problem.hpp"
#include "stats/proportion.hpp"

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace driveby::stats {

struct RocPoint {
  double threshold = 0.0;  ///< alarm iff score >= threshold (+inf for the first point)
  double fpr = 0.0;        ///< #{negatives >= threshold} / n_neg
  double tpr = 0.0;        ///< #{positives >= threshold} / n_pos
};

struct Roc {
  /// Vertices from (0,0) to (1,1), one per distinct score (descending); a group of
  /// tied scores containing both classes gives a diagonal segment.
  std::vector<RocPoint> points;
  std::size_t n_pos = 0, n_neg = 0;
};

/// Throws std::invalid_argument for an empty or non-finite sample.
Roc roc_curve(std::span<const double> positives, std::span<const double> negatives);
/// Area under the piecewise-linear ROC (trapezoid rule).
double roc_area(const Roc& roc);
/// Mann-Whitney AUC: mean over all pairs of 1{pos > neg} + 1/2 1{pos == neg}.
double auc_mann_whitney(std::span<const double> positives, std::span<const double> negatives);

enum class AucInterval {
  logit,  ///< Wald interval on logit(AUC), back-transformed (stays inside (0,1))
  clamp,  ///< Wald interval on AUC, clamped to [0, 1]
};

struct AucOptions {
  double confidence = 0.95;
  AucInterval interval = AucInterval::logit;
  std::size_t bootstrap_replicates = 2000;  ///< 0 disables the bootstrap
  std::uint64_t seed = 0;                   ///< Random123 key (Purpose::bootstrap)
  std::uint64_t stream_scenario = 0;        ///< counter field: use the scenario index
  bool IsValid(Problem* problem = nullptr) const;
};

struct AucResult {
  double auc = 0.0;
  std::size_t n_pos = 0, n_neg = 0;
  double confidence = 0.0;
  double delong_se = 0.0;        ///< sqrt(S10/m + S01/n) (DeLong 1988); NaN if m or n < 2
  double delong_lower = 0.0, delong_upper = 0.0;
  AucInterval interval = AucInterval::logit;  ///< transform actually used (clamp if AUC in {0,1})
  double hanley_mcneil_se = 0.0;  ///< Hanley & McNeil (1982) exponential-model SE, for comparison
  std::size_t bootstrap_replicates = 0;
  double bootstrap_se = 0.0;      ///< sd of the replicate AUCs (NaN without bootstrap)
  double bootstrap_lower = 0.0, bootstrap_upper = 0.0;  ///< percentile interval (NaN without)
  std::vector<std::string> warnings;
};

AucResult auc_with_ci(std::span<const double> positives, std::span<const double> negatives,
                      const AucOptions& options = {});

struct OperatingPoint {
  double target_fpr = 0.0;
  /// Best non-randomised rule with FPR <= target: the ROC vertex of largest TPR.
  double threshold = 0.0;  ///< alarm iff score >= threshold
  double fpr = 0.0, tpr = 0.0;
  /// TPR on the piecewise-linear ROC at exactly target_fpr (a randomised rule between vertices).
  double tpr_interpolated = 0.0;
};

/// Throws std::invalid_argument unless target_fpr is in [0, 1].
OperatingPoint tpr_at_fpr(const Roc& roc, double target_fpr);

/// Detection rate of a fixed threshold (alarm iff score > threshold) with intervals.
Proportion detection_rate(std::span<const double> scores, double threshold, double confidence = 0.95);

}  // namespace driveby::stats
