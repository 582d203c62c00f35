#include "apps/analyze/analysis_report.hpp"

#include "apps/common/csv_table.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <optional>

namespace driveby::app {

namespace st = driveby::stats;
using nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using Scenario = montecarlo::ScenarioRow;

std::string join(const std::vector<std::string>& v, const char* sep = "; ") {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

/// Three significant digits, for the printed summary.
std::string num(double v, int digits = 3) {
  if (std::isnan(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

json jnum(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

const char* gpd_status(st::GpdStatus g) {
  switch (g) {
    case st::GpdStatus::ok: return "ok";
    case st::GpdStatus::too_few_exceedances: return "too_few_exceedances";
    case st::GpdStatus::degenerate: return "degenerate";
    case st::GpdStatus::failed: return "failed";
  }
  return "failed";
}

const char* interval_name(st::AucInterval i) { return i == st::AucInterval::logit ? "logit" : "clamp"; }


// ---------------------------------------------------------------- rows of each table
/// The variant a row belongs to (its feature name and n).
struct Label {
  std::string_view feature;
  std::uint64_t crossings = 1;
};

struct CrossingRow {
  const Scenario& sc;
  const st::AssessmentRecord& r;
  Label lab;
};
struct DistributionRow {
  const Scenario& sc;
  const st::Kde& kde;
  std::size_t i;
  Label lab;
};
struct SpanRow {
  const Scenario& sc;
  std::size_t frame;
  const st::SpanPoint& p;
  Label lab;
};
struct ThresholdRow {
  const Condition& cd;
  const st::ThresholdResult& t;
  const st::AnalysisOptions& o;
  bool gpd_ok() const { return t.report.tail_fit.status == st::GpdStatus::ok; }
  double gpd(double v) const { return gpd_ok() ? v : kNaN; }
  Label lab;
};
struct RocRow {
  const Scenario& sc;
  std::size_t point;
  const st::RocPoint& p;
  Label lab;
};
struct DamagedRow {
  const Scenario& sc;
  const st::DamagedResult& d;
  double threshold, tolerance;
  const st::AnalysisOptions& o;
  const st::Detection& det() const { return *d.detection; }
  const st::LocalisationSummary* detected() const { return d.detected ? &*d.detected : nullptr; }
  Label lab;
};
struct PodRow {
  const Condition& cd;
  double threshold;
  const st::PodResult& p;
  const st::AnalysisOptions& o;
  double est(double v) const { return p.has_estimates ? v : kNaN; }
  st::PodReported rep() const { return st::pod_reported(p.fit); }
  const st::PodBin* largest() const { return p.bins.empty() ? nullptr : &p.bins.back(); }
  double at_largest(double st::Proportion::*m) const { return largest() ? largest()->rate.*m : kNaN; }
  Label lab;
};
struct PodCurveRow {
  const Condition& cd;
  const st::PodCurvePoint& p;
  Label lab;
};
struct PodDataRow {
  const Condition& cd;
  const st::PodBin& b;
  Label lab;
};

// ---------------------------------------------------------------- field lists
template <class Row>
using Fields = std::vector<CsvField<Row>>;

const Fields<CrossingRow> kCrossings{
    {"scenario", [](const CrossingRow& x) { return CsvCell(x.sc.scenario); }},
    {"sample", [](const CrossingRow& x) { return CsvCell(x.r.sample); }},
    {"severity", [](const CrossingRow& x) { return CsvCell(x.sc.severity); }},
    {"di", [](const CrossingRow& x) { return CsvCell(x.r.di); }},
    {"peak_position", [](const CrossingRow& x) { return CsvCell(x.r.peak_position); }},
};

const Fields<DistributionRow> kDistributions{
    {"scenario", [](const DistributionRow& x) { return CsvCell(x.sc.scenario); }},
    {"x", [](const DistributionRow& x) { return CsvCell(x.kde.x[x.i]); }},
    {"density", [](const DistributionRow& x) { return CsvCell(x.kde.density[x.i]); }},
    {"bandwidth", [](const DistributionRow& x) { return CsvCell(x.kde.bandwidth); }},
};

const Fields<SpanRow> kSpan{
    {"scenario", [](const SpanRow& x) { return CsvCell(x.sc.scenario); }},
    {"frame", [](const SpanRow& x) { return CsvCell(x.frame); }},
    {"position", [](const SpanRow& x) { return CsvCell(x.p.position); }},
    {"n", [](const SpanRow& x) { return CsvCell(x.p.n); }},
    {"mean", [](const SpanRow& x) { return CsvCell(x.p.moments.mean); }},
    {"sd", [](const SpanRow& x) { return CsvCell(x.p.moments.sd); }},
    {"q05", [](const SpanRow& x) { return CsvCell(x.p.q[0]); }},
    {"q25", [](const SpanRow& x) { return CsvCell(x.p.q[1]); }},
    {"q50", [](const SpanRow& x) { return CsvCell(x.p.q[2]); }},
    {"q75", [](const SpanRow& x) { return CsvCell(x.p.q[3]); }},
    {"q95", [](const SpanRow& x) { return CsvCell(x.p.q[4]); }},
};

/// The columns naming a condition, then `rest`.
template <class Row>
Fields<Row> condition_fields(Fields<Row> rest) {
  Fields<Row> f{
      {"speed_kmh", [](const Row& x) { return CsvCell(x.cd.speed); }},
      {"track_class", [](const Row& x) { return CsvCell(x.cd.track); }},
  };
  f.insert(f.end(), rest.begin(), rest.end());
  return f;
}

const Fields<ThresholdRow> kThresholds = condition_fields<ThresholdRow>({
    {"n_null", [](const ThresholdRow& x) { return CsvCell(x.t.report.empirical.n); }},
    {"far", [](const ThresholdRow& x) { return CsvCell(x.o.far); }},
    {"confidence", [](const ThresholdRow& x) { return CsvCell(x.o.confidence); }},
    {"threshold", [](const ThresholdRow& x) { return CsvCell(x.t.report.recommended); }},
    {"source", [](const ThresholdRow& x) { return CsvCell(x.t.report.recommended_source); }},
    {"resolved", [](const ThresholdRow& x) { return CsvCell(x.t.resolved); }},
    {"far_status", [](const ThresholdRow& x) { return CsvCell(x.t.report.far_status); }},
    {"rank", [](const ThresholdRow& x) { return x.t.report.rank ? CsvCell(x.t.report.rank) : CsvCell(std::string()); }},
    {"in_sample_far", [](const ThresholdRow& x) { return CsvCell(x.t.report.far.in_sample_far); }},
    {"expected_far", [](const ThresholdRow& x) { return CsvCell(x.t.report.far.expected_far); }},
    {"far_upper_bound", [](const ThresholdRow& x) { return CsvCell(x.t.report.far.far_upper_bound); }},
    {"n_for_expected_far", [](const ThresholdRow& x) { return CsvCell(x.t.report.n_for_expected); }},
    {"n_for_far_bound", [](const ThresholdRow& x) { return CsvCell(x.t.report.n_for_bound); }},
    {"empirical_quantile", [](const ThresholdRow& x) { return CsvCell(x.t.report.empirical.quantile); }},
    {"bound_available", [](const ThresholdRow& x) { return CsvCell(x.t.report.empirical.bound_available); }},
    {"bound_rank", [](const ThresholdRow& x) { return CsvCell(x.t.report.empirical.bound_rank); }},
    {"upper_bound", [](const ThresholdRow& x) { return CsvCell(x.t.report.empirical.upper_bound); }},
    {"bound_coverage", [](const ThresholdRow& x) { return CsvCell(x.t.report.empirical.bound_coverage); }},
    {"min_n_for_bound", [](const ThresholdRow& x) { return CsvCell(x.t.report.empirical.min_n_for_bound); }},
    {"gpd_status", [](const ThresholdRow& x) { return CsvCell(gpd_status(x.t.report.tail_fit.status)); }},
    {"gpd_u", [](const ThresholdRow& x) { return CsvCell(x.gpd(x.t.report.tail_fit.u)); }},
    {"gpd_exceedances", [](const ThresholdRow& x) { return CsvCell(x.t.report.tail_fit.n_exceed); }},
    {"gpd_xi", [](const ThresholdRow& x) { return CsvCell(x.gpd(x.t.report.tail_fit.xi)); }},
    {"gpd_se_xi", [](const ThresholdRow& x) { return CsvCell(x.gpd(x.t.report.tail_fit.se_xi)); }},
    {"gpd_sigma", [](const ThresholdRow& x) { return CsvCell(x.gpd(x.t.report.tail_fit.sigma)); }},
    {"gpd_se_sigma", [](const ThresholdRow& x) { return CsvCell(x.gpd(x.t.report.tail_fit.se_sigma)); }},
    {"gpd_anderson_darling", [](const ThresholdRow& x) { return CsvCell(x.gpd(x.t.report.tail_fit.anderson_darling)); }},
    {"gpd_ks_p_value", [](const ThresholdRow& x) { return CsvCell(x.gpd(x.t.report.tail_fit.ks_p_value)); }},
    {"gpd_poor_fit", [](const ThresholdRow& x) { return CsvCell(x.gpd_ok() && x.t.report.tail_fit.poor_fit); }},
    {"gpd_few_exceedances", [](const ThresholdRow& x) { return CsvCell(x.t.report.tail_fit.few_exceedances); }},
    {"gpd_shape_at_bound", [](const ThresholdRow& x) { return CsvCell(x.gpd_ok() && x.t.report.tail_fit.shape_at_bound); }},
    {"gpd_threshold", [](const ThresholdRow& x) { return CsvCell(x.t.report.tail ? x.t.report.tail->threshold : kNaN); }},
    {"gpd_se", [](const ThresholdRow& x) { return CsvCell(x.t.report.tail ? x.t.report.tail->se : kNaN); }},
    {"gpd_upper_bound", [](const ThresholdRow& x) { return CsvCell(x.t.report.tail ? x.t.report.tail->upper_bound : kNaN); }},
    {"gpd_extrapolated", [](const ThresholdRow& x) { return CsvCell(x.t.report.tail ? x.t.report.tail->extrapolated : false); }},
    {"null_mean", [](const ThresholdRow& x) { return CsvCell(x.t.null.mean); }},
    {"null_sd", [](const ThresholdRow& x) { return CsvCell(x.t.null.sd); }},
    {"null_max", [](const ThresholdRow& x) { return CsvCell(x.t.null.max); }},
    {"warnings", [](const ThresholdRow& x) { return CsvCell(join(x.t.warnings)); }},
});

/// The columns naming a scenario, then `rest`.
template <class Row>
Fields<Row> scenario_fields(Fields<Row> rest) {
  Fields<Row> f{
      {"scenario", [](const Row& x) { return CsvCell(x.sc.scenario); }},
      {"damage", [](const Row& x) { return CsvCell(x.sc.damage); }},
      {"speed_kmh", [](const Row& x) { return CsvCell(x.sc.speed_kmh); }},
      {"track_class", [](const Row& x) { return CsvCell(x.sc.track_class); }},
      {"severity", [](const Row& x) { return CsvCell(x.sc.severity); }},
  };
  f.insert(f.end(), rest.begin(), rest.end());
  return f;
}

const Fields<RocRow> kRoc = scenario_fields<RocRow>({
    {"point", [](const RocRow& x) { return CsvCell(x.point); }},
    {"threshold", [](const RocRow& x) { return CsvCell(x.p.threshold); }},
    {"fpr", [](const RocRow& x) { return CsvCell(x.p.fpr); }},
    {"tpr", [](const RocRow& x) { return CsvCell(x.p.tpr); }},
});

const Fields<DamagedRow> kAuc = scenario_fields<DamagedRow>({
    {"position", [](const DamagedRow& x) { return CsvCell(x.sc.position); }},
    {"n_damaged", [](const DamagedRow& x) { return CsvCell(x.det().auc.n_pos); }},
    {"n_healthy", [](const DamagedRow& x) { return CsvCell(x.det().auc.n_neg); }},
    {"auc", [](const DamagedRow& x) { return CsvCell(x.det().auc.auc); }},
    {"delong_se", [](const DamagedRow& x) { return CsvCell(x.det().auc.delong_se); }},
    {"delong_lower", [](const DamagedRow& x) { return CsvCell(x.det().auc.delong_lower); }},
    {"delong_upper", [](const DamagedRow& x) { return CsvCell(x.det().auc.delong_upper); }},
    {"delong_interval", [](const DamagedRow& x) { return CsvCell(interval_name(x.det().auc.interval)); }},
    {"hanley_mcneil_se", [](const DamagedRow& x) { return CsvCell(x.det().auc.hanley_mcneil_se); }},
    {"bootstrap_replicates", [](const DamagedRow& x) { return CsvCell(x.det().auc.bootstrap_replicates); }},
    {"bootstrap_se", [](const DamagedRow& x) { return CsvCell(x.det().auc.bootstrap_se); }},
    {"bootstrap_lower", [](const DamagedRow& x) { return CsvCell(x.det().auc.bootstrap_lower); }},
    {"bootstrap_upper", [](const DamagedRow& x) { return CsvCell(x.det().auc.bootstrap_upper); }},
    {"far", [](const DamagedRow& x) { return CsvCell(x.o.far); }},
    {"tpr_at_far", [](const DamagedRow& x) { return CsvCell(x.det().at_far.tpr); }},
    {"fpr_at_far", [](const DamagedRow& x) { return CsvCell(x.det().at_far.fpr); }},
    {"roc_threshold_at_far", [](const DamagedRow& x) { return CsvCell(x.det().at_far.threshold); }},
    {"tpr_at_far_interpolated", [](const DamagedRow& x) { return CsvCell(x.det().at_far.tpr_interpolated); }},
    {"null_threshold", [](const DamagedRow& x) { return CsvCell(x.threshold); }},
    {"detection_rate", [](const DamagedRow& x) { return CsvCell(x.det().rate.estimate); }},
    {"detection_lower", [](const DamagedRow& x) { return CsvCell(x.det().rate.wilson_lower); }},
    {"detection_upper", [](const DamagedRow& x) { return CsvCell(x.det().rate.wilson_upper); }},
    {"di_mean", [](const DamagedRow& x) { return CsvCell(x.det().damaged.mean); }},
    {"di_sd", [](const DamagedRow& x) { return CsvCell(x.det().damaged.sd); }},
    {"null_mean", [](const DamagedRow& x) { return CsvCell(x.det().null.mean); }},
    {"warnings", [](const DamagedRow& x) { return CsvCell(join(x.det().auc.warnings)); }},
});

const Fields<DamagedRow> kLocalisation = scenario_fields<DamagedRow>({
    {"true_position", [](const DamagedRow& x) { return CsvCell(x.sc.position); }},
    {"tolerance", [](const DamagedRow& x) { return CsvCell(x.tolerance); }},
    {"n", [](const DamagedRow& x) { return CsvCell(x.d.localisation.n); }},
    {"mean_error", [](const DamagedRow& x) { return CsvCell(x.d.localisation.mean_error); }},
    {"sd_error", [](const DamagedRow& x) { return CsvCell(x.d.localisation.sd_error); }},
    {"median_error", [](const DamagedRow& x) { return CsvCell(x.d.localisation.median_error); }},
    {"rmse", [](const DamagedRow& x) { return CsvCell(x.d.localisation.rmse); }},
    {"max_abs_error", [](const DamagedRow& x) { return CsvCell(x.d.localisation.max_abs_error); }},
    {"abs_error_q50", [](const DamagedRow& x) { return CsvCell(x.d.localisation.abs_error_quantiles[0].second); }},
    {"abs_error_q90", [](const DamagedRow& x) { return CsvCell(x.d.localisation.abs_error_quantiles[1].second); }},
    {"abs_error_q95", [](const DamagedRow& x) { return CsvCell(x.d.localisation.abs_error_quantiles[2].second); }},
    {"within", [](const DamagedRow& x) { return CsvCell(x.d.localisation.within_tolerance.successes); }},
    {"p_within", [](const DamagedRow& x) { return CsvCell(x.d.localisation.within_tolerance.estimate); }},
    {"wilson_lower", [](const DamagedRow& x) { return CsvCell(x.d.localisation.within_tolerance.wilson_lower); }},
    {"wilson_upper", [](const DamagedRow& x) { return CsvCell(x.d.localisation.within_tolerance.wilson_upper); }},
    {"exact_lower", [](const DamagedRow& x) { return CsvCell(x.d.localisation.within_tolerance.exact_lower); }},
    {"exact_upper", [](const DamagedRow& x) { return CsvCell(x.d.localisation.within_tolerance.exact_upper); }},
    {"detected_n", [](const DamagedRow& x) { return CsvCell(x.detected() ? x.detected()->n : std::size_t{0}); }},
    {"detected_within",
     [](const DamagedRow& x) { return CsvCell(x.detected() ? x.detected()->within_tolerance.successes : std::size_t{0}); }},
    {"detected_p_within",
     [](const DamagedRow& x) { return CsvCell(x.detected() ? x.detected()->within_tolerance.estimate : kNaN); }},
    {"detected_wilson_lower",
     [](const DamagedRow& x) { return CsvCell(x.detected() ? x.detected()->within_tolerance.wilson_lower : kNaN); }},
    {"detected_wilson_upper",
     [](const DamagedRow& x) { return CsvCell(x.detected() ? x.detected()->within_tolerance.wilson_upper : kNaN); }},
});

const Fields<PodRow> kPod = condition_fields<PodRow>({
    {"threshold", [](const PodRow& x) { return CsvCell(x.threshold); }},
    {"n", [](const PodRow& x) { return CsvCell(x.p.fit.n); }},
    {"n_hits", [](const PodRow& x) { return CsvCell(x.p.fit.n_hits); }},
    {"severities", [](const PodRow& x) { return CsvCell(x.p.bins.size()); }},
    {"status", [](const PodRow& x) { return CsvCell(st::to_string(x.p.fit.status)); }},
    {"link", [](const PodRow& x) { return CsvCell(st::to_string(x.o.pod_link)); }},
    {"beta0", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.beta0)); }},
    {"beta1", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.beta1)); }},
    {"mu", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.mu)); }},
    {"sigma", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.sigma)); }},
    {"cov_beta0", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.cov[0])); }},
    {"cov_beta01", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.cov[1])); }},
    {"cov_beta1", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.cov[3])); }},
    {"log_likelihood", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.log_likelihood)); }},
    {"iterations", [](const PodRow& x) { return CsvCell(x.p.fit.iterations); }},
    {"log_likelihood_null", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.log_likelihood_null)); }},
    {"slope_p_value", [](const PodRow& x) { return CsvCell(x.est(x.p.fit.slope_p_value)); }},
    {"severity_min_fraction", [](const PodRow& x) { return CsvCell(x.p.fit.severity_min); }},
    {"severity_max_fraction", [](const PodRow& x) { return CsvCell(x.p.fit.severity_max); }},
    {"a90_status", [](const PodRow& x) { return CsvCell(st::reported_status(x.p.fit)); }},
    {"a90_fraction", [](const PodRow& x) { return CsvCell(x.rep().a_p); }},
    {"se_log_a90", [](const PodRow& x) { return CsvCell(std::isfinite(x.rep().a_p) ? x.p.fit.se_log_a_p : kNaN); }},
    {"a90_95_method", [](const PodRow&) { return CsvCell("likelihood_ratio"); }},
    {"a90_95_fraction", [](const PodRow& x) { return CsvCell(x.rep().a_p_conf_lr); }},
    {"a90_95_wald_fraction", [](const PodRow& x) { return CsvCell(x.rep().a_p_conf_wald); }},
    {"a90_95_band_fraction", [](const PodRow& x) { return CsvCell(x.rep().a_p_conf_band); }},
    {"separation_fraction", [](const PodRow& x) { return CsvCell(x.p.fit.separation_severity); }},
    {"largest_severity_fraction", [](const PodRow& x) { return CsvCell(x.largest() ? x.largest()->severity : kNaN); }},
    {"n_at_largest", [](const PodRow& x) { return CsvCell(x.largest() ? x.largest()->n : std::size_t{0}); }},
    {"hits_at_largest", [](const PodRow& x) { return CsvCell(x.largest() ? x.largest()->hits : std::size_t{0}); }},
    {"hit_rate_at_largest", [](const PodRow& x) { return CsvCell(x.at_largest(&st::Proportion::estimate)); }},
    {"hit_rate_at_largest_lower", [](const PodRow& x) { return CsvCell(x.at_largest(&st::Proportion::exact_lower)); }},
    {"hit_rate_at_largest_upper", [](const PodRow& x) { return CsvCell(x.at_largest(&st::Proportion::exact_upper)); }},
    {"warnings", [](const PodRow& x) { return CsvCell(join(x.p.warnings)); }},
});

