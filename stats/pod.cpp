#include "stats/pod.hpp"

#include "stats/special.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace driveby::stats {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double link_cdf(PodLink l, double eta) {
  if (l == PodLink::logit) return 1.0 / (1.0 + std::exp(-eta));
  if (l == PodLink::probit) return normal_cdf(eta);
  return -std::expm1(-std::exp(eta));
}
double link_quantile(PodLink l, double p) {
  if (l == PodLink::logit) return std::log(p / (1.0 - p));
  if (l == PodLink::probit) return normal_quantile(p);
  return std::log(-std::log1p(-p));
}
// log F(eta) (hit) or log(1 - F(eta)) (miss), stable in both tails.
double log_obs(PodLink l, double eta, bool hit) {
  if (l == PodLink::cloglog) {
    const double u = std::exp(eta);
    return hit ? std::log(-std::expm1(-u)) : -u;
  }
  const double e = hit ? eta : -eta;  // logit and probit are symmetric
  if (l == PodLink::probit) return log_normal_cdf(e);
  return e >= 0.0 ? -std::log1p(std::exp(-e)) : e - std::log1p(std::exp(e));
}
// First and second derivative of the log-likelihood of one observation in eta.
void eta_derivs(PodLink l, double eta, bool hit, double& d1, double& d2) {
  if (l == PodLink::logit) {
    const double f = link_cdf(l, eta);
    d1 = (hit ? 1.0 : 0.0) - f;
    d2 = -f * (1.0 - f);
    return;
  }
  if (l == PodLink::cloglog) {
    const double u = std::exp(eta);
    if (!hit) {
      d1 = d2 = -u;
    } else if (u < 1e-5) {  // u/expm1(u) = 1 - u/2 + ..., its eta-derivative -u/2 + ...
      d1 = 1.0 - 0.5 * u;
      d2 = -0.5 * u;
    } else if (u > 700.0) {  // u e^-u: below any double's resolution of the sum
      d1 = d2 = 0.0;
    } else {
      const double em = std::expm1(u);
      d1 = u / em;
      d2 = u * (em - u * std::exp(u)) / (em * em);
    }
    return;
  }
  if (hit) {
    const double lam = normal_hazard_lower(eta);
    d1 = lam;
    d2 = -lam * (eta + lam);
  } else {
    const double lam = normal_hazard_lower(-eta);
    d1 = -lam;
    d2 = -lam * (-eta + lam);
  }
}
double loglik(PodLink l, std::span<const double> x, std::span<const HitMiss> d, double b0, double b1) {
  double s = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) s += log_obs(l, b0 + b1 * x[i], d[i].hit);
  return s;
}

/// max over b1 >= 0 of the log-likelihood with eta_i = zp + b1 (x_i - t): concave
/// in b1 (every link here is log-concave), so Newton with step halving from b1_start.
double profile_at(PodLink l, std::span<const double> x, std::span<const HitMiss> d, double zp, double t,
                  double b1_start) {
  auto ll_of = [&](double b1) { return loglik(l, x, d, zp - b1 * t, b1); };
  double b1 = std::max(b1_start, 0.0), ll = ll_of(b1);
  for (int it = 0; it < 100; ++it) {
    double g = 0.0, h = 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      double d1, d2;
      eta_derivs(l, zp + b1 * (x[i] - t), d[i].hit, d1, d2);
      g += d1 * (x[i] - t);
      h += d2 * (x[i] - t) * (x[i] - t);
    }
    if (!(h < 0.0)) break;
    double step = -g / h, nb = std::max(0.0, b1 + step), nl = ll_of(nb);
    for (int k = 0; k < 60 && !(nl >= ll); ++k) {
      step *= 0.5;
      nb = std::max(0.0, b1 + step);
      nl = ll_of(nb);
    }
    if (!(nl >= ll)) break;
    const bool done = std::fabs(nb - b1) <= 1e-12 * (1.0 + b1);
    b1 = nb;
    ll = nl;
    if (done) break;
  }
  return ll;
}
}  // namespace

const char* to_string(PodLink l) {
  switch (l) {
    case PodLink::logit: return "logit";
    case PodLink::probit: return "probit";
    case PodLink::cloglog: return "cloglog";
  }
  return "logit";
}

bool parse_pod_link(const std::string& name, PodLink* link) {
  for (PodLink l : {PodLink::logit, PodLink::probit, PodLink::cloglog})
    if (name == to_string(l)) {
      *link = l;
      return true;
    }
  return false;
}

