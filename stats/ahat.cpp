#include "stats/ahat.hpp"

#include "stats/special.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace driveby::stats {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Two-sided p-value of Student's t with df degrees of freedom.
double t_two_sided(double t, double df) {
  if (!std::isfinite(t)) return 0.0;
  return incomplete_beta(df / (df + t * t), 0.5 * df, 0.5);
}

/// Two-sided p-value of an F(d1, d2) ratio.
double f_two_sided(double f, double d1, double d2) {
  if (!(f > 0.0) || !std::isfinite(f)) return 0.0;
  const double cdf = incomplete_beta(d1 * f / (d1 * f + d2), 0.5 * d1, 0.5 * d2);
  return std::min(1.0, 2.0 * std::min(cdf, 1.0 - cdf));
}

double mean_of(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size()); }

AhatResiduals residual_checks(const std::vector<double>& x, const std::vector<double>& y,
                              const std::vector<double>& r) {
  AhatResiduals c;
  const double n = static_cast<double>(r.size());
  double m2 = 0.0, m3 = 0.0, m4 = 0.0;
  for (double e : r) {
    m2 += e * e;
    m3 += e * e * e;
    m4 += e * e * e * e;
  }
  m2 /= n;
  m3 /= n;
  m4 /= n;
  c.skewness = m2 > 0.0 ? m3 / std::pow(m2, 1.5) : 0.0;
  c.excess_kurtosis = m2 > 0.0 ? m4 / (m2 * m2) - 3.0 : 0.0;
  c.jarque_bera = n / 6.0 * (c.skewness * c.skewness + 0.25 * c.excess_kurtosis * c.excess_kurtosis);
  c.normality_p = std::exp(-0.5 * c.jarque_bera);

  // Goldfeld-Quandt on the halves of x (ties go by input order).
  std::vector<std::size_t> order(x.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t i, std::size_t j) { return x[i] < x[j]; });
  const std::size_t half = order.size() / 2;
  double lo = 0.0, hi = 0.0;
  for (std::size_t k = 0; k < half; ++k) lo += r[order[k]] * r[order[k]];
  for (std::size_t k = order.size() - half; k < order.size(); ++k) hi += r[order[k]] * r[order[k]];
  if (half >= 2 && lo > 0.0) {
    c.variance_ratio = hi / lo;
    c.variance_p = f_two_sided(c.variance_ratio, static_cast<double>(half), static_cast<double>(half));
  } else {
    c.variance_ratio = c.variance_p = kNaN;
  }

  // A quadratic term in ln a: its t statistic.
  if (r.size() > 3) {
    const Eigen::Index m = static_cast<Eigen::Index>(x.size());
    Eigen::MatrixXd X(m, 3);
    Eigen::VectorXd Y(m);
    const double xm = mean_of(x);
    for (Eigen::Index i = 0; i < m; ++i) {
      const double u = x[static_cast<std::size_t>(i)] - xm;  // centred: a better-conditioned X'X
      X(i, 0) = 1.0;
      X(i, 1) = u;
      X(i, 2) = u * u;
      Y(i) = y[static_cast<std::size_t>(i)];
    }
    const Eigen::Matrix3d xtx = X.transpose() * X;
    const Eigen::FullPivLU<Eigen::Matrix3d> lu(xtx);
    if (lu.isInvertible()) {
      const Eigen::Vector3d beta = lu.solve(X.transpose() * Y);
      const double s2 = (Y - X * beta).squaredNorm() / (static_cast<double>(m) - 3.0);
      const double se = std::sqrt(s2 * lu.inverse()(2, 2));
      c.curvature_t = se > 0.0 ? beta(2) / se : kNaN;
      c.curvature_p = se > 0.0 ? t_two_sided(c.curvature_t, static_cast<double>(m) - 3.0) : kNaN;
    } else {
      c.curvature_t = c.curvature_p = kNaN;
    }
  } else {
    c.curvature_t = c.curvature_p = kNaN;
  }
  return c;
}

}  // namespace

const char* to_string(AhatStatus s) {
  switch (s) {
    case AhatStatus::ok: return "ok";
    case AhatStatus::too_few: return "too_few";
    case AhatStatus::single_severity: return "single_severity";
    case AhatStatus::nonpositive_slope: return "nonpositive_slope";
  }
  return "?";
}

double ahat_pod_at(const AhatFit& f, double a) {
  if (!f.estimable() || !(a > 0.0)) return kNaN;
  return normal_cdf((std::log(a) - f.mu) / f.sigma);
}