const Fields<PodCurveRow> kPodCurve = condition_fields<PodCurveRow>({
    {"severity", [](const PodCurveRow& x) { return CsvCell(x.p.severity); }},
    {"pod", [](const PodCurveRow& x) { return CsvCell(x.p.pod); }},
    {"lower", [](const PodCurveRow& x) { return CsvCell(x.p.lower); }},
    {"upper", [](const PodCurveRow& x) { return CsvCell(x.p.upper); }},
});

const Fields<PodDataRow> kPodData = condition_fields<PodDataRow>({
    {"severity", [](const PodDataRow& x) { return CsvCell(x.b.severity); }},
    {"n", [](const PodDataRow& x) { return CsvCell(x.b.n); }},
    {"hits", [](const PodDataRow& x) { return CsvCell(x.b.hits); }},
    {"hit_rate", [](const PodDataRow& x) { return CsvCell(x.b.rate.estimate); }},
    {"wilson_lower", [](const PodDataRow& x) { return CsvCell(x.b.rate.wilson_lower); }},
    {"wilson_upper", [](const PodDataRow& x) { return CsvCell(x.b.rate.wilson_upper); }},
});

/// `f` led by the variant's columns when the study has variants to tell
/// apart (as samples.csv: more than one, or one not named default or n != 1).
template <class Row>
Fields<Row> labelled(const Fields<Row>& f, bool show) {
  if (!show) return f;
  Fields<Row> g{
      {"feature", [](const Row& x) { return CsvCell(std::string(x.lab.feature)); }},
      {"crossings", [](const Row& x) { return CsvCell(x.lab.crossings); }},
  };
  g.insert(g.end(), f.begin(), f.end());
  return g;
}