const char* to_string(PodApStatus s) {
  switch (s) {
    case PodApStatus::ok: return "ok";
    case PodApStatus::bound_above_data: return "a90_95_above_data";
    case PodApStatus::a_p_above_data: return "a90_above_data";
    case PodApStatus::a_p_below_data: return "a90_below_data";
    case PodApStatus::slope_not_significant: return "slope_not_significant";
    case PodApStatus::no_fit: return "no_fit";
  }
  return "no_fit";
}

const char* reported_status(const PodFit& f) {
  return f.status == PodStatus::ok ? to_string(f.a_p_status) : to_string(f.status);
}

PodReported pod_reported(const PodFit& f) {
  PodReported r{kNaN, kNaN, kNaN, kNaN};
  if (f.status != PodStatus::ok) return r;
  const bool ap = f.a_p_status == PodApStatus::ok || f.a_p_status == PodApStatus::bound_above_data;
  if (!ap) return r;
  auto inside = [&](double v) { return std::isfinite(v) && v <= f.severity_max ? v : kNaN; };
  r.a_p = f.a_p;
  r.a_p_conf_lr = f.a_p_status == PodApStatus::ok ? f.a_p_conf_lr : kNaN;
  r.a_p_conf_wald = inside(f.a_p_conf);
  r.a_p_conf_band = inside(f.a_p_conf_band);
  return r;
}

double pod_profile_log_likelihood(std::span<const HitMiss> d, const PodFit& f, double t) {
  std::vector<double> x(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) x[i] = std::log(d[i].severity);
  return profile_at(f.link, x, d, link_quantile(f.link, f.pod_level), t, f.beta1);
}

const char* to_string(PodStatus s) {
  switch (s) {
    case PodStatus::ok: return "ok";
    case PodStatus::no_variation: return "no_variation";
    case PodStatus::single_severity: return "single_severity";
    case PodStatus::complete_separation: return "complete_separation";
    case PodStatus::quasi_separation: return "quasi_separation";
    case PodStatus::not_converged: return "not_converged";
    case PodStatus::nonpositive_slope: return "nonpositive_slope";
  }
  return "unknown";
}

bool PodOptions::IsValid(Problem* problem) const {
  if (!(pod_level > 0.0 && pod_level < 1.0)) return fail(problem, "pod_level", "must lie in (0, 1)");
  if (!(confidence > 0.0 && confidence < 1.0)) return fail(problem, "confidence", "must lie in (0, 1)");
  // The problems of two options at once name none.
  if (max_iterations < 1 || !(tolerance > 0.0)) return fail(problem, "", "bad iteration settings");
  if (curve_min < 0.0 || curve_max < 0.0 || (curve_max > 0.0 && curve_min >= curve_max) ||
      (curve_max == 0.0) != (curve_min == 0.0))
    return fail(problem, "", "curve range must be 0 < curve_min < curve_max (or both 0)");
  return true;
}