const char* reported_status(const AhatFit& f) {
  return f.status == AhatStatus::ok ? to_string(f.a_p_status) : to_string(f.status);
}

AhatReported ahat_reported(const AhatFit& f) {
  AhatReported r{kNaN, kNaN};
  if (!f.estimable()) return r;
  if (f.a_p_status == PodApStatus::ok || f.a_p_status == PodApStatus::bound_above_data) r.a_p = f.a_p;
  if (f.a_p_status == PodApStatus::ok) r.a_p_conf = f.a_p_conf;
  return r;
}

bool AhatOptions::IsValid(Problem* problem) const {
  if (!(pod_level > 0.0 && pod_level < 1.0) || !(confidence > 0.0 && confidence < 1.0))
    return fail(problem, "", "pod_level and confidence must lie in (0, 1)");  // two options: neither named alone
  if (curve_points < 2) return fail(problem, "curve_points", "must be >= 2");
  return true;
}

AhatFit fit_ahat(std::span<const double> a, std::span<const double> ahat, double decision, const AhatOptions& o) {
  if (a.size() != ahat.size()) throw std::invalid_argument("a-hat vs a: severities and responses differ in length");
  if (!(decision > 0.0) || !std::isfinite(decision))
    throw std::invalid_argument("a-hat vs a: the decision threshold must be finite and > 0 (ln ahat_dec)");
  require_valid_phrase(o, "a-hat vs a");
  AhatFit f;
  f.decision = decision;
  f.pod_level = o.pod_level;
  f.confidence = o.confidence;
  std::vector<double> x, y;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!std::isfinite(a[i]) || !std::isfinite(ahat[i]))
      throw std::invalid_argument("a-hat vs a: point " + std::to_string(i) + " is not finite");
    if (a[i] > 0.0 && ahat[i] > 0.0) {
      x.push_back(std::log(a[i]));
      y.push_back(std::log(ahat[i]));
    } else {
      ++f.left_out;
    }
  }
  if (f.left_out > 0)
    f.warnings.push_back(std::to_string(f.left_out) +
                         " points with a response or severity <= 0 left out (no logarithm; a censored "
                         "regression would keep them)");
  f.n = x.size();
  f.a_p = f.a_p_conf = f.se_log_a_p = f.mu = f.sigma = f.slope_p_value = kNaN;
  f.severity_min = f.severity_max = f.pod_at_max = f.pod_at_max_lower = kNaN;
  if (!x.empty()) {
    f.severity_min = std::exp(*std::min_element(x.begin(), x.end()));
    f.severity_max = std::exp(*std::max_element(x.begin(), x.end()));
  }
  if (f.n < 3) {
    f.status = AhatStatus::too_few;
    return f;
  }
  const double n = static_cast<double>(f.n);
  const double xm = mean_of(x), ym = mean_of(y);
  double sxx = 0.0, sxy = 0.0, syy = 0.0;
  for (std::size_t i = 0; i < f.n; ++i) {
    sxx += (x[i] - xm) * (x[i] - xm);
    sxy += (x[i] - xm) * (y[i] - ym);
    syy += (y[i] - ym) * (y[i] - ym);
  }
  if (!(sxx > 0.0)) {
    f.status = AhatStatus::single_severity;
    return f;
  }
  f.b1 = sxy / sxx;
  f.b0 = ym - f.b1 * xm;
  std::vector<double> r(f.n);
  double sse = 0.0;
  for (std::size_t i = 0; i < f.n; ++i) {
    r[i] = y[i] - (f.b0 + f.b1 * x[i]);
    sse += r[i] * r[i];
  }
  f.tau = std::sqrt(sse / n);
  f.r_squared = syy > 0.0 ? 1.0 - sse / syy : kNaN;
  // Var(b0) = tau^2 (1/n + xm^2/sxx), Var(b1) = tau^2/sxx, Cov = -tau^2 xm/sxx.
  const double t2 = f.tau * f.tau;
  f.cov = {t2 * (1.0 / n + xm * xm / sxx), -t2 * xm / sxx, 0.0,
           -t2 * xm / sxx, t2 / sxx, 0.0,
           0.0, 0.0, t2 / (2.0 * n)};
  f.residuals = residual_checks(x, y, r);
  {
    // t = b1 / se(b1) with the unbiased s^2 (the ML tau^2 above divides by n).
    const double se_b1 = std::sqrt(sse / (n - 2.0) / sxx);
    const double t = se_b1 > 0.0 ? f.b1 / se_b1 : (f.b1 > 0.0 ? kInf : -kInf);
    const double two = t_two_sided(t, n - 2.0);
    f.slope_p_value = t > 0.0 ? 0.5 * two : 1.0 - 0.5 * two;
  }
  if (f.residuals.normality_p < 0.05)
    f.warnings.push_back("residuals are not normal (Jarque-Bera p = " + std::to_string(f.residuals.normality_p) +
                         "): the POD curve's tails are uncertain");
  if (f.residuals.variance_p < 0.05)
    f.warnings.push_back("residual scatter changes with severity (Goldfeld-Quandt ratio " +
                         std::to_string(f.residuals.variance_ratio) + ", p = " + std::to_string(f.residuals.variance_p) +
                         "): a constant tau does not describe the data");
  if (f.residuals.curvature_p < 0.05)
    f.warnings.push_back("ln ahat is not linear in ln a (quadratic term t = " +
                         std::to_string(f.residuals.curvature_t) + ", p = " + std::to_string(f.residuals.curvature_p) +
                         ")");
  if (!(f.b1 > 0.0)) {
    f.status = AhatStatus::nonpositive_slope;
    return f;
  }
  const double yd = std::log(decision);
  f.mu = (yd - f.b0) / f.b1;
  f.sigma = f.tau / f.b1;
  // J = d(mu, sigma)/d(b0, b1, tau).
  const double J[2][3] = {{-1.0 / f.b1, -f.mu / f.b1, 0.0}, {0.0, -f.sigma / f.b1, 1.0 / f.b1}};
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      double s = 0.0;
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) s += J[i][k] * f.cov[static_cast<std::size_t>(3 * k + l)] * J[j][l];
      f.cov_mu_sigma[static_cast<std::size_t>(2 * i + j)] = s;
    }
  const double zp = normal_quantile(o.pod_level), zc = normal_quantile(o.confidence);
  const double vmm = f.cov_mu_sigma[0], vms = f.cov_mu_sigma[1], vss = f.cov_mu_sigma[3];
  f.a_p = std::exp(f.mu + zp * f.sigma);
  f.se_log_a_p = std::sqrt(std::max(0.0, vmm + zp * zp * vss + 2.0 * zp * vms));
  f.a_p_conf = std::exp(f.mu + zp * f.sigma + zc * f.se_log_a_p);
  // What the data support: a number only inside the severities fitted.
  if (!(f.slope_p_value < 1.0 - o.confidence)) f.a_p_status = PodApStatus::slope_not_significant;
  else if (f.a_p > f.severity_max) f.a_p_status = PodApStatus::a_p_above_data;
  else if (f.a_p < f.severity_min) f.a_p_status = PodApStatus::a_p_below_data;
  else if (f.a_p_conf > f.severity_max) f.a_p_status = PodApStatus::bound_above_data;
  else f.a_p_status = PodApStatus::ok;
  // POD(a) and its one-sided bounds: z = (ln a - mu)/sigma, dz/dmu = -1/sigma, dz/dsigma = -z/sigma.
  const auto pod_bounds = [&](double la) {
    const double z = (la - f.mu) / f.sigma;
    const double vz = (vmm + 2.0 * z * vms + z * z * vss) / (f.sigma * f.sigma);
    const double se = std::sqrt(std::max(0.0, vz));
    return PodCurvePoint{std::exp(la), normal_cdf(z), normal_cdf(z - zc * se), normal_cdf(z + zc * se)};
  };
  const PodCurvePoint at_max = pod_bounds(std::log(f.severity_max));
  f.pod_at_max = at_max.pod;
  f.pod_at_max_lower = at_max.lower;

  double lo = o.curve_min, hi = o.curve_max;
  if (lo == 0.0 && hi == 0.0) {
    lo = std::exp(*std::min_element(x.begin(), x.end()));
    hi = std::exp(*std::max_element(x.begin(), x.end()));
  }
  if (!(lo > 0.0 && hi > lo)) throw std::invalid_argument("a-hat vs a: the curve range must satisfy 0 < min < max");
  for (std::size_t k = 0; k < o.curve_points; ++k) {
    const double la = std::log(lo) + (std::log(hi) - std::log(lo)) * static_cast<double>(k) /
                                         static_cast<double>(o.curve_points - 1);
    f.curve.push_back(pod_bounds(la));
  }
  return f;
}

}  // namespace driveby::stats
