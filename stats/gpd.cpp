#include "stats/gpd.hpp"

#include "stats/distribution.hpp"
#include "stats/special.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace driveby::stats {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// log1p(t) / t, continuous at t = 0.
double log1p_over(double t) { return std::fabs(t) < 1e-8 ? 1.0 - 0.5 * t + t * t / 3.0 : std::log1p(t) / t; }
// expm1(z) / z, continuous at z = 0.
double expm1_over(double z) { return std::fabs(z) < 1e-8 ? 1.0 + 0.5 * z + z * z / 6.0 : std::expm1(z) / z; }
// (z e^z - e^z + 1) / z^2 = d/dz[expm1(z)/z] * ... (used for d c / d xi), continuous at 0.
double q_fun(double z) {
  if (std::fabs(z) < 1e-3) return 0.5 + z / 3.0 + z * z / 8.0 + z * z * z / 30.0;
  return (z * std::exp(z) - std::expm1(z)) / (z * z);
}
// h(t) = (log1p(t) - t/(1+t)) / t^2 and its derivative, series near 0.
double h_fun(double t) {
  if (std::fabs(t) < 1e-2) {
    double s = 0.0, p = 1.0;
    for (int n = 0; n < 10; ++n, p *= -t) s += p * (n + 1.0) / (n + 2.0);
    return s;
  }
  return (std::log1p(t) - t / (1.0 + t)) / (t * t);
}
double h_prime(double t) {
  if (std::fabs(t) < 1e-2) {
    double s = 0.0, p = -1.0;  // (-1)^n t^{n-1} for n = 1
    for (int n = 1; n <= 10; ++n, p *= -t) s += p * n * (n + 1.0) / (n + 2.0);
    return s;
  }
  const double a = std::log1p(t) - t / (1.0 + t);
  return (t * t / ((1.0 + t) * (1.0 + t)) - 2.0 * a) / (t * t * t);
}

// log survival log(1 - G(y)), -inf beyond the upper end point.
double gpd_log_sf(double y, double xi, double sigma) {
  if (y <= 0.0) return 0.0;
  const double t = xi * y / sigma;
  if (t <= -1.0) return -kInf;
  return -(y / sigma) * log1p_over(t);
}

struct Profile {
  std::span<const double> y;
  // g(theta) = mean log1p(theta y)/theta = sigma(theta); xi(theta) = theta g(theta).
  double g(double theta) const {
    double s = 0.0;
    for (double v : y) s += v * log1p_over(theta * v);
    return s / static_cast<double>(y.size());
  }
  double xi(double theta) const { return theta * g(theta); }
  // profile log-likelihood l*(theta) = -k [log g + theta g + 1]
  double value(double theta) const {
    const double gg = g(theta);
    if (!(gg > 0.0) || !std::isfinite(gg)) return -kInf;
    return -static_cast<double>(y.size()) * (std::log(gg) + theta * gg + 1.0);
  }
};

void gradient_hessian(std::span<const double> y, double xi, double s, double grad[2], double hess[3]) {
  // order (xi, sigma); hess = [d2/dxi2, d2/dxi dsigma, d2/dsigma2]
  grad[0] = grad[1] = hess[0] = hess[1] = hess[2] = 0.0;
  for (double v : y) {
    const double w = v / s, t = xi * w, z = 1.0 + t;
    const double s2z = s * s * z;
    grad[0] += w * w * h_fun(t) - w / z;
    grad[1] += -1.0 / s + (1.0 + xi) * v / s2z;
    hess[0] += w * w * w * h_prime(t) + w * w / (z * z);
    hess[1] += v * s * (s - v) / (s2z * s2z);
    hess[2] += 1.0 / (s * s) - (1.0 + xi) * v * (2.0 * s + xi * v) / (s2z * s2z);
  }
}

void goodness_of_fit(GpdFit& f, std::vector<double> y) {
  std::sort(y.begin(), y.end());
  const std::size_t k = y.size();
  const double kd = static_cast<double>(k);
  std::vector<double> logF(k), logS(k), F(k);
  for (std::size_t i = 0; i < k; ++i) {
    logS[i] = std::max(gpd_log_sf(y[i], f.xi, f.sigma), -745.0);
    F[i] = -std::expm1(logS[i]);
    logF[i] = std::log(std::max(F[i], 1e-300));
  }
  double a = 0.0, d = 0.0;
  for (std::size_t i = 0; i < k; ++i) {
    a += (2.0 * static_cast<double>(i) + 1.0) * (logF[i] + logS[k - 1 - i]);
    d = std::max({d, static_cast<double>(i + 1) / kd - F[i], F[i] - static_cast<double>(i) / kd});
  }
  f.anderson_darling = -kd - a / kd;
  f.ks = d;
  const double lambda = (std::sqrt(kd) + 0.12 + 0.11 / std::sqrt(kd)) * d;
  double q = 0.0;
  if (lambda < 0.2) {
    q = 1.0;
  } else {
    for (int j = 1; j <= 100; ++j) q += ((j % 2) ? 2.0 : -2.0) * std::exp(-2.0 * j * j * lambda * lambda);
  }
  f.ks_p_value = std::clamp(q, 0.0, 1.0);
}