/// A table being filled: its field list and its text so far.
template <class Row>
struct Table {
  Fields<Row> fields;
  std::string text = csv_header(fields);
  void add(const Row& r) { csv_append(text, fields, r); }
};

const Condition& condition_of(const AnalysisContext& c, std::size_t scenario) {
  return c.study.conditions[c.study.condition_of[scenario]];
}

bool show_labels(const AnalysisContext& c, const st::AnalysisResult& r) {
  return c.study.labelled || r.variants.size() > 1 || c.input.features.at(r.variants.at(0).feature) != "default" ||
         r.variants[0].crossings != 1;
}

Label label_of(const AnalysisContext& c, const st::Variant& v) { return {c.input.features.at(v.feature), v.crossings}; }

/// A group's condition, and its variant when there are several to tell apart.
std::string group_text(const AnalysisContext& c, const st::AnalysisResult& r, std::size_t g) {
  std::string t = c.study.conditions[r.group_condition(g)].text();
  if (show_labels(c, r)) {
    const Label l = label_of(c, r.group_variant(g));
    t += ", feature " + std::string(l.feature) + ", n = " + std::to_string(l.crossings);
  }
  return t;
}

/// The group (condition x variant) of a damaged cell.
std::size_t group_of(const AnalysisContext& c, const st::AnalysisResult& r, std::size_t cell) {
  return r.group_of_cell(cell, c.study.condition_of[r.cell_scenario(cell)]);
}

struct FrontierRow {
  const Scenario& sc;
  const st::DamagedResult& d;
  const st::FrontierSeries& series;
  double threshold;
  const st::AnalysisOptions& o;
  Label lab;
  std::string score;  ///< [scores]: the score this row summarises
  const st::Detection& det() const { return *d.detection; }
};

const Fields<FrontierRow> kFrontier{
    {"speed_kmh", [](const FrontierRow& x) { return CsvCell(x.sc.speed_kmh); }},
    {"track_class", [](const FrontierRow& x) { return CsvCell(x.sc.track_class); }},
    {"feature", [](const FrontierRow& x) { return CsvCell(std::string(x.lab.feature)); }},
    {"scenario", [](const FrontierRow& x) { return CsvCell(x.sc.scenario); }},
    {"damage", [](const FrontierRow& x) { return CsvCell(x.sc.damage); }},
    {"severity", [](const FrontierRow& x) { return CsvCell(x.sc.severity); }},
    {"position", [](const FrontierRow& x) { return CsvCell(x.sc.position); }},
    {"crossings", [](const FrontierRow& x) { return CsvCell(x.lab.crossings); }},
    {"n_damaged", [](const FrontierRow& x) { return CsvCell(x.det().auc.n_pos); }},
    {"n_healthy", [](const FrontierRow& x) { return CsvCell(x.det().auc.n_neg); }},
    {"auc", [](const FrontierRow& x) { return CsvCell(x.det().auc.auc); }},
    {"auc_lower", [](const FrontierRow& x) { return CsvCell(x.det().auc.delong_lower); }},
    {"auc_upper", [](const FrontierRow& x) { return CsvCell(x.det().auc.delong_upper); }},
    {"far", [](const FrontierRow& x) { return CsvCell(x.o.far); }},
    {"null_threshold", [](const FrontierRow& x) { return CsvCell(x.threshold); }},
    {"detected", [](const FrontierRow& x) { return CsvCell(x.det().rate.successes); }},
    {"detection_rate", [](const FrontierRow& x) { return CsvCell(x.det().rate.estimate); }},
    {"detection_lower", [](const FrontierRow& x) { return CsvCell(x.det().rate.exact_lower); }},
    {"detection_upper", [](const FrontierRow& x) { return CsvCell(x.det().rate.exact_upper); }},
    {"confidence", [](const FrontierRow& x) { return CsvCell(x.o.confidence); }},
    {"pod", [](const FrontierRow& x) { return CsvCell(x.o.frontier_pod); }},
    {"crossings_needed", [](const FrontierRow& x) {
       return x.series.crossings_needed ? CsvCell(*x.series.crossings_needed) : CsvCell(std::string());
     }},
};

/// The DI-maximum localisation beside the zmax one, as DamagedRow sees it.
st::DamagedResult as_max(const st::DamagedResult& d) {
  st::DamagedResult m = d;
  m.localisation = *d.max_localisation;
  m.detected = d.max_detected;
  return m;
}

const char* kSummaryColumn = "summary";

}  // namespace

std::vector<std::pair<std::string, std::string>> analysis_tables(const AnalysisContext& c,
                                                                  const st::AnalysisResult& r) {
  const auto& scen = c.study.scenarios;
  const bool show = show_labels(c, r);
  Table<CrossingRow> crossings{labelled(kCrossings, show)};
  Table<DistributionRow> dist{labelled(kDistributions, show)};
  Table<SpanRow> span{labelled(kSpan, show)};
  for (std::size_t cell = 0; cell < r.scenarios.size(); ++cell) {
    const Scenario& sc = scen[r.cell_scenario(cell)];
    const Label lab = label_of(c, r.cell_variant(cell));
    const st::ScenarioResult& sr = r.scenarios[cell];
    for (std::size_t i : sr.records) crossings.add({sc, c.input.records[i], lab});
    if (sr.records.empty()) continue;
    for (std::size_t i = 0; i < sr.kde.x.size(); ++i) dist.add({sc, sr.kde, i, lab});
    for (std::size_t f = 0; f < sr.span.size(); ++f) span.add({sc, f, sr.span[f], lab});
  }
  Table<ThresholdRow> thr{labelled(kThresholds, show)};
  for (std::size_t k = 0; k < r.conditions.size(); ++k)
    if (r.conditions[k].threshold)
      thr.add({c.study.conditions[r.group_condition(k)], *r.conditions[k].threshold, c.options,
               label_of(c, r.group_variant(k))});
  // zmax: localisation.csv gains a summary column, a row for zmax and one
  // for the DI maximum per damaged cell.
  const bool both = !r.damaged.empty() && r.damaged.front().max_localisation.has_value();
  Fields<DamagedRow> loc_fields = labelled(kLocalisation, show);
  if (both)
    loc_fields.insert(loc_fields.begin(), {kSummaryColumn, [s = c.summary](const DamagedRow& x) {
                                             return CsvCell(x.d.max_localisation ? s : std::string("max"));
                                           }});
  Table<RocRow> roc{labelled(kRoc, show)};
  Table<DamagedRow> auc{labelled(kAuc, show)}, loc{loc_fields};
  for (const auto& d : r.damaged) {
    const Scenario& sc = scen[r.cell_scenario(d.scenario)];
    const Label lab = label_of(c, r.cell_variant(d.scenario));
    const DamagedRow row{sc, d, r.conditions[group_of(c, r, d.scenario)].threshold_value(), r.tolerance, c.options, lab};
    loc.add(row);
    if (d.max_localisation) {
      st::DamagedResult m = as_max(d);
      m.max_localisation.reset();
      loc.add({sc, m, row.threshold, r.tolerance, c.options, lab});
    }
    if (!d.detection) continue;
    for (std::size_t i = 0; i < d.detection->roc.points.size(); ++i)
      roc.add({sc, i, d.detection->roc.points[i], lab});
    auc.add(row);
  }
  Table<PodRow> pod{labelled(kPod, show)};
  Table<PodCurveRow> podc{labelled(kPodCurve, show)};
  Table<PodDataRow> podd{labelled(kPodData, show)};
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    const auto& cr = r.conditions[k];
    if (!cr.pod) continue;
    const Condition& cd = c.study.conditions[r.group_condition(k)];
    const Label lab = label_of(c, r.group_variant(k));
    for (const auto& b : cr.pod->bins) podd.add({cd, b, lab});
    pod.add({cd, cr.threshold_value(), *cr.pod, c.options, lab});
    if (cr.pod->has_estimates)
      for (const auto& p : cr.pod->fit.curve) podc.add({cd, p, lab});
  }
  Fields<FrontierRow> front_fields = kFrontier;
  if (!c.frontier_scores.empty())
    front_fields.insert(front_fields.begin(), {"score", [](const FrontierRow& x) { return CsvCell(x.score); }});
  Table<FrontierRow> front{front_fields};
  auto add_frontier = [&](const st::AnalysisResult& res, const std::string& score) {
    for (const auto& fs : res.frontier)
      for (std::size_t k : fs.damaged) {
        const auto& d = res.damaged[k];
        front.add({scen[fs.scenario], d, fs, res.conditions[group_of(c, res, d.scenario)].threshold_value(), c.options,
                   label_of(c, res.cell_variant(d.scenario)), score});
      }
  };
  if (c.frontier_scores.empty()) add_frontier(r, "");
  for (const auto& [score, res] : c.frontier_scores) add_frontier(*res, score);
  return {{"roc.csv", roc.text},           {"auc.csv", auc.text},         {"thresholds.csv", thr.text},
          {"pod.csv", pod.text},           {"pod_curve.csv", podc.text},  {"pod_data.csv", podd.text},
          {"localisation.csv", loc.text},  {"assessments.csv", crossings.text}, {"distributions.csv", dist.text},
          {"span.csv", span.text},         {"frontier.csv", front.text}};
}

