#include "stats/analysis.hpp"

#include "kernels/common/format.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <stdexcept>

namespace driveby::stats {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Three significant digits, as the warnings print them.
std::string num(double v) {
  if (std::isnan(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

/// A value as typed back to the user (shortest round trip; nan, inf spelled out).
std::string text(double v) { return shortest_number(v); }

}  // namespace

bool AnalysisOptions::IsValid(Problem* problem) const {
  // The keys are analyze's flags: --far, --confidence, ..., --pod.
  if (!(far > 0.0 && far < 1.0))
    return fail(problem, "far", text(far) + ": the false-alarm rate must lie in (0, 1), e.g. 0.01");
  if (!(confidence > 0.0 && confidence < 1.0))
    return fail(problem, "confidence", text(confidence) + ": must lie in (0, 1), e.g. 0.95");
  if (tolerance && !(*tolerance >= 0.0 && std::isfinite(*tolerance)))
    return fail(problem, "tolerance", text(*tolerance) + ": must be a finite number >= 0 (metres)");
  if (bootstrap_replicates > kMaxBootstrapReplicates)
    return fail(problem, "bootstrap", std::to_string(bootstrap_replicates) + ": must lie in [0, " +
                                          std::to_string(kMaxBootstrapReplicates) + "] replicates");
  if (!(pod_level > 0.0 && pod_level < 1.0)) return fail(problem, "pod_level", text(pod_level) + ": must lie in (0, 1)");
  if (!(frontier_pod > 0.0 && frontier_pod < 1.0))
    return fail(problem, "pod",
                text(frontier_pod) + ": the detection rate crossings_needed must reach lies in (0, 1), e.g. 0.9");
  return true;
}

double ConditionResult::threshold_value() const { return threshold ? threshold->report.recommended : kNaN; }

std::optional<std::uint64_t> crossings_needed(std::span<const std::pair<std::uint64_t, Proportion>> points,
                                              double pod) {
  for (const auto& [n, rate] : points)
    if (rate.exact_lower >= pod) return n;
  return std::nullopt;
}

std::vector<Variant> record_variants(std::span<const AssessmentRecord> records, std::vector<std::size_t>* of_record) {
  std::vector<Variant> v;
  if (of_record) of_record->clear();
  for (const auto& r : records) {
    const Variant x{r.feature, r.crossings};
    auto it = std::find(v.begin(), v.end(), x);
    if (it == v.end()) it = v.insert(v.end(), x);
    if (of_record) of_record->push_back(static_cast<std::size_t>(it - v.begin()));
  }
  return v;
}

AnalysisResult analyze(const AnalysisInput& input, const AnalysisOptions& o) {
  require_valid_phrase(o, "analyze");
  if (input.records.empty()) throw std::invalid_argument("analyze: no records");
  if (input.frames == 0 || input.frame_position.size() != input.records.size() * input.frames ||
      input.frame_di.size() != input.records.size() * input.frames)
    throw std::invalid_argument("analyze: the frame profiles must hold records x frames values");
  for (const auto& s : input.scenarios)
    if (s.condition >= input.conditions) throw std::invalid_argument("analyze: a scenario's condition is out of range");

  // Every variant is analysed as its own copy of the scenarios and
  // conditions (cells and groups), so the rest is the single-variant analysis.
  AnalysisResult res;
  std::vector<std::size_t> variant_of;
  res.variants = record_variants(input.records, &variant_of);
  res.input_scenarios = input.scenarios.size();
  res.input_conditions = input.conditions;
  for (const auto& v : res.variants)
    if (v.feature >= input.features.size()) throw std::invalid_argument("analyze: a record's feature is out of range");
  AnalysisInput in;
  in.conditions = input.conditions * res.variants.size();
  for (std::size_t v = 0; v < res.variants.size(); ++v)
    for (ScenarioLabel l : input.scenarios) {
      l.condition += v * input.conditions;
      in.scenarios.push_back(l);
    }
  in.records = input.records;
  for (std::size_t i = 0; i < in.records.size(); ++i) {
    if (in.records[i].scenario >= input.scenarios.size())
      throw std::invalid_argument("analyze: a record's scenario is out of range");
    in.records[i].scenario += variant_of[i] * input.scenarios.size();
  }
  in.frames = input.frames;
  in.frame_position = input.frame_position;
  in.frame_di = input.frame_di;

  res.scenarios.resize(in.scenarios.size());
  res.conditions.resize(in.conditions);
  for (std::size_t i = 0; i < in.records.size(); ++i) {
    const auto& r = in.records[i];
    if (!std::isfinite(r.di)) throw std::invalid_argument("analyze: a record's DI is not finite");
    res.scenarios[r.scenario].records.push_back(i);
  }
  auto profile = [&](std::span<const double> all, std::size_t record) {
    return all.subspan(record * in.frames, in.frames);
  };
  const auto p0 = profile(in.frame_position, 0);
  res.tolerance = o.tolerance ? *o.tolerance
                  : p0.size() > 1 ? (p0.back() - p0.front()) / static_cast<double>(p0.size() - 1)
                                  : 0.0;

  auto scores = [&](std::size_t s) {
    std::vector<double> v;
    for (std::size_t i : res.scenarios[s].records) v.push_back(in.records[i].di);
    return v;
  };
  std::vector<std::vector<double>> null(in.conditions);
  std::size_t n_healthy = 0;
  for (std::size_t s = 0; s < in.scenarios.size(); ++s)
    if (in.scenarios[s].healthy()) {
      for (double v : scores(s)) null[in.scenarios[s].condition].push_back(v);
      n_healthy += res.scenarios[s].records.size();
    }
  if (n_healthy == 0) throw std::invalid_argument("analyze: no healthy records: no null distribution");

  // Distributions and span profiles per scenario.
  const std::vector<double> ps{0.05, 0.25, 0.5, 0.75, 0.95};
  for (std::size_t s = 0; s < in.scenarios.size(); ++s) {
    ScenarioResult& sr = res.scenarios[s];
    if (sr.records.empty()) continue;
    const auto v = scores(s);
    sr.moments = moments(v);
    sr.kde = gaussian_kde(v);
    const auto first = profile(in.frame_position, sr.records.front());
    std::vector<double> col;
    for (std::size_t f = 0; f < in.frames; ++f) {
      col.clear();
      for (std::size_t i : sr.records) col.push_back(in.frame_di[i * in.frames + f]);
      SpanPoint p;
      p.position = first[f];
      p.n = col.size();
      p.moments = moments(col);
      p.q = quantiles(col, ps);
      sr.span.push_back(std::move(p));
    }
  }

  // Thresholds per condition.
  for (std::size_t c = 0; c < in.conditions; ++c) {
    ConditionResult& cr = res.conditions[c];
    cr.n_null = null[c].size();
    for (const auto& s : in.scenarios) cr.has_damaged |= s.condition == c && !s.healthy();
    if (null[c].empty()) continue;
    ThresholdOptions to;
    to.confidence = o.confidence;
    ThresholdResult t;
    t.report = null_threshold(null[c], o.far, to);
    t.null = moments(null[c]);
    t.resolved = t.report.certified;
    t.warnings = t.report.warnings;
    const auto& g = t.report.tail_fit;
    if (t.report.recommended_source == "gpd" && g.poor_fit)
      t.warnings.push_back("GPD fit is poor (Anderson-Darling A2 = " + num(g.anderson_darling) + ")");
    cr.threshold = std::move(t);
  }

  // Localisation, ROC and AUC per damaged scenario.
  for (std::size_t s = 0; s < in.scenarios.size(); ++s) {
    const ScenarioLabel& sc = in.scenarios[s];
    if (sc.healthy() || res.scenarios[s].records.empty()) continue;
    const double thr = res.conditions[sc.condition].threshold_value();
    DamagedResult d;
    d.scenario = s;
    std::vector<double> tp, pk, tp_det, pk_det, pk_max, pk_max_det;
    bool has_max = true;
    for (std::size_t i : res.scenarios[s].records) {
      const auto& r = in.records[i];
      tp.push_back(sc.position);
      pk.push_back(r.peak_position);
      pk_max.push_back(r.max_peak_position);
      has_max &= std::isfinite(r.max_peak_position);
      if (std::isfinite(thr) && r.di > thr) {
        tp_det.push_back(sc.position);
        pk_det.push_back(r.peak_position);
        pk_max_det.push_back(r.max_peak_position);
      }
    }
    LocalisationOptions lo;
    lo.tolerance = res.tolerance;
    lo.confidence = o.confidence;
    lo.abs_error_probabilities = {0.5, 0.9, 0.95};
    d.localisation = localisation_summary(tp, pk, lo);
    if (!tp_det.empty()) d.detected = localisation_summary(tp_det, pk_det, lo);
    if (has_max) {
      d.max_localisation = localisation_summary(tp, pk_max, lo);
      if (!tp_det.empty()) d.max_detected = localisation_summary(tp_det, pk_max_det, lo);
    }
    const auto& neg = null[sc.condition];
    if (!neg.empty()) {
      const auto pos = scores(s);
      Detection det;
      det.roc = roc_curve(pos, neg);
      AucOptions ao;
      ao.confidence = o.confidence;
      ao.bootstrap_replicates = o.bootstrap_replicates;
      ao.seed = o.seed;
      ao.stream_scenario = static_cast<std::uint64_t>(s);
      det.auc = auc_with_ci(pos, neg, ao);
      det.at_far = tpr_at_fpr(det.roc, o.far);
      det.rate = detection_rate(pos, thr, o.confidence);
      det.damaged = moments(pos);
      det.null = moments(neg);
      d.detection = std::move(det);
    }
    res.damaged.push_back(std::move(d));
  }

  // POD per condition: hit iff DI > the condition's threshold.
  for (std::size_t c = 0; c < in.conditions; ++c) {
    const double thr = res.conditions[c].threshold_value();
    std::vector<double> sev, di;
    std::map<double, std::pair<std::size_t, std::size_t>> per_sev;  // severity -> (n, hits)
    for (std::size_t s = 0; s < in.scenarios.size(); ++s) {
      const ScenarioLabel& sc = in.scenarios[s];
      if (sc.condition != c || sc.healthy()) continue;
      for (double v : scores(s)) {
        sev.push_back(sc.severity);
        di.push_back(v);
        if (std::isfinite(thr)) {
          auto& ph = per_sev[sc.severity];
          ++ph.first;
          ph.second += v > thr ? 1 : 0;
        }
      }
    }
    if (sev.empty() || !std::isfinite(thr)) continue;
    PodResult p;
    for (const auto& [sv, nh] : per_sev)
      p.bins.push_back({sv, nh.first, nh.second, proportion_interval(nh.second, nh.first, o.confidence)});
    const auto [smin, smax] = std::minmax_element(sev.begin(), sev.end());
    p.max_severity = *smax;
    PodOptions po;
    po.link = o.pod_link;
    po.confidence = o.confidence;
    po.pod_level = o.pod_level;
    // The curve over the severities studied only: beyond them it is the model's guess, not the data's.
    po.curve_min = po.curve_max = 0.0;
    p.fit = fit_pod(sev, di, thr, po);
    p.has_estimates = p.fit.status == PodStatus::ok || p.fit.status == PodStatus::nonpositive_slope;
    p.has_a_p = p.fit.status == PodStatus::ok;
    // The band's own warning repeats what a_p_status says when a90 is not reported.
    for (const auto& w : p.fit.warnings)
      if (p.fit.a_p_status == PodApStatus::ok || w.rfind("slope not significant", 0) != 0) p.warnings.push_back(w);
    res.conditions[c].pod = std::move(p);
  }

  // The frontier: each damage case of each feature over its n.
  std::vector<std::size_t> feats;
  for (const auto& v : res.variants)
    if (std::find(feats.begin(), feats.end(), v.feature) == feats.end()) feats.push_back(v.feature);
  for (std::size_t f : feats)
    for (std::size_t s = 0; s < input.scenarios.size(); ++s) {
      FrontierSeries fs;
      fs.scenario = s;
      fs.feature = f;
      std::vector<std::pair<std::uint64_t, Proportion>> points;
      for (std::size_t k = 0; k < res.damaged.size(); ++k) {
        const DamagedResult& d = res.damaged[k];
        const Variant& v = res.cell_variant(d.scenario);
        if (res.cell_scenario(d.scenario) == s && v.feature == f && d.detection) fs.damaged.push_back(k);
      }
      if (fs.damaged.empty()) continue;
      std::stable_sort(fs.damaged.begin(), fs.damaged.end(), [&](std::size_t a, std::size_t b) {
        return res.cell_variant(res.damaged[a].scenario).crossings < res.cell_variant(res.damaged[b].scenario).crossings;
      });
      for (std::size_t k : fs.damaged)
        points.emplace_back(res.cell_variant(res.damaged[k].scenario).crossings, res.damaged[k].detection->rate);
      fs.crossings_needed = crossings_needed(points, o.frontier_pod);
      res.frontier.push_back(std::move(fs));
    }
  return res;
}

}  // namespace driveby::stats
