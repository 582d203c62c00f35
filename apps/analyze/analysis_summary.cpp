// The printed summary of `driveby analyze` and its closing line.
#include "apps/analyze/analysis_internal.hpp"

#include <map>

namespace driveby::app {

using namespace report_detail;  // st, json and the helpers (analysis_internal.hpp)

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

/// The lines of one damaged cell: its localisation (or a pointer to the
/// random damage line when its damage is drawn), AUC and detection rate.
std::string damaged_text(const AnalysisContext& c, const st::AnalysisResult& r, const st::DamagedResult& d) {
  const auto& o = c.options;
  const Scenario& sc = c.study.scenarios[r.cell_scenario(d.scenario)];
  const auto& w = d.localisation.within_tolerance;
  // A random case's scenario row holds the bounds of its draws, not one
  // damage: its localisation and POD are against the draws (random damage line).
  const bool drawn = is_drawn(c, sc);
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
  if (!d.detection) return line + "\n      no healthy samples at this condition: no AUC";
  const st::AucResult& A = d.detection->auc;
  const st::Proportion& det = d.detection->rate;
  line += "\n      AUC " + num(A.auc) + " [" + num(A.delong_lower) + ", " + num(A.delong_upper) + "] DeLong";
  if (A.bootstrap_replicates > 0)
    line += ", [" + num(A.bootstrap_lower) + ", " + num(A.bootstrap_upper) + "] bootstrap";
  // The ROC's best vertex with in-sample FPR <= far: not the threshold's detection rate beside it.
  line += "; ROC TPR at in-sample FPR <= " + num(o.far) + ": " + num(d.detection->at_far.tpr) +
          "; detected above the threshold " + num(r.conditions[group_of(c, r, d.scenario)].threshold_value()) +
          ": " + std::to_string(det.successes) + "/" + std::to_string(det.trials) + " = " + num(det.estimate) +
          " [" + num(det.wilson_lower) + ", " + num(det.wilson_upper) + "] (" + num(o.confidence) + " Wilson)";
  return line;
}

/// The frontier lines: per series, the n needed (studies with variants).
std::string frontier_text(const AnalysisContext& c, const st::AnalysisResult& r) {
  const auto& o = c.options;
  std::string t = "frontier (crossings needed for a detection rate whose " + num(o.confidence) +
                  " lower bound reaches " + num(o.frontier_pod) + " at FAR " + num(o.far) +
                  (c.frontier_scores.empty() ? std::string() : ", score " + c.score) + "):\n";
  for (const auto& fs : r.frontier) {
    const Scenario& sc = c.study.scenarios[fs.scenario];
    t += "  " + format_number(sc.speed_kmh) + " km/h, track " + sc.track_class + ", feature " +
         c.input.features.at(fs.feature) + ", scenario " + std::to_string(sc.scenario) + " " + sc.damage + ": " +
         (fs.crossings_needed ? std::to_string(*fs.crossings_needed) : std::string("none of the n tested")) + "\n";
  }
  return t;
}

}  // namespace

std::string analysis_summary(const AnalysisContext& c, const st::AnalysisResult& r,
                             const std::vector<std::string>& warnings) {
  const auto& o = c.options;
  std::map<std::size_t, std::vector<std::string>> lines_by_condition;
  std::map<std::size_t, bool> all_drawn;  // by group: every damaged scenario a random case
  for (const auto& d : r.damaged) {
    const std::size_t k = group_of(c, r, d.scenario);
    if (!is_drawn(c, c.study.scenarios[r.cell_scenario(d.scenario)])) all_drawn[k] = false;
    else if (!all_drawn.count(k)) all_drawn[k] = true;
    lines_by_condition[k].push_back(damaged_text(c, r, d));
  }

  std::string t = "driveby analyze: " + c.study_dir + " (study " + *c.study.record.study_hash +
                  ", " + std::to_string(c.study.samples()) +
                  (show_labels(c, r) ? " assessments (sample x feature x n)" : " samples") + ", summary " +
                  c.summary + ", FAR " + num(o.far) + ", confidence " + num(o.confidence) + ")\n";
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
  if (show_labels(c, r)) t += frontier_text(c, r);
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

}  // namespace driveby::app