std::vector<std::string> analysis_warnings(const AnalysisContext& c, const st::AnalysisResult& r) {
  std::vector<std::string> w = c.study.warnings;
  const auto& scen = c.study.scenarios;
  const bool show = show_labels(c, r);
  auto cell_text = [&](std::size_t cell) {
    const Scenario& sc = scen[r.cell_scenario(cell)];
    std::string t = "scenario " + std::to_string(sc.scenario);
    if (show) {
      const Label l = label_of(c, r.cell_variant(cell));
      t += " (feature " + std::string(l.feature) + ", n = " + std::to_string(l.crossings) + ")";
    }
    return t;
  };
  for (std::size_t s = 0; s < r.scenarios.size(); ++s)
    if (r.scenarios[s].records.empty())
      w.push_back(cell_text(s) + " (" + scen[r.cell_scenario(s)].damage + ") has no samples");
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    const auto& cr = r.conditions[k];
    if (!cr.threshold) {
      if (cr.has_damaged)
        w.push_back("no healthy samples at " + group_text(c, r, k) + ": no threshold, ROC or POD for its scenarios");
      continue;
    }
    for (const auto& x : cr.threshold->warnings) w.push_back(group_text(c, r, k) + ": threshold: " + x);
  }
  for (const auto& d : r.damaged)
    if (d.detection)
      for (const auto& x : d.detection->auc.warnings) w.push_back(cell_text(d.scenario) + ": AUC: " + x);
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    const auto& cr = r.conditions[k];
    if (!cr.pod) continue;
    // A fit without an estimate says why in its own warnings.
    if (cr.pod->fit.status == st::PodStatus::ok && cr.pod->fit.a_p_status != st::PodApStatus::ok)
      w.push_back(group_text(c, r, k) + ": POD: " + st::reported_status(cr.pod->fit));
    for (const auto& x : cr.pod->warnings) w.push_back(group_text(c, r, k) + ": POD: " + x);
  }
  for (const auto& x : c.extra_warnings) w.push_back(x);
  return w;
}

