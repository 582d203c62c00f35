#include "stats/localisation.hpp"

#include "stats/distribution.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace driveby::stats {

std::vector<double> localisation_errors(std::span<const double> t, std::span<const double> p) {
  if (t.size() != p.size()) throw std::invalid_argument("localisation: true and peak position lengths differ");
  require_sample(t, "localisation: true positions");
  require_sample(p, "localisation: DI-peak positions");
  std::vector<double> e(t.size());
  for (std::size_t i = 0; i < e.size(); ++i) e[i] = p[i] - t[i];
  return e;
}

bool LocalisationOptions::IsValid(Problem* problem) const {
  if (!(tolerance >= 0.0) || !std::isfinite(tolerance)) return fail(problem, "tolerance", "must be finite and >= 0");
  for (double q : abs_error_probabilities)
    if (!(q >= 0.0 && q <= 1.0)) return fail(problem, "", "quantile probabilities must lie in [0, 1]");
  return true;
}

LocalisationSummary localisation_summary(std::span<const double> t, std::span<const double> p,
                                         const LocalisationOptions& o) {
  require_valid_phrase(o, "localisation");
  const auto e = localisation_errors(t, p);
  LocalisationSummary s;
  s.n = e.size();
  const auto m = moments(e);
  s.mean_error = m.mean;
  s.sd_error = m.sd;
  s.median_error = quantile(e, 0.5);
  std::vector<double> a(e.size());
  double ss = 0.0;
  std::size_t within = 0;
  for (std::size_t i = 0; i < e.size(); ++i) {
    a[i] = std::fabs(e[i]);
    ss += e[i] * e[i];
    within += a[i] <= o.tolerance ? 1 : 0;
  }
  s.rmse = std::sqrt(ss / static_cast<double>(e.size()));
  std::sort(a.begin(), a.end());
  s.max_abs_error = a.back();
  for (double q : o.abs_error_probabilities) s.abs_error_quantiles.emplace_back(q, quantile_sorted(a, q));
  s.tolerance = o.tolerance;
  s.within_tolerance = proportion_interval(within, e.size(), o.confidence);
  return s;
}

}  // namespace driveby::stats