PodFit fit_pod(std::span<const HitMiss> d, const PodOptions& o) {
  if (d.empty()) throw std::invalid_argument("POD: hit/miss data are empty");
  require_valid_phrase(o, "POD");
  std::vector<double> x(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (!(d[i].severity > 0.0) || !std::isfinite(d[i].severity))
      throw std::invalid_argument("POD: severity must be positive and finite (log severity is the regressor)");
    x[i] = std::log(d[i].severity);
  }
  PodFit f;
  f.link = o.link;
  f.n = d.size();
  f.pod_level = o.pod_level;
  f.confidence = o.confidence;
  f.cov.fill(kNaN);
  f.beta0 = f.beta1 = f.mu = f.sigma = f.a_p = f.a_p_conf = f.a_p_conf_band = f.se_log_a_p = kNaN;
  f.separation_severity = kNaN;
  f.log_likelihood = kNaN;
  double hit_min = INFINITY, hit_max = -INFINITY, miss_min = INFINITY, miss_max = -INFINITY;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (d[i].hit) {
      ++f.n_hits;
      hit_min = std::min(hit_min, x[i]);
      hit_max = std::max(hit_max, x[i]);
    } else {
      miss_min = std::min(miss_min, x[i]);
      miss_max = std::max(miss_max, x[i]);
    }
  }
  const auto [xmin_it, xmax_it] = std::minmax_element(x.begin(), x.end());
  f.severity_min = std::exp(*xmin_it);
  f.severity_max = std::exp(*xmax_it);
  f.a_p_conf_lr = f.slope_p_value = f.log_likelihood_null = kNaN;
  if (*xmin_it == *xmax_it) {
    f.status = PodStatus::single_severity;
    f.warnings.push_back("all severities equal: POD slope not identifiable");
    return f;
  }
  if (f.n_hits == 0 || f.n_hits == f.n) {
    f.status = PodStatus::no_variation;
    f.warnings.push_back(f.n_hits == 0 ? "no hits: POD cannot be fitted" : "all hits: POD cannot be fitted");
    return f;
  }
  if (miss_max < hit_min || hit_max < miss_min) {
    f.status = PodStatus::complete_separation;
    f.separation_severity = std::exp(miss_max < hit_min ? 0.5 * (miss_max + hit_min) : 0.5 * (hit_max + miss_min));
    f.warnings.push_back("complete separation: hits and misses are split by a severity; "
                         "maximum-likelihood estimate does not exist (add data near the transition)");
    return f;
  }
  if (miss_max == hit_min || hit_max == miss_min) {
    f.status = PodStatus::quasi_separation;
    f.separation_severity = std::exp(miss_max == hit_min ? hit_min : hit_max);
    f.warnings.push_back("quasi-complete separation: hits and misses overlap at one severity only; "
                         "maximum-likelihood estimate does not exist");
    return f;
  }
  // Newton-Raphson (= IRLS for the logit) with step halving.
  const double pbar = static_cast<double>(f.n_hits) / static_cast<double>(f.n);
  double b0 = link_quantile(o.link, pbar), b1 = 0.0;
  double ll = loglik(o.link, x, d, b0, b1);
  bool converged = false;
  double g0 = 0, g1 = 0, h00 = 0, h01 = 0, h11 = 0;
  // Gradient and Hessian of the log-likelihood at (b0, b1).
  auto derivatives = [&] {
    g0 = g1 = h00 = h01 = h11 = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      double d1, d2;
      eta_derivs(o.link, b0 + b1 * x[i], d[i].hit, d1, d2);
      g0 += d1;
      g1 += d1 * x[i];
      h00 += d2;
      h01 += d2 * x[i];
      h11 += d2 * x[i] * x[i];
    }
  };
  for (int it = 1; it <= o.max_iterations; ++it) {
    derivatives();
    const double det = h00 * h11 - h01 * h01;
    if (!(det > 0.0)) break;
    double s0 = -(h11 * g0 - h01 * g1) / det;
    double s1 = -(-h01 * g0 + h00 * g1) / det;
    double nl = loglik(o.link, x, d, b0 + s0, b1 + s1);
    int halvings = 0;
    while (!(nl >= ll - 1e-12 * std::fabs(ll)) && halvings < 50) {
      s0 *= 0.5;
      s1 *= 0.5;
      nl = loglik(o.link, x, d, b0 + s0, b1 + s1);
      ++halvings;
    }
    b0 += s0;
    b1 += s1;
    ll = nl;
    f.iterations = it;
    if (std::max(std::fabs(s0), std::fabs(s1)) < o.tolerance * (1.0 + std::fabs(b0) + std::fabs(b1))) {
      converged = true;
      break;
    }
  }
  // Observed information at the final estimate.
  derivatives();
  f.beta0 = b0;
  f.beta1 = b1;
  f.log_likelihood = ll;
  const double det = h00 * h11 - h01 * h01;
  if (det > 0.0) f.cov = {-h11 / det, h01 / det, h01 / det, -h00 / det};
  if (!converged || !(det > 0.0)) {
    f.status = PodStatus::not_converged;
    f.warnings.push_back("Newton-Raphson did not converge");
    return f;
  }
  if (!(b1 > 0.0)) {
    f.status = PodStatus::nonpositive_slope;
    f.warnings.push_back("fitted POD does not increase with severity: a_p undefined");
    return f;
  }
  f.status = PodStatus::ok;
  f.mu = -b0 / b1;
  f.sigma = 1.0 / b1;
  const double zp = link_quantile(o.link, o.pod_level);
  const double zc = normal_quantile(o.confidence);
  const double xp = (zp - b0) / b1;
  const double dx0 = -1.0 / b1, dx1 = -xp / b1;  // gradient of x_p in (b0, b1)
  const double vxp = dx0 * dx0 * f.cov[0] + 2.0 * dx0 * dx1 * f.cov[1] + dx1 * dx1 * f.cov[3];
  f.se_log_a_p = std::sqrt(std::max(0.0, vxp));
  f.a_p = std::exp(xp);
  f.a_p_conf = std::exp(xp + zc * f.se_log_a_p);
  // Likelihood ratio: the intercept-only model is the profile's limit as
  // log a_p -> inf, so the bound is finite iff the slope is significant.
  {
    const double pbar0 = static_cast<double>(f.n_hits) / static_cast<double>(f.n);
    f.log_likelihood_null = static_cast<double>(f.n_hits) * std::log(pbar0) +
                            static_cast<double>(f.n - f.n_hits) * std::log1p(-pbar0);
    const double dev = 2.0 * (f.log_likelihood - f.log_likelihood_null);
    f.slope_p_value = 1.0 - normal_cdf(std::sqrt(std::max(0.0, dev)));
    const double crit = zc * zc;
    auto excess = [&](double t) { return 2.0 * (f.log_likelihood - profile_at(o.link, x, d, zp, t, b1)) - crit; };
    if (dev > crit) {
      const double scale = std::max({f.se_log_a_p, *xmax_it - *xmin_it, 1e-3});
      double lo = xp, hi = xp + scale;
      for (int k = 0; k < 200 && !(excess(hi) > 0.0); ++k) {
        lo = hi;
        hi = xp + scale * std::ldexp(1.0, k + 1);
      }
      if (excess(hi) > 0.0) {
        for (int k = 0; k < 200 && hi - lo > 1e-12 * (1.0 + std::fabs(hi)); ++k) {
          const double mid = 0.5 * (lo + hi);
          (excess(mid) > 0.0 ? hi : lo) = mid;
        }
        f.a_p_conf_lr = std::exp(0.5 * (lo + hi));
      }
    }
  }
  // What the data support: a number only inside the severities studied.
  if (!(f.slope_p_value < 1.0 - o.confidence) || !std::isfinite(f.a_p_conf_lr)) f.a_p_status = PodApStatus::slope_not_significant;
  else if (f.a_p > f.severity_max) f.a_p_status = PodApStatus::a_p_above_data;
  else if (f.a_p < f.severity_min) f.a_p_status = PodApStatus::a_p_below_data;
  else if (f.a_p_conf_lr > f.severity_max) f.a_p_status = PodApStatus::bound_above_data;
  else f.a_p_status = PodApStatus::ok;
  // Fieller-type: beta0 + beta1 x - zc sqrt(v(x)) = zp, larger root of the squared equation.
  const double A = b1 * b1 - zc * zc * f.cov[3];
  const double B = b1 * (b0 - zp) - zc * zc * f.cov[1];
  const double C = (b0 - zp) * (b0 - zp) - zc * zc * f.cov[0];
  if (A > 0.0 && B * B - A * C >= 0.0) {
    f.a_p_conf_band = std::exp((-B + std::sqrt(B * B - A * C)) / A);
  } else {
    f.warnings.push_back("slope not significant at the chosen confidence: lower POD bound never reaches "
                         "pod_level (a_p_conf_band undefined)");
  }
  // POD curve with pointwise one-sided bounds.
  double lo = o.curve_min, hi = o.curve_max;
  if (hi == 0.0) {
    lo = std::exp(*xmin_it);
    hi = std::exp(*xmax_it);
  }
  const std::size_t m = std::max<std::size_t>(o.curve_points, 2);
  f.curve.reserve(m);
  for (std::size_t i = 0; i < m; ++i) {
    const double xa = std::log(lo) + (std::log(hi) - std::log(lo)) * static_cast<double>(i) /
                                         static_cast<double>(m - 1);
    const double eta = b0 + b1 * xa;
    const double se = std::sqrt(std::max(0.0, f.cov[0] + 2.0 * xa * f.cov[1] + xa * xa * f.cov[3]));
    f.curve.push_back({std::exp(xa), link_cdf(o.link, eta), link_cdf(o.link, eta - zc * se),
                       link_cdf(o.link, eta + zc * se)});
  }
  return f;
}

PodFit fit_pod(std::span<const double> severity, std::span<const double> di, double threshold,
               const PodOptions& options) {
  if (severity.size() != di.size()) throw std::invalid_argument("POD: severity and DI lengths differ");
  if (!std::isfinite(threshold)) throw std::invalid_argument("POD: threshold must be finite");
  std::vector<HitMiss> d(severity.size());
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (!std::isfinite(di[i])) throw std::invalid_argument("POD: DI contains a non-finite value");
    d[i] = {severity[i], di[i] > threshold};
  }
  return fit_pod(d, options);
}

double pod_at(const PodFit& f, double severity) {
  if (!(severity > 0.0)) throw std::invalid_argument("pod_at: severity must be positive");
  if (!std::isfinite(f.beta0) || !std::isfinite(f.beta1)) return kNaN;
  return link_cdf(f.link, f.beta0 + f.beta1 * std::log(severity));
}

}  // namespace driveby::stats