json analysis_report(const AnalysisContext& c, const st::AnalysisResult& r, const std::vector<std::string>& outputs,
                     const std::vector<std::string>& warnings) {
  const auto& meta = c.study.meta;
  const auto& o = c.options;
  json report;
  report["driveby_version"] = DRIVEBY_VERSION;
  report["inputs"] = {{"study_dir", c.study_dir},
                      {"study_hash", meta["study_hash"]},
                      {"study_file", meta.value("study_file", std::string())},
                      {"study_status", meta.value("status", std::string("unknown"))},
                      {"seed", o.seed},
                      {"frames", meta["frames"]},
                      {"reference", meta.value("reference", json::object())},
                      {"samples_analysed", c.study.samples()},
                      {"samples_failed", c.study.failed},
                      {"far", o.far},
                      {"summary", c.summary},
                      {"summary_axis", c.summary_axis},
                      {"confidence", o.confidence},
                      {"tolerance_m", r.tolerance},
                      {"tolerance_default", !o.tolerance.has_value()},
                      {"bootstrap_replicates", o.bootstrap_replicates},
                      {"bootstrap_seed", o.seed},
                      {"pod_link", st::to_string(o.pod_link)},
                      {"pod_level", o.pod_level}};
  report["inputs"]["pod"] = o.frontier_pod;
  if (!c.frontier_scores.empty() || c.score != "di") report["inputs"]["score"] = c.score;
  const auto& scen = c.study.scenarios;
  const bool show = show_labels(c, r);
  // The variant keys lead an entry when the study has variants to tell apart.
  auto tag = [&](json j, const st::Variant& v) {
    if (!show) return j;
    json t = {{"feature", c.input.features.at(v.feature)}, {"crossings", v.crossings}};
    t.update(j);
    return t;
  };
  json jsc = json::array();
  for (std::size_t s = 0; s < r.scenarios.size(); ++s) {
    const Scenario& sc = scen[r.cell_scenario(s)];
    const st::ScenarioResult& sr = r.scenarios[s];
    json j = {{"scenario", sc.scenario},        {"damage", sc.damage},
              {"speed_kmh", sc.speed_kmh},      {"track_class", sc.track_class},
              {"severity", sc.severity},        {"position", jnum(sc.position)},
              {"length", jnum(sc.length)},      {"regions", sc.regions},
              {"healthy", sc.healthy()},        {"condition", condition_of(c, r.cell_scenario(s)).label()},
              {"samples", sr.records.size()}};
    if (!sr.records.empty()) {
      j["di_mean"] = jnum(sr.moments.mean);
      j["di_sd"] = jnum(sr.moments.sd);
      j["di_min"] = sr.moments.min;
      j["di_max"] = sr.moments.max;
    }
    // A random damage case: severity and position above describe its
    // support (scenarios.csv), not one damage; figures label it as drawn.
    if (sc.scenario < c.study.scenario_random.size() && c.study.scenario_random[sc.scenario]) j["random"] = true;
    jsc.push_back(tag(j, r.cell_variant(s)));
  }
  report["scenarios"] = jsc;

  json jthr = json::array();
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    if (!r.conditions[k].threshold) continue;
    const Condition& cd = c.study.conditions[r.group_condition(k)];
    const st::ThresholdResult& t = *r.conditions[k].threshold;
    const auto& e = t.report.empirical;
    const auto& g = t.report.tail_fit;
    const auto& tail = t.report.tail;
    const bool gok = g.status == st::GpdStatus::ok;
    jthr.push_back(tag({{"speed_kmh", cd.speed},
                    {"track_class", cd.track},
                    {"n_null", e.n},
                    {"threshold", t.report.recommended},
                    {"source", t.report.recommended_source},
                    {"resolved_by_sample", t.resolved},
                    {"far_status", t.report.far_status},
                    {"rank", t.report.rank ? json(t.report.rank) : json(nullptr)},
                    {"false_alarm_rate", {{"asked", o.far},
                                          {"in_sample", t.report.far.in_sample_far},
                                          {"expected", t.report.far.expected_far},
                                          {"upper_bound", t.report.far.far_upper_bound},
                                          {"confidence", o.confidence},
                                          {"n_for_expected", t.report.n_for_expected},
                                          {"n_for_bound", t.report.n_for_bound}}},
                    {"empirical", {{"quantile", e.quantile},
                                   {"bound_available", e.bound_available},
                                   {"bound_rank", e.bound_rank},
                                   {"upper_bound", jnum(e.upper_bound)},
                                   {"bound_coverage", jnum(e.bound_coverage)},
                                   {"min_n_for_bound", e.min_n_for_bound}}},
                    {"gpd", {{"status", gpd_status(g.status)},
                             {"u", jnum(gok ? g.u : kNaN)},
                             {"exceedances", g.n_exceed},
                             {"xi", jnum(gok ? g.xi : kNaN)},
                             {"se_xi", jnum(gok ? g.se_xi : kNaN)},
                             {"sigma", jnum(gok ? g.sigma : kNaN)},
                             {"se_sigma", jnum(gok ? g.se_sigma : kNaN)},
                             {"anderson_darling", jnum(gok ? g.anderson_darling : kNaN)},
                             {"ks_p_value", jnum(gok ? g.ks_p_value : kNaN)},
                             {"poor_fit", gok && g.poor_fit},
                             {"few_exceedances", g.few_exceedances},
                             {"shape_at_bound", gok && g.shape_at_bound},
                             {"threshold", jnum(tail ? tail->threshold : kNaN)},
                             {"se", jnum(tail ? tail->se : kNaN)},
                             {"upper_bound", jnum(tail ? tail->upper_bound : kNaN)},
                             {"extrapolated", tail ? tail->extrapolated : false}}},
                    {"null_mean", jnum(t.null.mean)},
                    {"null_sd", jnum(t.null.sd)},
                    {"null_max", t.null.max},
                    {"warnings", t.warnings}},
                       r.group_variant(k)));
  }
  report["thresholds"] = jthr;

  json jauc = json::array(), jloc = json::array();
  for (const auto& d : r.damaged) {
    const Scenario& sc = scen[r.cell_scenario(d.scenario)];
    const st::Variant& v = r.cell_variant(d.scenario);
    const auto& l = d.localisation;
    const auto& w = l.within_tolerance;
    const st::LocalisationSummary* ld = d.detected ? &*d.detected : nullptr;
    json jl = tag({{"scenario", sc.scenario},
                    {"damage", sc.damage},
                    {"true_position", sc.position},
                    {"tolerance", r.tolerance},
                    {"n", l.n},
                    {"mean_error", l.mean_error},
                    {"sd_error", jnum(l.sd_error)},
                    {"median_error", l.median_error},
                    {"rmse", l.rmse},
                    {"max_abs_error", l.max_abs_error},
                    {"abs_error_quantiles", {{"0.5", l.abs_error_quantiles[0].second},
                                             {"0.9", l.abs_error_quantiles[1].second},
                                             {"0.95", l.abs_error_quantiles[2].second}}},
                    {"p_within", w.estimate},
                    {"wilson", {w.wilson_lower, w.wilson_upper}},
                    {"clopper_pearson", {w.exact_lower, w.exact_upper}},
                    {"detected_n", ld ? ld->n : 0},
                    {"detected_p_within", jnum(ld ? ld->within_tolerance.estimate : kNaN)}},
                  v);
    if (d.max_localisation) {
      const auto& m = *d.max_localisation;
      jl["summary"] = c.summary;
      jl["max"] = {{"n", m.n},
                   {"mean_error", m.mean_error},
                   {"sd_error", jnum(m.sd_error)},
                   {"median_error", m.median_error},
                   {"rmse", m.rmse},
                   {"p_within", m.within_tolerance.estimate},
                   {"clopper_pearson", {m.within_tolerance.exact_lower, m.within_tolerance.exact_upper}}};
    }
    jloc.push_back(jl);
    if (!d.detection) continue;
    const st::AucResult& A = d.detection->auc;
    const st::OperatingPoint& op = d.detection->at_far;
    const st::Proportion& det = d.detection->rate;
    jauc.push_back(tag({{"scenario", sc.scenario},
                    {"damage", sc.damage},
                    {"speed_kmh", sc.speed_kmh},
                    {"track_class", sc.track_class},
                    {"severity", sc.severity},
                    {"n_damaged", A.n_pos},
                    {"n_healthy", A.n_neg},
                    {"auc", A.auc},
                    {"delong", {{"se", jnum(A.delong_se)},
                                {"lower", jnum(A.delong_lower)},
                                {"upper", jnum(A.delong_upper)},
                                {"interval", interval_name(A.interval)}}},
                    {"hanley_mcneil_se", jnum(A.hanley_mcneil_se)},
                    {"bootstrap", {{"replicates", A.bootstrap_replicates},
                                   {"se", jnum(A.bootstrap_se)},
                                   {"lower", jnum(A.bootstrap_lower)},
                                   {"upper", jnum(A.bootstrap_upper)}}},
                    {"at_far", {{"far", o.far},
                                {"tpr", op.tpr},
                                {"fpr", op.fpr},
                                {"roc_threshold", jnum(op.threshold)},
                                {"tpr_interpolated", op.tpr_interpolated}}},
                    {"null_threshold", r.conditions[group_of(c, r, d.scenario)].threshold_value()},
                    {"detection_rate", {{"estimate", det.estimate},
                                        {"wilson", {det.wilson_lower, det.wilson_upper}},
                                        {"clopper_pearson", {det.exact_lower, det.exact_upper}}}},
                    {"warnings", A.warnings}},
                       v));
  }
  report["auc"] = jauc;
  report["localisation"] = jloc;

  json jpod = json::array();
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    const auto& cr = r.conditions[k];
    if (!cr.pod) continue;
    const Condition& cd = c.study.conditions[r.group_condition(k)];
    const st::PodResult& p = *cr.pod;
    const st::PodFit& f = p.fit;
    auto est = [&](double v) { return jnum(p.has_estimates ? v : kNaN); };
    const st::PodReported rp = st::pod_reported(f);
    jpod.push_back(tag({{"speed_kmh", cd.speed},
                    {"track_class", cd.track},
                    {"threshold", cr.threshold_value()},
                    {"n", f.n},
                    {"n_hits", f.n_hits},
                    {"severities", p.bins.size()},
                    {"status", st::to_string(f.status)},
                    {"link", st::to_string(o.pod_link)},
                    {"beta0", est(f.beta0)},
                    {"beta1", est(f.beta1)},
                    {"mu", est(f.mu)},
                    {"sigma", est(f.sigma)},
                    {"severity_unit", "stiffness-loss fraction f_sr"},
                    {"severity_min", jnum(f.severity_min)},
                    {"severity_max", jnum(f.severity_max)},
                    {"slope_p_value", est(f.slope_p_value)},
                    {"a90_status", st::reported_status(f)},
                    {"a90", jnum(rp.a_p)},
                    {"a90_95", jnum(rp.a_p_conf_lr)},
                    {"a90_95_method", "likelihood_ratio"},
                    {"a90_95_wald", jnum(rp.a_p_conf_wald)},
                    {"a90_95_band", jnum(rp.a_p_conf_band)},
                    {"separation_severity", jnum(f.separation_severity)},
                    {"largest_severity",
                     p.bins.empty() ? json(nullptr)
                                    : json{{"severity", p.bins.back().severity},
                                           {"n", p.bins.back().n},
                                           {"hits", p.bins.back().hits},
                                           {"hit_rate", p.bins.back().rate.estimate},
                                           {"clopper_pearson", {p.bins.back().rate.exact_lower,
                                                                p.bins.back().rate.exact_upper}}}},
                    {"warnings", p.warnings}},
                       r.group_variant(k)));
  }
  report["pod"] = jpod;
  json jfr = json::array();
  for (const auto& fs : r.frontier) {
    json pts = json::array();
    for (std::size_t k : fs.damaged) {
      const auto& det = *r.damaged[k].detection;
      pts.push_back({{"crossings", r.cell_variant(r.damaged[k].scenario).crossings},
                     {"auc", det.auc.auc},
                     {"auc_delong", {jnum(det.auc.delong_lower), jnum(det.auc.delong_upper)}},
                     {"detection_rate", det.rate.estimate},
                     {"clopper_pearson", {det.rate.exact_lower, det.rate.exact_upper}}});
    }
    const Scenario& sc = scen[fs.scenario];
    jfr.push_back({{"scenario", sc.scenario},
                   {"damage", sc.damage},
                   {"speed_kmh", sc.speed_kmh},
                   {"track_class", sc.track_class},
                   {"feature", c.input.features.at(fs.feature)},
                   {"points", pts},
                   {"crossings_needed", fs.crossings_needed ? json(*fs.crossings_needed) : json(nullptr)}});
  }
  report["frontier"] = jfr;
  report["outputs"] = outputs;
  report["warnings"] = warnings;
  report["figures"] = {{"status", c.no_figures ? "skipped" : "pending"}, {"files", json::array()}};
  return report;
}

namespace {

/// The score a threshold applies to, as the summary names it.
std::string score_name(const AnalysisContext& c) {
  if (c.summary == "zmax") return c.score == "di" ? "zmax" : c.score + " zmax";
  return c.score == "di" ? "DI" : c.score;
}

/// One threshold and what the healthy values certify about its false-alarm rate.
std::string threshold_text(const st::ThresholdResult& t, const st::AnalysisOptions& o, const std::string& score) {
  const auto& rep = t.report;
  const std::size_t n = rep.empirical.n;
  std::string s = "healthy n = " + std::to_string(n) + ", threshold " + num(rep.recommended, 6) + " (alarm iff " +
                  score + " > threshold";
  if (rep.recommended_source == "order_statistic")
    s += "; order statistic " + std::to_string(rep.rank) + " of " + std::to_string(n) + "): FAR " + num(o.far) +
         " certified: expected FAR " + num(rep.far.expected_far) + ", " + num(o.confidence) + " upper bound " +
         num(rep.far.far_upper_bound) + "\n";
  else if (rep.recommended_source == "gpd")
    s += "; GPD tail model, extrapolated): FAR " + num(o.far) + " is model-based, NOT certified by the data: " +
         "distribution-free expected FAR <= " + num(rep.far.expected_far) + ", " + num(o.confidence) +
         " upper bound " + num(rep.far.far_upper_bound) + "\n";
  else
    s += "; the healthy maximum): FAR " + num(o.far) + " NOT certified: expected FAR 1/" + std::to_string(n + 1) +
         " = " + num(rep.far.expected_far) + ", " + num(o.confidence) + " upper bound " +
         num(rep.far.far_upper_bound) + "\n";
  if (!rep.certified)
    s += "    (certifying FAR " + num(o.far) + " needs n >= " + std::to_string(rep.n_for_expected) +
         " healthy values in expectation, n >= " + std::to_string(rep.n_for_bound) + " for a distribution-free " +
         num(o.confidence) + " bound)\n";
  else if (!rep.empirical.bound_available)
    s += "    (FAR <= " + num(o.far) + " at confidence " + num(o.confidence) + " needs n >= " +
         std::to_string(rep.n_for_bound) + " healthy values)\n";
  else
    s += "    (FAR <= " + num(o.far) + " at confidence " + num(o.confidence) + ": threshold " +
         num(rep.empirical.upper_bound, 6) + ", order statistic " + std::to_string(rep.empirical.bound_rank) + ")\n";
  return s;
}

}  // namespace

