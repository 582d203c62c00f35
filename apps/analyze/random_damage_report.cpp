// Damage drawn per sample (a random damage case): its CSV tables, its
// report.json entry and its printed lines (docs/analysis.md).
#include "apps/analyze/analysis_internal.hpp"

#include <algorithm>
#include <optional>

namespace driveby::app {

using namespace report_detail;  // st, json and the helpers (analysis_internal.hpp)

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

/// frontier_severity.csv: per group and severity band, the smallest n,
/// among this feature's groups of this condition, whose band's detection
/// lower bound reaches the target.
std::string severity_frontier_table(const AnalysisContext& c, const st::AnalysisResult& r,
                                    const RandomDamageContext& d, bool show) {
  Table<SeverityFrontierRow> frontier{labelled(kSeverityFrontier, show)};
  for (const auto& g : d.groups) {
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
  return frontier.text;
}

}  // namespace

std::vector<std::pair<std::string, std::string>> random_damage_tables(const AnalysisContext& c,
                                                                       const st::AnalysisResult& r,
                                                                       const RandomDamageContext& d) {
  const bool show = show_labels(c, r);
  Table<RandomGroupRow> pod{labelled(kPodSeverity, show)}, ahat{labelled(kAhat, show)};
  Table<RandomCurveRow> curve{labelled(kRandomCurve, show)};
  Table<RandomBinRow> bins{labelled(kRandomBins, show)};
  Table<RandomDataRow> data{labelled(kRandomData, show)};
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
          {"frontier_severity.csv", severity_frontier_table(c, r, d, show)}};
}

json random_damage_report(const AnalysisContext& c, const st::AnalysisResult& r, const RandomDamageContext& d) {
  json out = json::array();
  for (const auto& g : d.groups) {
    const Condition& cd = c.study.conditions[r.group_condition(g.group)];
    json e{{"speed_kmh", cd.speed}, {"track_class", cd.track}, {"n", g.records.size()}, {"threshold", jnum(g.threshold)}};
    if (g.pod) {
      const st::PodReported rp = st::pod_reported(*g.pod);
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
    out.push_back(tagged(c, r, e, r.group_variant(g.group)));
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
