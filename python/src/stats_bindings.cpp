// driveby._driveby.stats_*: the detection-statistics layer (stats/) on the
// caller's own arrays, for python/driveby/stats.py. The same functions
// `driveby analyze` calls (stats/analysis.cpp), with the same options, so a
// researcher's scores get the numbers analyze would write for them. Results
// go back as dicts named by the C++ fields (and the columns analyze writes);
// checks that are Python's business (shapes, NaN, sizes) are in stats.py.
#include "stats/ahat.hpp"
#include "stats/pod.hpp"
#include "stats/proportion.hpp"
#include "stats/roc.hpp"
#include "stats/threshold.hpp"

#include <algorithm>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace py = pybind11;
namespace st = driveby::stats;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::span<const double> span_of(const Array& a) { return {a.data(), static_cast<std::size_t>(a.size())}; }

py::dict proportion_dict(const st::Proportion& p) {
  py::dict d;
  d["successes"] = p.successes;
  d["trials"] = p.trials;
  d["estimate"] = p.estimate;
  d["confidence"] = p.confidence;
  d["wilson_lower"] = p.wilson_lower;
  d["wilson_upper"] = p.wilson_upper;
  d["exact_lower"] = p.exact_lower;
  d["exact_upper"] = p.exact_upper;
  return d;
}

py::dict curve_dict(const std::vector<st::PodCurvePoint>& curve) {
  std::vector<double> a, pod, lo, hi;
  for (const auto& c : curve) {
    a.push_back(c.severity);
    pod.push_back(c.pod);
    lo.push_back(c.lower);
    hi.push_back(c.upper);
  }
  py::dict d;
  d["severity"] = py::array_t<double>(a.size(), a.data());
  d["pod"] = py::array_t<double>(pod.size(), pod.data());
  d["lower"] = py::array_t<double>(lo.size(), lo.data());
  d["upper"] = py::array_t<double>(hi.size(), hi.data());
  return d;
}

py::dict certificate_dict(const st::FarCertificate& c) {
  py::dict d;
  d["below"] = c.below;
  d["in_sample_far"] = c.in_sample_far;
  d["expected_far"] = c.expected_far;
  d["far_upper_bound"] = c.far_upper_bound;
  d["confidence"] = c.confidence;
  return d;
}

py::dict threshold(const Array& healthy, double far, double confidence) {
  st::ThresholdOptions o;
  o.confidence = confidence;
  st::ThresholdReport r;
  {
    py::gil_scoped_release release;
    r = st::null_threshold(span_of(healthy), far, o);
  }
  py::dict e;
  e["n"] = r.empirical.n;
  e["quantile"] = r.empirical.quantile;
  e["bound_available"] = r.empirical.bound_available;
  e["bound_rank"] = r.empirical.bound_rank;
  e["upper_bound"] = r.empirical.upper_bound;
  e["bound_coverage"] = r.empirical.bound_coverage;
  e["min_n_for_bound"] = r.empirical.min_n_for_bound;
  const st::GpdFit& g = r.tail_fit;
  py::dict gf;
  const char* status[] = {"ok", "too_few_exceedances", "degenerate", "failed"};
  gf["status"] = status[static_cast<int>(g.status)];
  gf["u"] = g.u;
  gf["n_exceed"] = g.n_exceed;
  gf["zeta"] = g.zeta;
  gf["xi"] = g.xi;
  gf["sigma"] = g.sigma;
  gf["se_xi"] = g.se_xi;
  gf["se_sigma"] = g.se_sigma;
  gf["anderson_darling"] = g.anderson_darling;
  gf["ks_p_value"] = g.ks_p_value;
  gf["poor_fit"] = g.poor_fit;
  gf["shape_at_bound"] = g.shape_at_bound;
  py::dict d;
  d["empirical"] = e;
  d["gpd"] = gf;
  if (r.tail) {
    py::dict t;
    t["threshold"] = r.tail->threshold;
    t["se"] = r.tail->se;
    t["upper_bound"] = r.tail->upper_bound;
    t["extrapolated"] = r.tail->extrapolated;
    d["tail"] = t;
  } else {
    d["tail"] = py::none();
  }
  d["recommended"] = r.recommended;
  d["recommended_source"] = r.recommended_source;
  d["rank"] = r.rank;
  d["certified"] = r.certified;
  d["far_status"] = r.far_status;
  d["far_certificate"] = certificate_dict(r.far);
  d["n_for_expected_far"] = r.n_for_expected;
  d["n_for_far_bound"] = r.n_for_bound;
  // The distribution-free threshold alone (no tail model): x_(k) with
  // k = far_rank(n, far), or the sample maximum when no order statistic certifies far.
  {
    std::vector<double> sorted(healthy.data(), healthy.data() + healthy.size());
    std::sort(sorted.begin(), sorted.end());
    const std::size_t k = st::far_rank(sorted.size(), far);
    const double value = sorted[std::min(k, sorted.size()) - 1];
    py::dict os;
    os["value"] = value;
    os["rank"] = std::min(k, sorted.size());
    os["source"] = k <= sorted.size() ? "order_statistic" : "sample_max";
    os["far_status"] = k <= sorted.size() ? "certified" : "not_certified";
    os["far_certificate"] = certificate_dict(st::far_certificate(span_of(healthy), value, confidence));
    d["order_statistic"] = os;
  }
  d["warnings"] = r.warnings;
  return d;
}