double golden_max(const Profile& p, double a, double b, int iters) {
  const double r = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - r * (b - a), d = a + r * (b - a);
  double fc = p.value(c), fd = p.value(d);
  for (int i = 0; i < iters && std::fabs(b - a) > 1e-14 * std::max(std::fabs(a), std::fabs(b)); ++i) {
    if (fc >= fd) {
      b = d; d = c; fd = fc; c = b - r * (b - a); fc = p.value(c);
    } else {
      a = c; c = d; fc = fd; d = a + r * (b - a); fd = p.value(d);
    }
  }
  return fc >= fd ? c : d;
}

}  // namespace

bool GpdOptions::IsValid(Problem* problem) const {
  if (!(threshold_probability > 0.0 && threshold_probability < 1.0))
    return fail(problem, "threshold_probability", "must lie in (0, 1)");
  if (!(xi_min >= -1.0 && xi_min < 0.0 && xi_max > 0.0))
    return fail(problem, "", "need -1 <= xi_min < 0 < xi_max");  // two options: neither named alone
  if (min_exceedances < 3) return fail(problem, "min_exceedances", "must be >= 3");
  return true;
}

double gpd_cdf(double y, double xi, double sigma) {
  if (!(sigma > 0.0)) throw std::invalid_argument("gpd_cdf: sigma must be positive");
  return -std::expm1(gpd_log_sf(y, xi, sigma));
}

double gpd_quantile(double p, double xi, double sigma) {
  if (!(sigma > 0.0)) throw std::invalid_argument("gpd_quantile: sigma must be positive");
  if (!(p >= 0.0 && p < 1.0)) throw std::invalid_argument("gpd_quantile: p must lie in [0, 1)");
  const double L = -std::log1p(-p);
  return sigma * L * expm1_over(xi * L);
}

double gpd_log_pdf(double y, double xi, double sigma) {
  if (!(sigma > 0.0)) throw std::invalid_argument("gpd_log_pdf: sigma must be positive");
  if (y < 0.0) return -kInf;
  const double t = xi * y / sigma;
  // xi = -1 is the uniform law on [0, sigma]: its end point y = sigma has the
  // density 1/sigma (the exponent -1/xi - 1 is 0), which the constrained MLE uses.
  if (xi == -1.0 && y <= sigma) return -std::log(sigma);
  if (t <= -1.0) return -kInf;
  return -std::log(sigma) - std::log1p(t) - (y / sigma) * log1p_over(t);
}

double gpd_log_likelihood(std::span<const double> y, double xi, double sigma) {
  double s = 0.0;
  for (double v : y) s += gpd_log_pdf(v, xi, sigma);
  return s;
}