/// One line per kind of warning with the groups (or scenarios) it concerns;
/// report.json keeps the full list.
std::string collapsed_warnings(const AnalysisContext& c, const st::AnalysisResult& r,
                               const std::vector<std::string>& warnings) {
  std::vector<std::string> known;
  for (std::size_t k = 0; k < r.conditions.size(); ++k) known.push_back(group_text(c, r, k));
  const bool show = show_labels(c, r);
  for (std::size_t s = 0; s < r.scenarios.size(); ++s) {
    std::string t = "scenario " + std::to_string(c.study.scenarios[r.cell_scenario(s)].scenario);
    if (show) {
      const Label l = label_of(c, r.cell_variant(s));
      t += " (feature " + std::string(l.feature) + ", n = " + std::to_string(l.crossings) + ")";
    }
    known.push_back(t);
  }
  std::vector<std::pair<std::string, std::vector<std::string>>> kinds;  // message -> groups, first-seen order
  for (const auto& w : warnings) {
    std::string where, what = w;
    for (const auto& g : known)
      if (w.size() > g.size() + 2 && w.compare(0, g.size() + 2, g + ": ") == 0 && g.size() > where.size()) {
        where = g;
        what = w.substr(g.size() + 2);
      }
    auto it = std::find_if(kinds.begin(), kinds.end(), [&](const auto& k) { return k.first == what; });
    if (it == kinds.end()) it = kinds.insert(kinds.end(), {what, {}});
    if (!where.empty()) it->second.push_back(where);
  }
  std::string t;
  for (const auto& [what, where] : kinds) {
    if (where.size() == 1) t += "warning: " + where[0] + ": " + what + "\n";
    else if (where.empty()) t += "warning: " + what + "\n";
    else t += "warning: " + what + " [" + std::to_string(where.size()) + " groups: " + join(where) + "]\n";
  }
  if (kinds.size() < warnings.size())
    t += "(" + std::to_string(warnings.size()) + " warnings in all, each listed in report.json)\n";
  return t;
}

/// The POD lines of a group: a90 and a90/95 only where the data support
/// them, else the status and the observed hit rate at the largest severity.
std::string pod_text(const st::PodResult& p, const st::AnalysisOptions& o) {
  const st::PodFit& f = p.fit;
  const std::string lvl = num(o.pod_level), conf = num(o.confidence);
  std::string t = "  POD: ";
  const st::PodReported rp = st::pod_reported(f);
  bool show_rate = true;
  if (f.status != st::PodStatus::ok) {
    t += "no a90: " + std::string(st::to_string(f.status));
    if (f.status == st::PodStatus::single_severity) t += " (one damaged severity: a POD curve needs >= 2)";
    else if (f.status == st::PodStatus::no_variation)
      t += std::string(" (") + (f.n_hits == f.n ? "every" : "no") + " damaged crossing detected)";
    else if (f.status == st::PodStatus::complete_separation || f.status == st::PodStatus::quasi_separation)
      t += " (hits and misses split by severity near " + num(f.separation_severity) + ": the MLE does not exist)";
  } else {
    switch (f.a_p_status) {
      case st::PodApStatus::ok:
        t += "a" + num(100 * o.pod_level) + " = " + num(rp.a_p) + ", a90/95 = " + num(rp.a_p_conf_lr) +
             " (likelihood ratio" + (std::isfinite(rp.a_p_conf_wald) ? "; Wald " + num(rp.a_p_conf_wald) : "") + ")";
        show_rate = false;
        break;
      case st::PodApStatus::bound_above_data:
        t += "a90 = " + num(rp.a_p) + "; its " + conf + " upper bound lies above the largest severity studied (" +
             num(f.severity_max) + ")";
        break;
      case st::PodApStatus::a_p_above_data:
        t += "POD " + lvl + " not reached within the studied severities " + num(f.severity_min) + "-" +
             num(f.severity_max);
        break;
      case st::PodApStatus::a_p_below_data:
        t += "POD above " + lvl + " already at the smallest severity studied (" + num(f.severity_min) + ")";
        break;
      case st::PodApStatus::slope_not_significant:
        t += "no a90: the POD does not rise significantly with severity (likelihood-ratio p = " +
             num(f.slope_p_value, 2) + ")";
        break;
      case st::PodApStatus::no_fit: t += "no a90"; break;
    }
  }
  if (show_rate && !p.bins.empty()) {
    const st::PodBin& b = p.bins.back();
    t += "; observed hit rate at " + num(b.severity) + ": " + std::to_string(b.hits) + "/" + std::to_string(b.n) +
         " = " + num(b.rate.estimate) + " [" + num(b.rate.exact_lower) + ", " + num(b.rate.exact_upper) + "] (" +
         conf + " Clopper-Pearson)";
  }
  return t + "\n    (" + std::to_string(f.n) + " damaged crossings, " + std::to_string(f.n_hits) +
         " detected; severity = stiffness-loss fraction, studied " + num(f.severity_min) + "-" +
         num(f.severity_max) + "; hit/miss model, " + st::to_string(o.pod_link) + " link)\n";
}

std::string analysis_summary(const AnalysisContext& c, const st::AnalysisResult& r,
                             const std::vector<std::string>& warnings) {
  const auto& scen = c.study.scenarios;
  const auto& o = c.options;
  std::map<std::size_t, std::vector<std::string>> lines_by_condition;
  std::map<std::size_t, bool> all_drawn;  // by group: every damaged scenario a random case
  for (const auto& d : r.damaged) {
    const Scenario& sc = scen[r.cell_scenario(d.scenario)];
    const std::size_t k = group_of(c, r, d.scenario);
    const double thr = r.conditions[k].threshold_value();
    const auto& w = d.localisation.within_tolerance;
    // A random case's scenario row holds the bounds of its draws, not one
    // damage: its localisation and POD are against the draws (random damage line).
    const bool drawn = sc.scenario < c.study.scenario_random.size() && c.study.scenario_random[sc.scenario];
    if (!drawn) all_drawn[k] = false;
    else if (!all_drawn.count(k)) all_drawn[k] = true;
    std::string line = "  scenario " + std::to_string(sc.scenario) + " " + sc.damage +
                       (drawn ? std::string(" (damage drawn per sample") :
                                " (severity " + num(sc.severity) + " at " + num(sc.position) + " m") +
                       ", n = " + std::to_string(r.scenarios[d.scenario].records.size()) + "):";
    if (drawn) {
      line += "\n      localisation and POD against the drawn damage: the random damage line below";
    } else {
      line += "\n      localisation: P(|error| <= " + num(r.tolerance) + " m) = " + num(w.estimate) + " [" +
              num(w.wilson_lower) + ", " + num(w.wilson_upper) + "] (" + num(o.confidence) +
              " Wilson), median error " + num(d.localisation.median_error) + " m";
      if (d.max_localisation)
        line += " (" + c.summary + "); from the DI maximum: " + num(d.max_localisation->within_tolerance.estimate) +
                ", median error " + num(d.max_localisation->median_error) + " m";
    }
    if (!d.detection) {
      lines_by_condition[k].push_back(line + "\n      no healthy samples at this condition: no AUC");
      continue;
    }
    const st::AucResult& A = d.detection->auc;
    const st::Proportion& det = d.detection->rate;
    line += "\n      AUC " + num(A.auc) + " [" + num(A.delong_lower) + ", " + num(A.delong_upper) + "] DeLong";
    if (A.bootstrap_replicates > 0)
      line += ", [" + num(A.bootstrap_lower) + ", " + num(A.bootstrap_upper) + "] bootstrap";
    // The ROC's best vertex with in-sample FPR <= far: not the threshold's detection rate beside it.
    line += "; ROC TPR at in-sample FPR <= " + num(o.far) + ": " + num(d.detection->at_far.tpr) +
            "; detected above the threshold " +
            num(thr) + ": " + std::to_string(det.successes) + "/" + std::to_string(det.trials) + " = " +
            num(det.estimate) + " [" + num(det.wilson_lower) + ", " + num(det.wilson_upper) + "] (" +
            num(o.confidence) + " Wilson)";
    lines_by_condition[k].push_back(line);
  }

  std::string t = "driveby analyze: " + c.study_dir + " (study " + c.study.meta["study_hash"].get<std::string>() +
                  ", " + std::to_string(c.study.samples()) +
                  (show_labels(c, r) ? " assessments (sample x feature x n)" : " samples") + ", summary " + c.summary + ", FAR " + num(o.far) +
                  ", confidence " + num(o.confidence) + ")\n";
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    const auto& cr = r.conditions[k];
    t += group_text(c, r, k) + ": ";
    if (!cr.threshold)
      t += "no healthy samples\n";
    else
      t += threshold_text(*cr.threshold, o, score_name(c));
    for (const auto& l : lines_by_condition[k]) t += l + "\n";
    if (!cr.pod) continue;
    if (all_drawn.count(k) && all_drawn[k]) t += "  POD: against the drawn severities, in the random damage line below\n";
    else t += pod_text(*cr.pod, o);
  }
  if (show_labels(c, r)) {
    t += "frontier (crossings needed for a detection rate whose " + num(o.confidence) + " lower bound reaches " +
         num(o.frontier_pod) + " at FAR " + num(o.far) +
         (c.frontier_scores.empty() ? std::string() : ", score " + c.score) + "):\n";
    for (const auto& fs : r.frontier) {
      const Scenario& sc = scen[fs.scenario];
      t += "  " + format_number(sc.speed_kmh) + " km/h, track " + sc.track_class + ", feature " +
           c.input.features.at(fs.feature) + ", scenario " + std::to_string(sc.scenario) + " " + sc.damage + ": " +
           (fs.crossings_needed ? std::to_string(*fs.crossings_needed) : std::string("none of the n tested")) + "\n";
    }
  }
  t += collapsed_warnings(c, r, warnings);
  return t;
}

std::string written_line(const std::string& out_dir, const std::vector<std::string>& outputs) {
  std::string csv, other;
  for (const auto& f : outputs) {
    const bool is_csv = f.size() > 4 && f.compare(f.size() - 4, 4, ".csv") == 0;
    if (is_csv) csv += (csv.empty() ? "" : ",") + f.substr(0, f.size() - 4);
    else other += (other.empty() ? "" : " and ") + f;
  }
  return "wrote " + out_dir + "/{" + csv + "}.csv" + (other.empty() ? "" : " and " + other) + "\n";
}