py::dict roc(const Array& healthy, const Array& damaged, double far, double confidence, std::size_t bootstrap,
             std::uint64_t seed, std::uint64_t stream) {
  st::Roc curve;
  st::AucResult auc;
  st::OperatingPoint at;
  {
    py::gil_scoped_release release;
    curve = st::roc_curve(span_of(damaged), span_of(healthy));
    st::AucOptions o;
    o.confidence = confidence;
    o.bootstrap_replicates = bootstrap;
    o.seed = seed;
    o.stream_scenario = stream;
    auc = st::auc_with_ci(span_of(damaged), span_of(healthy), o);
    at = st::tpr_at_fpr(curve, far);
  }
  std::vector<double> thr, fpr, tpr;
  for (const auto& p : curve.points) {
    thr.push_back(p.threshold);
    fpr.push_back(p.fpr);
    tpr.push_back(p.tpr);
  }
  py::dict pts;
  pts["threshold"] = py::array_t<double>(thr.size(), thr.data());
  pts["fpr"] = py::array_t<double>(fpr.size(), fpr.data());
  pts["tpr"] = py::array_t<double>(tpr.size(), tpr.data());
  py::dict a;
  a["auc"] = auc.auc;
  a["n_damaged"] = auc.n_pos;
  a["n_healthy"] = auc.n_neg;
  a["confidence"] = auc.confidence;
  a["delong_se"] = auc.delong_se;
  a["delong_lower"] = auc.delong_lower;
  a["delong_upper"] = auc.delong_upper;
  a["delong_interval"] = auc.interval == st::AucInterval::logit ? "logit" : "clamp";
  a["hanley_mcneil_se"] = auc.hanley_mcneil_se;
  a["bootstrap_replicates"] = auc.bootstrap_replicates;
  a["bootstrap_se"] = auc.bootstrap_se;
  a["bootstrap_lower"] = auc.bootstrap_lower;
  a["bootstrap_upper"] = auc.bootstrap_upper;
  a["warnings"] = auc.warnings;
  py::dict op;
  op["target_fpr"] = at.target_fpr;
  op["threshold"] = at.threshold;
  op["fpr"] = at.fpr;
  op["tpr"] = at.tpr;
  op["tpr_interpolated"] = at.tpr_interpolated;
  py::dict d;
  d["points"] = pts;
  d["auc"] = a;
  d["at_far"] = op;
  return d;
}

st::PodLink link_of(const std::string& link) {
  st::PodLink l{};
  if (!st::parse_pod_link(link, &l))
    throw std::invalid_argument("link='" + link + "': expected 'logit', 'probit' or 'cloglog'");
  return l;
}

