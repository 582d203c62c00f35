// The CSV tables of the fixed-damage analysis (docs/analysis.md): one field
// list per table, and analysis_tables filling them from the result.
#include "apps/analyze/analysis_internal.hpp"

#include <optional>

namespace driveby::app {

using namespace report_detail;  // st, json and the helpers (analysis_internal.hpp)

namespace {

// ---------------------------------------------------------------- rows of each table
/// assessments.csv: one assessment (sample x feature x n) and its summary.
struct AssessmentRow {
  const Scenario& sc;
  const st::AssessmentRecord& r;
  Label lab;
};
/// distributions.csv: one point of a cell's kernel density.
struct DistributionRow {
  const Scenario& sc;
  const st::Kde& kde;
  std::size_t i;
  Label lab;
};
/// span.csv: one frame of a cell's DI along the span.
struct SpanRow {
  const Scenario& sc;
  std::size_t frame;
  const st::SpanPoint& p;
  Label lab;
};
/// thresholds.csv: one group's threshold.
struct ThresholdRow {
  const Condition& cd;
  const st::ThresholdResult& t;
  const st::AnalysisOptions& o;
  bool gpd_ok() const { return t.report.tail_fit.status == st::GpdStatus::ok; }
  double gpd(double v) const { return gpd_ok() ? v : kNaN; }
  Label lab;
};
/// roc.csv: one vertex of a damaged cell's ROC.
struct RocRow {
  const Scenario& sc;
  std::size_t point;
  const st::RocPoint& p;
  Label lab;
};
/// auc.csv and localisation.csv: one damaged cell.
struct DamagedRow {
  const Scenario& sc;
  const st::DamagedResult& d;
  double threshold, tolerance;
  const st::AnalysisOptions& o;
  const st::Detection& det() const { return *d.detection; }
  const st::LocalisationSummary* detected() const { return d.detected ? &*d.detected : nullptr; }
  Label lab;
};
/// pod.csv: one group's hit/miss POD fit.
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
/// pod_curve.csv: one point of a group's fitted POD curve.
struct PodCurveRow {
  const Condition& cd;
  const st::PodCurvePoint& p;
  Label lab;
};
/// pod_data.csv: one severity of a group's hits and misses.
struct PodDataRow {
  const Condition& cd;
  const st::PodBin& b;
  Label lab;
};
// ---------------------------------------------------------------- field lists
const Fields<AssessmentRow> kAssessments{
    {"scenario", [](const AssessmentRow& x) { return CsvCell(x.sc.scenario); }},
    {"sample", [](const AssessmentRow& x) { return CsvCell(x.r.sample); }},
    {"severity", [](const AssessmentRow& x) { return CsvCell(x.sc.severity); }},
    {"di", [](const AssessmentRow& x) { return CsvCell(x.r.di); }},
    {"peak_position", [](const AssessmentRow& x) { return CsvCell(x.r.peak_position); }},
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

/// frontier.csv: one damaged cell of a frontier series.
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

/// assessments.csv, distributions.csv and span.csv: per cell (scenario x variant).
struct CellTables {
  Table<AssessmentRow> assessments;
  Table<DistributionRow> dist;
  Table<SpanRow> span;
};

CellTables cell_tables(const AnalysisContext& c, const st::AnalysisResult& r, bool show) {
  const auto& scen = c.study.scenarios;
  CellTables t{{labelled(kAssessments, show)}, {labelled(kDistributions, show)}, {labelled(kSpan, show)}};
  for (std::size_t cell = 0; cell < r.scenarios.size(); ++cell) {
    const Scenario& sc = scen[r.cell_scenario(cell)];
    const Label lab = label_of(c, r.cell_variant(cell));
    const st::ScenarioResult& sr = r.scenarios[cell];
    for (std::size_t i : sr.records) t.assessments.add({sc, c.input.records[i], lab});
    if (sr.records.empty()) continue;
    for (std::size_t i = 0; i < sr.kde.x.size(); ++i) t.dist.add({sc, sr.kde, i, lab});
    for (std::size_t f = 0; f < sr.span.size(); ++f) t.span.add({sc, f, sr.span[f], lab});
  }
  return t;
}

/// thresholds.csv: per group with healthy samples.
std::string threshold_table(const AnalysisContext& c, const st::AnalysisResult& r, bool show) {
  Table<ThresholdRow> thr{labelled(kThresholds, show)};
  for (std::size_t k = 0; k < r.conditions.size(); ++k)
    if (r.conditions[k].threshold)
      thr.add({c.study.conditions[r.group_condition(k)], *r.conditions[k].threshold, c.options,
               label_of(c, r.group_variant(k))});
  return thr.text;
}

/// roc.csv, auc.csv and localisation.csv: per damaged cell.
struct DamagedTables {
  Table<RocRow> roc;
  Table<DamagedRow> auc, loc;
};

DamagedTables damaged_tables(const AnalysisContext& c, const st::AnalysisResult& r, bool show) {
  const auto& scen = c.study.scenarios;
  // zmax: localisation.csv gains a summary column, a row for zmax and one
  // for the DI maximum per damaged cell.
  const bool both = !r.damaged.empty() && r.damaged.front().max_localisation.has_value();
  Fields<DamagedRow> loc_fields = labelled(kLocalisation, show);
  if (both)
    loc_fields.insert(loc_fields.begin(), {kSummaryColumn, [s = c.summary](const DamagedRow& x) {
                                             return CsvCell(x.d.max_localisation ? s : std::string("max"));
                                           }});
  DamagedTables t{{labelled(kRoc, show)}, {labelled(kAuc, show)}, {loc_fields}};
  for (const auto& d : r.damaged) {
    const Scenario& sc = scen[r.cell_scenario(d.scenario)];
    const Label lab = label_of(c, r.cell_variant(d.scenario));
    const DamagedRow row{sc, d, r.conditions[group_of(c, r, d.scenario)].threshold_value(), r.tolerance, c.options, lab};
    t.loc.add(row);
    if (d.max_localisation) {
      st::DamagedResult m = as_max(d);
      m.max_localisation.reset();
      t.loc.add({sc, m, row.threshold, r.tolerance, c.options, lab});
    }
    if (!d.detection) continue;
    for (std::size_t i = 0; i < d.detection->roc.points.size(); ++i)
      t.roc.add({sc, i, d.detection->roc.points[i], lab});
    t.auc.add(row);
  }
  return t;
}

/// pod.csv, pod_curve.csv and pod_data.csv: per group with a POD.
struct PodTables {
  Table<PodRow> pod;
  Table<PodCurveRow> curve;
  Table<PodDataRow> data;
};

PodTables pod_tables(const AnalysisContext& c, const st::AnalysisResult& r, bool show) {
  PodTables t{{labelled(kPod, show)}, {labelled(kPodCurve, show)}, {labelled(kPodData, show)}};
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    const auto& cr = r.conditions[k];
    if (!cr.pod) continue;
    const Condition& cd = c.study.conditions[r.group_condition(k)];
    const Label lab = label_of(c, r.group_variant(k));
    for (const auto& b : cr.pod->bins) t.data.add({cd, b, lab});
    t.pod.add({cd, cr.threshold_value(), *cr.pod, c.options, lab});
    if (cr.pod->has_estimates)
      for (const auto& p : cr.pod->fit.curve) t.curve.add({cd, p, lab});
  }
  return t;
}

/// frontier.csv: per damaged cell of each frontier series, of every score
/// when the study has [scores] (then led by a score column).
std::string frontier_table(const AnalysisContext& c, const st::AnalysisResult& r) {
  const auto& scen = c.study.scenarios;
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
  return front.text;
}

}  // namespace

std::vector<std::pair<std::string, std::string>> analysis_tables(const AnalysisContext& c,
                                                                  const st::AnalysisResult& r) {
  const bool show = show_labels(c, r);
  const CellTables cells = cell_tables(c, r, show);
  const DamagedTables damaged = damaged_tables(c, r, show);
  const PodTables pod = pod_tables(c, r, show);
  return {{"roc.csv", damaged.roc.text},
          {"auc.csv", damaged.auc.text},
          {"thresholds.csv", threshold_table(c, r, show)},
          {"pod.csv", pod.pod.text},
          {"pod_curve.csv", pod.curve.text},
          {"pod_data.csv", pod.data.text},
          {"localisation.csv", damaged.loc.text},
          {"assessments.csv", cells.assessments.text},
          {"distributions.csv", cells.dist.text},
          {"span.csv", cells.span.text},
          {"frontier.csv", frontier_table(c, r)}};
}

}  // namespace driveby::app
