#pragma once
// Detection thresholds from null (healthy-vs-healthy) samples at a false-alarm
// rate alpha: alarm iff DI > threshold. Definitions: docs/statistics.md.
#include "kernels/common/problem.hpp"
#include "stats/distribution.hpp"
#include "stats/gpd.hpp"

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace driveby::stats {

struct ThresholdOptions {
  double confidence = 0.95;  ///< level of the upper confidence bound, in (0, 1)
  QuantileType quantile_type = QuantileType::hyndman_fan_7;  ///< for the point estimate
  bool IsValid(Problem* problem = nullptr) const;
};

struct EmpiricalThreshold {
  std::size_t n = 0;
  double alpha = 0.0;
  double confidence = 0.0;
  double quantile = 0.0;         ///< empirical (1 - alpha) quantile (options.quantile_type)
  bool bound_available = false;  ///< false when n < min_n_for_bound
  std::size_t bound_rank = 0;    ///< k (1-based order statistic), 0 when unavailable
  double upper_bound = 0.0;      ///< x_(k): P(x_(k) >= q_{1-alpha}) >= confidence; NaN when unavailable
  double bound_coverage = 0.0;   ///< exact P(Bin(n, 1-alpha) < k) (>= confidence); NaN when unavailable
  std::size_t min_n_for_bound = 0;  ///< smallest n for which a bound exists: ceil(log(1-c)/log(1-alpha))
  std::vector<std::string> warnings;
};

/// Smallest k in 1..n with P(Bin(n, p) < k) >= confidence; 0 if none exists.
std::size_t order_statistic_upper_rank(std::size_t n, double p, double confidence);
/// Smallest n for which order_statistic_upper_rank(n, p, confidence) > 0.
std::size_t min_n_for_upper_bound(double p, double confidence);

/// Empirical threshold and distribution-free upper confidence bound.
/// Throws std::invalid_argument for an empty/non-finite sample, alpha or confidence outside (0, 1).
EmpiricalThreshold empirical_threshold(std::span<const double> null_sample, double alpha,
                                       const ThresholdOptions& options = {});

/// The rank of the order statistic whose threshold (alarm iff x > x_(k)) has
/// expected false-alarm rate at most alpha: k = ceil((n+1)(1-alpha)), i.e.
/// the largest k with (n+1-k)/(n+1) <= alpha; n + 1 when even the sample
/// maximum's expected rate 1/(n+1) exceeds alpha (no order statistic certifies it).
std::size_t far_rank(std::size_t n, double alpha);
/// Smallest n for which far_rank(n, alpha) <= n: the sample maximum then has
/// expected FAR 1/(n+1) <= alpha (n >= 1/alpha - 1).
std::size_t min_n_for_far(double alpha);

/// What n null values certify about the false-alarm rate of a threshold t,
/// without assuming a distribution (continuous null F): with j = #{x_i <= t},
/// t >= x_(j), and 1 - F(x_(j)) ~ Beta(n + 1 - j, j).
struct FarCertificate {
  std::size_t below = 0;           ///< j = #{x_i <= t}
  double in_sample_far = 0.0;      ///< (n - j)/n: the null values above t
  double expected_far = 0.0;       ///< (n + 1 - j)/(n + 1) >= E FAR(t)
  double far_upper_bound = 0.0;    ///< the confidence-quantile of Beta(n+1-j, j) (1 when j = 0)
  double confidence = 0.0;
};
FarCertificate far_certificate(std::span<const double> null_sample, double threshold, double confidence);

struct ThresholdReport {
  EmpiricalThreshold empirical;
  GpdFit tail_fit;                  ///< generalised Pareto fit of the upper tail
  std::optional<GpdQuantile> tail;  ///< GPD threshold at alpha (when the fit succeeded)
  /// Recommended threshold: the order statistic x_(k), k = far_rank(n, alpha), when
  /// k <= n (expected FAR <= alpha for any continuous null); else the GPD
  /// extrapolation when available (model-based); else the sample maximum, which
  /// does NOT certify alpha (its expected FAR is 1/(n+1) > alpha).
  double recommended = 0.0;
  std::string recommended_source;   ///< "order_statistic", "gpd" or "sample_max"
  std::size_t rank = 0;             ///< k of the order statistic (order_statistic, sample_max); 0 for gpd
  bool certified = false;           ///< expected FAR <= alpha without a model (source order_statistic)
  std::string far_status;           ///< "certified", "model_based" or "not_certified"
  FarCertificate far;               ///< of `recommended`, from the null sample
  std::size_t n_for_expected = 0;   ///< min_n_for_far(alpha)
  std::size_t n_for_bound = 0;      ///< = empirical.min_n_for_bound: the sample maximum's FAR bound reaches alpha
  std::vector<std::string> warnings;
};

/// Both methods at once (what a CLI writes to thresholds.csv).
ThresholdReport null_threshold(std::span<const double> null_sample, double alpha,
                               const ThresholdOptions& options = {}, const GpdOptions& gpd = {});

}  // namespace driveby::stats