py::dict pod_hit_miss(const Array& severity, const py::array_t<bool, py::array::c_style | py::array::forcecast>& hit,
                      const std::string& link, double pod_level, double confidence, double curve_min,
                      double curve_max, std::size_t points) {
  std::vector<st::HitMiss> data(static_cast<std::size_t>(severity.size()));
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = {severity.data()[i], hit.data()[i]};
  st::PodOptions o;
  o.link = link_of(link);
  o.pod_level = pod_level;
  o.confidence = confidence;
  o.curve_min = curve_min;
  o.curve_max = curve_max;
  o.curve_points = points;
  st::PodFit f;
  {
    py::gil_scoped_release release;
    f = st::fit_pod(data, o);
  }
  py::dict d;
  d["status"] = st::to_string(f.status);
  d["link"] = link;
  d["n"] = f.n;
  d["n_hits"] = f.n_hits;
  d["beta0"] = f.beta0;
  d["beta1"] = f.beta1;
  d["cov"] = std::vector<double>(f.cov.begin(), f.cov.end());
  d["mu"] = f.mu;
  d["sigma"] = f.sigma;
  d["log_likelihood"] = f.log_likelihood;
  d["iterations"] = f.iterations;
  d["pod_level"] = f.pod_level;
  d["confidence"] = f.confidence;
  d["a_p"] = f.a_p;
  d["se_log_a_p"] = f.se_log_a_p;
  // a90/95 as analyze writes it (pod.csv a90_95_fraction): the likelihood-ratio
  // bound, the Wald/delta bound beside it; a_p_status says whether the data
  // support them (inside the studied sizes, slope significant).
  const st::PodReported rep = st::pod_reported(f);  // NaN where the data do not support a value
  d["a_p_reported"] = rep.a_p;
  d["a_p_conf"] = rep.a_p_conf_lr;
  d["a_p_conf_method"] = "likelihood_ratio";
  d["a_p_conf_wald"] = rep.a_p_conf_wald;
  d["a_p_status"] = st::reported_status(f);
  d["slope_p_value"] = f.slope_p_value;
  d["separation_severity"] = f.separation_severity;
  d["curve"] = curve_dict(f.curve);
  d["warnings"] = f.warnings;
  return d;
}

py::dict pod_ahat(const Array& a, const Array& ahat, double decision, double pod_level, double confidence,
                  double curve_min, double curve_max, std::size_t points) {
  st::AhatOptions o;
  o.pod_level = pod_level;
  o.confidence = confidence;
  o.curve_min = curve_min;
  o.curve_max = curve_max;
  o.curve_points = points;
  st::AhatFit f;
  {
    py::gil_scoped_release release;
    f = st::fit_ahat(span_of(a), span_of(ahat), decision, o);
  }
  py::dict d;
  d["status"] = st::to_string(f.status);
  d["n"] = f.n;
  d["left_out"] = f.left_out;
  d["b0"] = f.b0;
  d["b1"] = f.b1;
  d["tau"] = f.tau;
  d["r_squared"] = f.r_squared;
  d["decision"] = f.decision;
  d["mu"] = f.mu;
  d["sigma"] = f.sigma;
  d["pod_level"] = f.pod_level;
  d["confidence"] = f.confidence;
  d["a_p"] = f.a_p;
  d["se_log_a_p"] = f.se_log_a_p;
  // As analyze's ahat.csv: a90 and the Wald/delta a90/95 only where the data
  // support them (a_p_status, the hit/miss vocabulary).
  const st::AhatReported rep = st::ahat_reported(f);
  d["a_p_reported"] = rep.a_p;
  d["a_p_conf"] = rep.a_p_conf;
  d["a_p_conf_method"] = "wald";
  d["a_p_conf_unmasked"] = f.a_p_conf;
  d["a_p_status"] = st::reported_status(f);
  d["slope_p_value"] = f.slope_p_value;
  d["severity_min"] = f.severity_min;
  d["severity_max"] = f.severity_max;
  d["pod_at_max"] = f.pod_at_max;
  d["pod_at_max_lower"] = f.pod_at_max_lower;
  d["normality_p"] = f.residuals.normality_p;
  d["variance_p"] = f.residuals.variance_p;
  d["curvature_p"] = f.residuals.curvature_p;
  d["curve"] = curve_dict(f.curve);
  d["warnings"] = f.warnings;
  return d;
}

}  // namespace

void bind_stats(py::module_& m) {
  m.def("stats_threshold", &threshold, py::arg("healthy"), py::arg("far"), py::arg("confidence"));
  m.def("stats_roc", &roc, py::arg("healthy"), py::arg("damaged"), py::arg("far"), py::arg("confidence"),
        py::arg("bootstrap"), py::arg("seed"), py::arg("stream"));
  m.def("stats_pod_hit_miss", &pod_hit_miss, py::arg("severity"), py::arg("hit"), py::arg("link"),
        py::arg("pod_level"), py::arg("confidence"), py::arg("curve_min"), py::arg("curve_max"), py::arg("points"));
  m.def("stats_pod_ahat", &pod_ahat, py::arg("a"), py::arg("ahat"), py::arg("decision"), py::arg("pod_level"),
        py::arg("confidence"), py::arg("curve_min"), py::arg("curve_max"), py::arg("points"));
  m.def("stats_proportion", [](std::size_t k, std::size_t n, double confidence) {
    return proportion_dict(st::proportion_interval(k, n, confidence));
  }, py::arg("successes"), py::arg("trials"), py::arg("confidence"));
}