GpdFit fit_gpd_exceedances(std::span<const double> y_in, const GpdOptions& o) {
  require_valid_phrase(o, "GPD");
  require_sample(y_in, "GPD: exceedances");
  for (double v : y_in)
    if (!(v > 0.0)) throw std::invalid_argument("GPD: exceedances must be positive");
  GpdFit f;
  f.n_total = y_in.size();
  f.n_exceed = y_in.size();
  f.zeta = 1.0;
  f.cov.fill(kNaN);
  f.se_xi = f.se_sigma = kNaN;
  f.xi = f.sigma = kNaN;
  if (f.n_exceed < o.min_exceedances) {
    f.status = GpdStatus::too_few_exceedances;
    f.warnings.push_back("too few exceedances for a GPD fit (" + std::to_string(f.n_exceed) + " < " +
                         std::to_string(o.min_exceedances) + ")");
    f.few_exceedances = true;
    return f;
  }
  f.few_exceedances = f.n_exceed < o.warn_exceedances;
  if (f.few_exceedances)
    f.warnings.push_back("few exceedances (" + std::to_string(f.n_exceed) + " < " +
                         std::to_string(o.warn_exceedances) + "): tail estimate is unreliable");
  const auto [mn, mx] = std::minmax_element(y_in.begin(), y_in.end());
  if (*mx - *mn <= 1e-12 * *mx) {
    f.status = GpdStatus::degenerate;
    f.warnings.push_back("all exceedances equal: GPD not identifiable");
    return f;
  }
  const Profile p{y_in};
  const double ymax = *mx;
  // theta range equivalent to xi in [xi_min, xi_max] (xi(theta) is increasing).
  double lo = -1.0 / ymax, hi = 0.0;  // xi(lo) = -inf
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (p.xi(mid) < o.xi_min) lo = mid; else hi = mid;
  }
  const double theta_lo = hi;
  double th = 1.0 / ymax;
  while (p.xi(th) < o.xi_max) th *= 2.0;
  lo = 0.0; hi = th;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (p.xi(mid) > o.xi_max) hi = mid; else lo = mid;
  }
  const double theta_hi = lo;
  // Coarse grid: log-spaced on both sides of 0, dense near theta_lo.
  std::vector<double> grid{0.0, theta_lo, theta_hi};
  for (int j = 0; j <= 60; ++j) {
    grid.push_back(theta_lo * std::pow(10.0, -6.0 + 6.0 * j / 60.0));
    grid.push_back(theta_hi * std::pow(10.0, -9.0 + 9.0 * j / 60.0));
  }
  for (int j = 1; j <= 24; ++j) grid.push_back(theta_lo * (1.0 - std::pow(10.0, -j / 4.0)));
  std::sort(grid.begin(), grid.end());
  grid.erase(std::unique(grid.begin(), grid.end()), grid.end());
  std::size_t best = 0;
  double best_val = -kInf;
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const double v = p.value(grid[i]);
    if (v > best_val) { best_val = v; best = i; }
  }
  double theta = grid[best];
  if (best > 0 && best + 1 < grid.size()) theta = golden_max(p, grid[best - 1], grid[best + 1], 200);
  else if (best == 0) theta = golden_max(p, grid[0], grid[1], 200);
  else theta = golden_max(p, grid[best - 1], grid[best], 200);
  if (p.value(theta) < best_val) theta = grid[best];
  f.sigma = p.g(theta);
  f.xi = theta * f.sigma;
  f.log_likelihood = gpd_log_likelihood(y_in, f.xi, f.sigma);
  // Newton polish in (xi, sigma), accepted only if the likelihood does not drop.
  for (int it = 0; it < 5; ++it) {
    double g[2], h[3];
    gradient_hessian(y_in, f.xi, f.sigma, g, h);
    const double det = h[0] * h[2] - h[1] * h[1];
    if (!(det > 0.0 && h[0] < 0.0)) break;
    const double dxi = -(h[2] * g[0] - h[1] * g[1]) / det;
    const double ds = -(-h[1] * g[0] + h[0] * g[1]) / det;
    const double nxi = f.xi + dxi, ns = f.sigma + ds;
    if (!(ns > 0.0) || nxi < o.xi_min || nxi > o.xi_max) break;
    const double nl = gpd_log_likelihood(y_in, nxi, ns);
    if (!(nl >= f.log_likelihood)) break;
    f.xi = nxi; f.sigma = ns; f.log_likelihood = nl;
    if (std::fabs(dxi) < 1e-12 && std::fabs(ds) < 1e-12 * ns) break;
  }
  // The profile over theta maximises over sigma at fixed xi/sigma, so its
  // lower end is not the constrained maximum on the edge xi = xi_min: maximise
  // there over sigma (> |xi_min| ymax, the support) and keep the larger. At
  // xi_min = -1 (uniform on [0, sigma]) the likelihood -k log sigma is largest
  // at sigma = ymax.
  {
    const double kd = static_cast<double>(f.n_exceed);
    double sb = ymax, lb = -kd * std::log(ymax);
    if (o.xi_min > -1.0) {
      auto ll = [&](double ls) { return gpd_log_likelihood(y_in, o.xi_min, std::exp(ls)); };
      double a = std::log(-o.xi_min * ymax) + 1e-12, b = a + std::log(1e6);
      const double r = 0.5 * (std::sqrt(5.0) - 1.0);
      double c = b - r * (b - a), d = a + r * (b - a), fc = ll(c), fd = ll(d);
      for (int i = 0; i < 300 && b - a > 1e-14 * std::fabs(a) + 1e-300; ++i) {
        if (fc >= fd) { b = d; d = c; fd = fc; c = b - r * (b - a); fc = ll(c); }
        else { a = c; c = d; fc = fd; d = a + r * (b - a); fd = ll(d); }
      }
      sb = std::exp(fc >= fd ? c : d);
      lb = ll(std::log(sb));
    }
    if (lb > f.log_likelihood) {
      f.xi = o.xi_min;
      f.sigma = sb;
      f.log_likelihood = lb;
    }
  }
  const double xi_tol = 1e-6 * (o.xi_max - o.xi_min);
  f.shape_at_bound = f.xi <= o.xi_min + xi_tol || f.xi >= o.xi_max - xi_tol;
  if (f.shape_at_bound) f.warnings.push_back("GPD shape estimate at the search bound: fit unreliable");
  // Observed information.
  double g[2], h[3];
  gradient_hessian(y_in, f.xi, f.sigma, g, h);
  const double i00 = -h[0], i01 = -h[1], i11 = -h[2];
  const double det = i00 * i11 - i01 * i01;
  if (det > 0.0 && i00 > 0.0) {
    f.cov = {i11 / det, -i01 / det, -i01 / det, i00 / det};
    f.se_xi = std::sqrt(f.cov[0]);
    f.se_sigma = std::sqrt(f.cov[3]);
  } else {
    f.warnings.push_back("observed information not positive definite: no standard errors");
  }
  if (f.xi <= -0.5) f.warnings.push_back("shape <= -0.5: maximum-likelihood asymptotics do not hold");
  // At xi = -1 the fitted law ends at the largest exceedance (G = 1 there):
  // A2's log(1 - G) is clamped, so such a fit always reads as poor, as a fit
  // on the shape's bound should.
  goodness_of_fit(f, std::vector<double>(y_in.begin(), y_in.end()));
  f.poor_fit = f.anderson_darling > o.ad_critical;
  if (f.poor_fit)
    f.warnings.push_back("poor GPD fit: Anderson-Darling A2 = " + std::to_string(f.anderson_darling) +
                         " > " + std::to_string(o.ad_critical));
  f.status = GpdStatus::ok;
  return f;
}