// ---------------------------------------------------------------- damage drawn per sample
namespace {

struct RandomGroupRow {
  const Condition& cd;
  const st::RandomDamageGroup& g;
  const st::AnalysisOptions& o;
  Label lab;
  double pod(double v) const { return g.pod && g.pod->estimable() ? v : kNaN; }
  double ahat(double v) const { return g.ahat && g.ahat->estimable() ? v : kNaN; }
  double fit(double v) const { return g.ahat && g.ahat->n >= 3 && g.ahat->status != st::AhatStatus::single_severity ? v : kNaN; }
};
struct RandomCurveRow {
  const Condition& cd;
  const char* method;
  const st::PodCurvePoint& p;
  Label lab;
};
struct RandomBinRow {
  const Condition& cd;
  const st::PositionBin& b;
  double tolerance;
  Label lab;
  double loc(double st::LocalisationSummary::*m) const { return b.localisation ? (*b.localisation).*m : kNaN; }
};
struct SeverityFrontierRow {
  const Condition& cd;
  const st::SeverityBand& b;
  double pod;                            // the frontier's target detection rate
  std::optional<std::uint64_t> needed;   // over the groups of this feature and condition
  Label lab;
  double det(double st::Proportion::*m) const { return b.detection ? (*b.detection).*m : kNaN; }
};
struct RandomDataRow {
  const Condition& cd;
  const Scenario& sc;
  const st::AssessmentRecord& r;
  double severity, position, threshold;
  Label lab;
};

const Fields<RandomGroupRow> kPodSeverity = condition_fields<RandomGroupRow>({
    {"n", [](const RandomGroupRow& x) { return CsvCell(x.g.records.size()); }},
    {"hits", [](const RandomGroupRow& x) { return CsvCell(x.g.pod ? x.g.pod->n_hits : 0); }},
    {"threshold", [](const RandomGroupRow& x) { return CsvCell(x.g.threshold); }},
    {"status", [](const RandomGroupRow& x) { return CsvCell(x.g.pod ? st::to_string(x.g.pod->status) : "no_fit"); }},
    {"link", [](const RandomGroupRow& x) { return CsvCell(st::to_string(x.o.pod_link)); }},
    {"beta0", [](const RandomGroupRow& x) { return CsvCell(x.pod(x.g.pod ? x.g.pod->beta0 : kNaN)); }},
    {"beta1", [](const RandomGroupRow& x) { return CsvCell(x.pod(x.g.pod ? x.g.pod->beta1 : kNaN)); }},
    {"mu", [](const RandomGroupRow& x) { return CsvCell(x.pod(x.g.pod ? x.g.pod->mu : kNaN)); }},
    {"sigma", [](const RandomGroupRow& x) { return CsvCell(x.pod(x.g.pod ? x.g.pod->sigma : kNaN)); }},
    {"pod_level", [](const RandomGroupRow& x) { return CsvCell(x.o.pod_level); }},
    {"confidence", [](const RandomGroupRow& x) { return CsvCell(x.o.confidence); }},
    {"a90_status", [](const RandomGroupRow& x) { return CsvCell(x.g.pod ? st::reported_status(*x.g.pod) : "no_fit"); }},
    {"a90_fraction", [](const RandomGroupRow& x) { return CsvCell(x.g.pod ? st::pod_reported(*x.g.pod).a_p : kNaN); }},
    {"a90_95_method", [](const RandomGroupRow&) { return CsvCell("likelihood_ratio"); }},
    {"a90_95_fraction",
     [](const RandomGroupRow& x) { return CsvCell(x.g.pod ? st::pod_reported(*x.g.pod).a_p_conf_lr : kNaN); }},
    {"a90_95_wald_fraction",
     [](const RandomGroupRow& x) { return CsvCell(x.g.pod ? st::pod_reported(*x.g.pod).a_p_conf_wald : kNaN); }},
    {"warnings", [](const RandomGroupRow& x) { return CsvCell(join(x.g.warnings)); }},
});

const Fields<RandomGroupRow> kAhat = condition_fields<RandomGroupRow>({
    {"n", [](const RandomGroupRow& x) { return CsvCell(x.g.ahat ? x.g.ahat->n : 0); }},
    {"left_out", [](const RandomGroupRow& x) { return CsvCell(x.g.ahat ? x.g.ahat->left_out : 0); }},
    {"status", [](const RandomGroupRow& x) { return CsvCell(x.g.ahat ? st::to_string(x.g.ahat->status) : "no_fit"); }},
    {"b0", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->b0 : kNaN)); }},
    {"b1", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->b1 : kNaN)); }},
    {"tau", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->tau : kNaN)); }},
    {"r_squared", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->r_squared : kNaN)); }},
    {"residual_skewness", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->residuals.skewness : kNaN)); }},
    {"residual_excess_kurtosis",
     [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->residuals.excess_kurtosis : kNaN)); }},
    {"normality_p", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->residuals.normality_p : kNaN)); }},
    {"variance_ratio",
     [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->residuals.variance_ratio : kNaN)); }},
    {"variance_p", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->residuals.variance_p : kNaN)); }},
    {"curvature_t", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->residuals.curvature_t : kNaN)); }},
    {"curvature_p", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->residuals.curvature_p : kNaN)); }},
    {"decision", [](const RandomGroupRow& x) { return CsvCell(x.g.threshold); }},
    {"mu", [](const RandomGroupRow& x) { return CsvCell(x.ahat(x.g.ahat ? x.g.ahat->mu : kNaN)); }},
    {"sigma", [](const RandomGroupRow& x) { return CsvCell(x.ahat(x.g.ahat ? x.g.ahat->sigma : kNaN)); }},
    {"pod_level", [](const RandomGroupRow& x) { return CsvCell(x.o.pod_level); }},
    {"confidence", [](const RandomGroupRow& x) { return CsvCell(x.o.confidence); }},
    {"slope_p_value", [](const RandomGroupRow& x) { return CsvCell(x.fit(x.g.ahat ? x.g.ahat->slope_p_value : kNaN)); }},
    {"a90_status", [](const RandomGroupRow& x) { return CsvCell(x.g.ahat ? st::reported_status(*x.g.ahat) : "no_fit"); }},
    {"a90_fraction", [](const RandomGroupRow& x) { return CsvCell(x.g.ahat ? st::ahat_reported(*x.g.ahat).a_p : kNaN); }},
    {"a90_95_method", [](const RandomGroupRow&) { return CsvCell("wald"); }},
    {"a90_95_fraction",
     [](const RandomGroupRow& x) { return CsvCell(x.g.ahat ? st::ahat_reported(*x.g.ahat).a_p_conf : kNaN); }},
    {"largest_severity_fraction", [](const RandomGroupRow& x) { return CsvCell(x.ahat(x.g.ahat ? x.g.ahat->severity_max : kNaN)); }},
    {"pod_at_largest", [](const RandomGroupRow& x) { return CsvCell(x.ahat(x.g.ahat ? x.g.ahat->pod_at_max : kNaN)); }},
    {"pod_at_largest_lower",
     [](const RandomGroupRow& x) { return CsvCell(x.ahat(x.g.ahat ? x.g.ahat->pod_at_max_lower : kNaN)); }},
});

const Fields<RandomCurveRow> kRandomCurve = condition_fields<RandomCurveRow>({
    {"method", [](const RandomCurveRow& x) { return CsvCell(x.method); }},
    {"severity", [](const RandomCurveRow& x) { return CsvCell(x.p.severity); }},
    {"pod", [](const RandomCurveRow& x) { return CsvCell(x.p.pod); }},
    {"lower", [](const RandomCurveRow& x) { return CsvCell(x.p.lower); }},
    {"upper", [](const RandomCurveRow& x) { return CsvCell(x.p.upper); }},
});

const Fields<RandomBinRow> kRandomBins = condition_fields<RandomBinRow>({
    {"position_lo", [](const RandomBinRow& x) { return CsvCell(x.b.lo); }},
    {"position_hi", [](const RandomBinRow& x) { return CsvCell(x.b.hi); }},
    {"n", [](const RandomBinRow& x) { return CsvCell(x.b.n); }},
    {"mean_error", [](const RandomBinRow& x) { return CsvCell(x.loc(&st::LocalisationSummary::mean_error)); }},
    {"median_error", [](const RandomBinRow& x) { return CsvCell(x.loc(&st::LocalisationSummary::median_error)); }},
    {"rmse", [](const RandomBinRow& x) { return CsvCell(x.loc(&st::LocalisationSummary::rmse)); }},
    {"tolerance", [](const RandomBinRow& x) { return CsvCell(x.tolerance); }},
    {"within_tolerance",
     [](const RandomBinRow& x) { return CsvCell(x.b.localisation ? x.b.localisation->within_tolerance.estimate : kNaN); }},
    {"within_lower",
     [](const RandomBinRow& x) { return CsvCell(x.b.localisation ? x.b.localisation->within_tolerance.exact_lower : kNaN); }},
    {"within_upper",
     [](const RandomBinRow& x) { return CsvCell(x.b.localisation ? x.b.localisation->within_tolerance.exact_upper : kNaN); }},
});

const Fields<SeverityFrontierRow> kSeverityFrontier = condition_fields<SeverityFrontierRow>({
    {"severity_lo", [](const SeverityFrontierRow& x) { return CsvCell(x.b.lo); }},
    {"severity_hi", [](const SeverityFrontierRow& x) { return CsvCell(x.b.hi); }},
    {"n", [](const SeverityFrontierRow& x) { return CsvCell(x.b.detection ? x.b.detection->trials : 0); }},
    {"hits", [](const SeverityFrontierRow& x) { return CsvCell(x.b.detection ? x.b.detection->successes : 0); }},
    {"detection", [](const SeverityFrontierRow& x) { return CsvCell(x.det(&st::Proportion::estimate)); }},
    {"detection_lower", [](const SeverityFrontierRow& x) { return CsvCell(x.det(&st::Proportion::exact_lower)); }},
    {"detection_upper", [](const SeverityFrontierRow& x) { return CsvCell(x.det(&st::Proportion::exact_upper)); }},
    {"pod", [](const SeverityFrontierRow& x) { return CsvCell(x.pod); }},
    {"crossings_needed",
     [](const SeverityFrontierRow& x) { return x.needed ? CsvCell(*x.needed) : CsvCell(std::string()); }},
});

