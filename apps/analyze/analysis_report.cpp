// report.json of `driveby analyze` (docs/analysis.md): one function per
// top-level entry.
#include "apps/analyze/analysis_internal.hpp"

#include <utility>

namespace driveby::app {

using namespace report_detail;  // st, json and the helpers (analysis_internal.hpp)

namespace {

/// "inputs": the study and the options the analysis ran with.
json inputs_json(const AnalysisContext& c, const st::AnalysisResult& r) {
  const auto& rec = c.study.record;  // analysable: study_hash, seed and frames are there
  const auto& o = c.options;
  json inputs = {{"study_dir", c.study_dir},
                {"study_hash", *rec.study_hash},
                {"study_file", rec.study_file.value_or("")},
                {"study_status", rec.status.value_or("unknown")},
                {"seed", o.seed},
                {"frames", *rec.frames},
                {"reference", rec.reference.value_or(json::object())},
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
  inputs["pod"] = o.frontier_pod;
  if (!c.frontier_scores.empty() || c.score != "di") inputs["score"] = c.score;
  return inputs;
}

/// "scenarios": per cell, its damage case and the spread of its summaries.
json scenarios_json(const AnalysisContext& c, const st::AnalysisResult& r) {
  const auto& scen = c.study.scenarios;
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
    if (is_drawn(c, sc)) j["random"] = true;
    jsc.push_back(tagged(c, r, j, r.cell_variant(s)));
  }
  return jsc;
}

/// "thresholds": per group with healthy samples.
json thresholds_json(const AnalysisContext& c, const st::AnalysisResult& r) {
  const auto& o = c.options;
  json jthr = json::array();
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    if (!r.conditions[k].threshold) continue;
    const Condition& cd = c.study.conditions[r.group_condition(k)];
    const st::ThresholdResult& t = *r.conditions[k].threshold;
    const auto& e = t.report.empirical;
    const auto& g = t.report.tail_fit;
    const auto& tail = t.report.tail;
    const bool gok = g.status == st::GpdStatus::ok;
    jthr.push_back(tagged(c, r, {{"speed_kmh", cd.speed},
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
  return jthr;
}

/// "auc" and "localisation": per damaged cell.
std::pair<json, json> damaged_json(const AnalysisContext& c, const st::AnalysisResult& r) {
  const auto& scen = c.study.scenarios;
  const auto& o = c.options;
  json jauc = json::array(), jloc = json::array();
  for (const auto& d : r.damaged) {
    const Scenario& sc = scen[r.cell_scenario(d.scenario)];
    const st::Variant& v = r.cell_variant(d.scenario);
    const auto& l = d.localisation;
    const auto& w = l.within_tolerance;
    const st::LocalisationSummary* ld = d.detected ? &*d.detected : nullptr;
    json jl = tagged(c, r, {{"scenario", sc.scenario},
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
    jauc.push_back(tagged(c, r, {{"scenario", sc.scenario},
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
  return {jauc, jloc};
}

/// "pod": per group with a POD.
json pod_json(const AnalysisContext& c, const st::AnalysisResult& r) {
  const auto& o = c.options;
  json jpod = json::array();
  for (std::size_t k = 0; k < r.conditions.size(); ++k) {
    const auto& cr = r.conditions[k];
    if (!cr.pod) continue;
    const Condition& cd = c.study.conditions[r.group_condition(k)];
    const st::PodResult& p = *cr.pod;
    const st::PodFit& f = p.fit;
    auto est = [&](double v) { return jnum(p.has_estimates ? v : kNaN); };
    const st::PodReported rp = st::pod_reported(f);
    jpod.push_back(tagged(c, r, {{"speed_kmh", cd.speed},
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
  return jpod;
}

/// "frontier": per frontier series, its points by n.
json frontier_json(const AnalysisContext& c, const st::AnalysisResult& r) {
  const auto& scen = c.study.scenarios;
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
  return jfr;
}

}  // namespace

json analysis_report(const AnalysisContext& c, const st::AnalysisResult& r, const std::vector<std::string>& outputs,
                     const std::vector<std::string>& warnings) {
  json report;
  report["driveby_version"] = DRIVEBY_VERSION;
  report["inputs"] = inputs_json(c, r);
  report["scenarios"] = scenarios_json(c, r);
  report["thresholds"] = thresholds_json(c, r);
  auto [auc, localisation] = damaged_json(c, r);
  report["auc"] = std::move(auc);
  report["localisation"] = std::move(localisation);
  report["pod"] = pod_json(c, r);
  report["frontier"] = frontier_json(c, r);
  report["outputs"] = outputs;
  report["warnings"] = warnings;
  report["figures"] = {{"status", c.no_figures ? "skipped" : "pending"}, {"files", json::array()}};
  return report;
}

}  // namespace driveby::app