GpdFit fit_gpd_tail(std::span<const double> sample, const GpdOptions& o) {
  require_valid_phrase(o, "GPD");
  const auto s = sorted_copy(sample, "GPD: sample");
  const double u = o.threshold ? *o.threshold : quantile_sorted(s, o.threshold_probability);
  if (!std::isfinite(u)) throw std::invalid_argument("GPD: threshold must be finite");
  std::vector<double> y;
  for (double v : s)
    if (v > u) y.push_back(v - u);
  GpdFit f;
  if (y.size() < o.min_exceedances) {
    f.status = GpdStatus::too_few_exceedances;
    f.n_exceed = y.size();
    f.cov.fill(kNaN);
    f.xi = f.sigma = f.se_xi = f.se_sigma = kNaN;
    f.few_exceedances = true;
    f.warnings.push_back("too few exceedances for a GPD fit (" + std::to_string(y.size()) + " < " +
                         std::to_string(o.min_exceedances) + ")");
  } else {
    f = fit_gpd_exceedances(y, o);
  }
  f.u = u;
  f.n_total = s.size();
  f.zeta = static_cast<double>(f.n_exceed) / static_cast<double>(s.size());
  return f;
}

GpdQuantile gpd_threshold(const GpdFit& f, double alpha, double confidence) {
  if (!(alpha > 0.0 && alpha < 1.0)) throw std::invalid_argument("gpd_threshold: alpha must lie in (0, 1)");
  if (!(confidence > 0.0 && confidence < 1.0))
    throw std::invalid_argument("gpd_threshold: confidence must lie in (0, 1)");
  if (f.status != GpdStatus::ok) throw std::invalid_argument("gpd_threshold: the GPD fit did not succeed");
  if (!(alpha < f.zeta))
    throw std::invalid_argument("gpd_threshold: alpha must be below the exceedance rate zeta = k/n of the fit");
  GpdQuantile q;
  q.alpha = alpha;
  q.confidence = confidence;
  const double L = std::log(f.zeta / alpha);
  const double c = L * expm1_over(f.xi * L);
  q.threshold = f.u + f.sigma * c;
  const double dxi = f.sigma * L * L * q_fun(f.xi * L);
  const double dsig = c;
  const double dzeta = f.sigma * std::exp(f.xi * L) / f.zeta;
  const double vzeta = f.zeta * (1.0 - f.zeta) / static_cast<double>(f.n_total);
  const double var = dxi * dxi * f.cov[0] + 2.0 * dxi * dsig * f.cov[1] + dsig * dsig * f.cov[3] +
                     dzeta * dzeta * vzeta;
  q.se = std::sqrt(var);
  q.upper_bound = q.threshold + normal_quantile(confidence) * q.se;
  q.extrapolated = alpha * static_cast<double>(f.n_total) < 1.0;
  if (!std::isfinite(q.se)) q.warnings.push_back("no standard error for the GPD threshold");
  q.warnings.insert(q.warnings.end(), f.warnings.begin(), f.warnings.end());
  return q;
}

}  // namespace driveby::stats