const Fields<RandomDataRow> kRandomData = condition_fields<RandomDataRow>({
    {"scenario", [](const RandomDataRow& x) { return CsvCell(x.sc.scenario); }},
    {"damage", [](const RandomDataRow& x) { return CsvCell(x.sc.damage); }},
    {"sample", [](const RandomDataRow& x) { return CsvCell(x.r.sample); }},
    {"severity", [](const RandomDataRow& x) { return CsvCell(x.severity); }},
    {"position", [](const RandomDataRow& x) { return CsvCell(x.position); }},
    {"summary", [](const RandomDataRow& x) { return CsvCell(x.r.di); }},
    {"hit", [](const RandomDataRow& x) { return CsvCell(std::isfinite(x.threshold) ? (x.r.di > x.threshold ? 1 : 0) : -1); }},
    {"peak_position", [](const RandomDataRow& x) { return CsvCell(x.r.peak_position); }},
    {"error", [](const RandomDataRow& x) { return CsvCell(x.r.peak_position - x.position); }},
});

}  // namespace

std::vector<std::pair<std::string, std::string>> random_damage_tables(const AnalysisContext& c,
                                                                       const st::AnalysisResult& r,
                                                                       const RandomDamageContext& d) {
  const bool show = show_labels(c, r);
  Table<RandomGroupRow> pod{labelled(kPodSeverity, show)}, ahat{labelled(kAhat, show)};
  Table<RandomCurveRow> curve{labelled(kRandomCurve, show)};
  Table<RandomBinRow> bins{labelled(kRandomBins, show)};
  Table<RandomDataRow> data{labelled(kRandomData, show)};
  Table<SeverityFrontierRow> frontier{labelled(kSeverityFrontier, show)};
  for (const auto& g : d.groups) {
    // The frontier per band: the smallest n, among this feature's groups
    // of this condition, whose band's lower bound reaches the target.
    const std::size_t cond = r.group_condition(g.group);
    const Label lab = label_of(c, r.group_variant(g.group));
    for (std::size_t b = 0; b < g.bands.size(); ++b) {
      std::vector<std::pair<std::uint64_t, st::Proportion>> points;
      for (const auto& h : d.groups) {
        const Label hl = label_of(c, r.group_variant(h.group));
        if (r.group_condition(h.group) == cond && hl.feature == lab.feature && b < h.bands.size() &&
            h.bands[b].detection)
          points.push_back({hl.crossings, *h.bands[b].detection});
      }
      std::sort(points.begin(), points.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
      frontier.add({c.study.conditions[cond], g.bands[b], c.options.frontier_pod,
                    st::crossings_needed(points, c.options.frontier_pod), lab});
    }
  }
  for (const auto& g : d.groups) {
    const Condition& cd = c.study.conditions[r.group_condition(g.group)];
    const Label lab = label_of(c, r.group_variant(g.group));
    const RandomGroupRow row{cd, g, c.options, lab};
    pod.add(row);
    ahat.add(row);
    if (g.pod && g.pod->estimable())
      for (const auto& p : g.pod->curve) curve.add({cd, "hit_miss", p, lab});
    if (g.ahat && g.ahat->estimable())
      for (const auto& p : g.ahat->curve) curve.add({cd, "ahat", p, lab});
    for (const auto& b : g.bins) bins.add({cd, b, r.tolerance, lab});
    for (std::size_t i : g.records) {
      const auto& rec = c.input.records[i];
      data.add({cd, c.study.scenarios[rec.scenario], rec, d.severity[i], d.position[i], g.threshold, lab});
    }
  }
  return {{"pod_severity.csv", pod.text},
          {"pod_severity_curve.csv", curve.text},
          {"ahat.csv", ahat.text},
          {"localisation_position.csv", bins.text},
          {"random_damage_data.csv", data.text},
          {"frontier_severity.csv", frontier.text}};
}

json random_damage_report(const AnalysisContext& c, const st::AnalysisResult& r, const RandomDamageContext& d) {
  json out = json::array();
  for (const auto& g : d.groups) {
    const Condition& cd = c.study.conditions[r.group_condition(g.group)];
    json e{{"speed_kmh", cd.speed}, {"track_class", cd.track}, {"n", g.records.size()}, {"threshold", jnum(g.threshold)}};
    if (show_labels(c, r)) {
      const Label lab = label_of(c, r.group_variant(g.group));
      e["feature"] = std::string(lab.feature);
      e["crossings"] = lab.crossings;
    }
    if (g.pod) {
      const bool ok = g.pod->estimable();
      const st::PodReported rp = st::pod_reported(*g.pod);
      (void)ok;
      e["hit_miss"] = {{"status", st::to_string(g.pod->status)}, {"a90_status", st::reported_status(*g.pod)},
                       {"n_hits", g.pod->n_hits}, {"a90", jnum(rp.a_p)}, {"a90_95", jnum(rp.a_p_conf_lr)},
                       {"a90_95_method", "likelihood_ratio"}, {"a90_95_wald", jnum(rp.a_p_conf_wald)}};
    }
    if (g.ahat) {
      const bool ok = g.ahat->estimable();
      const st::AhatReported ra = st::ahat_reported(*g.ahat);
      e["ahat"] = {{"status", st::to_string(g.ahat->status)}, {"a90_status", st::reported_status(*g.ahat)},
                   {"b0", jnum(g.ahat->b0)}, {"b1", jnum(g.ahat->b1)}, {"tau", jnum(g.ahat->tau)},
                   {"slope_p_value", jnum(g.ahat->slope_p_value)}, {"a90", jnum(ra.a_p)},
                   {"a90_95", jnum(ra.a_p_conf)}, {"a90_95_method", "wald"},
                   {"severity_min", jnum(g.ahat->severity_min)}, {"severity_max", jnum(g.ahat->severity_max)},
                   {"pod_at_largest", jnum(ok ? g.ahat->pod_at_max : kNaN)},
                   {"pod_at_largest_lower", jnum(ok ? g.ahat->pod_at_max_lower : kNaN)}};
    }
    if (g.localisation)
      e["localisation"] = {{"tolerance", r.tolerance}, {"within_tolerance", g.localisation->within_tolerance.estimate},
                           {"rmse", g.localisation->rmse}, {"median_error", g.localisation->median_error}};
    e["warnings"] = g.warnings;
    out.push_back(e);
  }
  return out;
}

namespace {

/// The a-hat part of a random damage line: a90 and a90/95 only where the
/// drawn severities support them, else the status and the model's POD at
/// the largest severity fitted (with its lower bound).
std::string ahat_text(const st::AhatFit& f, const st::AnalysisOptions& o) {
  const st::AhatReported ra = st::ahat_reported(f);
  const std::string lvl = num(o.pod_level), conf = num(o.confidence);
  if (!f.estimable()) return std::string("; a-hat POD: ") + st::to_string(f.status);
  const std::string at_max = "POD at the largest severity fitted (" + num(f.severity_max) + "): " +
                             num(f.pod_at_max) + ", " + conf + " lower bound " + num(f.pod_at_max_lower);
  switch (f.a_p_status) {
    case st::PodApStatus::ok:
      return "; a-hat a90 " + num(ra.a_p) + ", a90/95 " + num(ra.a_p_conf) + " (Wald)";
    case st::PodApStatus::bound_above_data:
      return "; a-hat a90 " + num(ra.a_p) + ", its " + conf + " upper bound above the largest severity fitted (" +
             num(f.severity_max) + ")";
    case st::PodApStatus::a_p_above_data:
      return "; a-hat: POD " + lvl + " not reached within the severities fitted " + num(f.severity_min) + "-" +
             num(f.severity_max) + " (" + at_max + ")";
    case st::PodApStatus::a_p_below_data:
      return "; a-hat: POD above " + lvl + " already at the smallest severity fitted (" + num(f.severity_min) + ")";
    case st::PodApStatus::slope_not_significant:
      return "; a-hat: no a90, the score does not rise significantly with severity (t test p = " +
             num(f.slope_p_value, 2) + "; " + at_max + ")";
    case st::PodApStatus::no_fit: break;
  }
  return "; a-hat: no a90";
}

}  // namespace

std::string random_damage_summary(const AnalysisContext& c, const st::AnalysisResult& r, const RandomDamageContext& d) {
  std::string t;
  for (const auto& g : d.groups) {
    t += "random damage, " + group_text(c, r, g.group) + ": " + std::to_string(g.records.size()) + " assessments";
    if (g.pod) {
      const st::PodReported rp = st::pod_reported(*g.pod);
      if (std::string_view(st::reported_status(*g.pod)) == "ok")
        t += "; hit/miss a90 " + num(rp.a_p) + ", a90/95 " + num(rp.a_p_conf_lr) + " (likelihood ratio" +
             (std::isfinite(rp.a_p_conf_wald) ? "; Wald " + num(rp.a_p_conf_wald) : std::string()) + ")";
      else if (std::isfinite(rp.a_p))
        t += "; hit/miss a90 " + num(rp.a_p) + ", a90/95: " + st::reported_status(*g.pod);
      else
        t += std::string("; hit/miss POD: ") + st::reported_status(*g.pod);
    }
    if (g.ahat) t += ahat_text(*g.ahat, c.options);
    if (g.localisation)
      t += "; located within " + num(r.tolerance) + " m: " + num(100.0 * g.localisation->within_tolerance.estimate) + " %";
    t += "\n";
  }
  return t;
}

}  // namespace driveby::app
