#include "stats/random_damage.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace driveby::stats {

namespace {

/// `count` equal-width bins over [lo, hi] of some drawn values (one bin when
/// they are all equal); the last bin includes hi.
struct EqualBins {
  double lo = 0.0, hi = 0.0, width = 0.0;
  std::size_t count = 1;
  EqualBins(std::span<const double> x, std::size_t bins)
      : lo(*std::min_element(x.begin(), x.end())), hi(*std::max_element(x.begin(), x.end())) {
    count = hi > lo ? bins : 1;
    width = (hi - lo) / static_cast<double>(count);
  }
  double lower(std::size_t b) const { return lo + width * static_cast<double>(b); }
  double upper(std::size_t b) const { return b + 1 == count ? hi : lower(b + 1); }
  std::size_t of(double v) const {
    return width > 0.0 ? std::min(count - 1, static_cast<std::size_t>((v - lo) / width)) : 0;
  }
};

}  // namespace

bool RandomDamageOptions::IsValid(Problem* problem) const {
  if (position_bins < 1) return fail(problem, "position_bins", "must be >= 1");
  return severity_bands >= 1 || fail(problem, "severity_bands", "must be >= 1");
}

std::vector<RandomDamageGroup> analyze_random_damage(const AnalysisInput& in, const AnalysisResult& res,
                                                     std::span<const double> severity,
                                                     std::span<const double> position,
                                                     const AnalysisOptions& o, const RandomDamageOptions& ro) {
  if (severity.size() != in.records.size() || position.size() != in.records.size())
    throw std::invalid_argument("random damage: one drawn severity and position per record");
  require_valid_phrase(ro, "random damage");
  std::vector<std::size_t> of_record;
  (void)record_variants(in.records, &of_record);
  const std::size_t C = std::max<std::size_t>(1, in.conditions);
  std::vector<RandomDamageGroup> out;
  for (std::size_t i = 0; i < in.records.size(); ++i) {
    if (!std::isfinite(severity[i])) continue;
    const std::size_t g = of_record[i] * C + in.scenarios.at(in.records[i].scenario).condition;
    auto it = std::find_if(out.begin(), out.end(), [&](const RandomDamageGroup& x) { return x.group == g; });
    if (it == out.end()) {
      out.push_back({});
      it = out.end() - 1;
      it->group = g;
      it->threshold = g < res.conditions.size() ? res.conditions[g].threshold_value() : std::nan("");
    }
    it->records.push_back(i);
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.group < b.group; });

  LocalisationOptions lo;
  lo.tolerance = res.tolerance;
  lo.confidence = o.confidence;
  for (RandomDamageGroup& G : out) {
    std::vector<double> a, score, truth, peak;
    for (std::size_t i : G.records) {
      a.push_back(severity[i]);
      score.push_back(in.records[i].di);
      if (std::isfinite(position[i]) && std::isfinite(in.records[i].peak_position)) {
        truth.push_back(position[i]);
        peak.push_back(in.records[i].peak_position);
      }
    }
    // Severity 0 (a draw quantised to none) is no flaw size: left out of the fits.
    std::vector<double> fa, fs;
    for (std::size_t k = 0; k < a.size(); ++k)
      if (a[k] > 0.0) {
        fa.push_back(a[k]);
        fs.push_back(score[k]);
      }
    if (fa.size() < a.size())
      G.warnings.push_back(std::to_string(a.size() - fa.size()) + " records drew severity 0: left out of the fits");
    if (!fa.empty()) {
      const EqualBins bands(fa, ro.severity_bands);
      for (std::size_t b = 0; b < bands.count; ++b) {
        SeverityBand band;
        band.lo = bands.lower(b);
        band.hi = bands.upper(b);
        std::size_t n = 0, hits = 0;
        for (std::size_t k = 0; k < fa.size(); ++k) {
          if (bands.of(fa[k]) != b) continue;
          ++n;
          if (fs[k] > G.threshold) ++hits;
        }
        if (n > 0 && std::isfinite(G.threshold)) band.detection = proportion_interval(hits, n, o.confidence);
        G.bands.push_back(band);
      }
    }
    if (!std::isfinite(G.threshold)) {
      G.warnings.push_back("no threshold (no healthy records in this group): no POD or a-hat fit");
    } else if (!fa.empty()) {
      PodOptions po;
      po.link = o.pod_link;
      po.pod_level = o.pod_level;
      po.confidence = o.confidence;
      G.pod = fit_pod(fa, fs, G.threshold, po);
      if (!G.pod->estimable()) G.warnings.push_back(std::string("hit/miss POD: ") + to_string(G.pod->status));
      for (const auto& w : G.pod->warnings) G.warnings.push_back("hit/miss POD: " + w);
      if (G.threshold > 0.0) {
        AhatOptions ao;
        ao.pod_level = o.pod_level;
        ao.confidence = o.confidence;
        G.ahat = fit_ahat(fa, fs, G.threshold, ao);
        if (!G.ahat->estimable()) G.warnings.push_back(std::string("a-hat vs a: ") + to_string(G.ahat->status));
        for (const auto& w : G.ahat->warnings) G.warnings.push_back("a-hat vs a: " + w);
      } else {
        G.warnings.push_back("a-hat vs a: the threshold is <= 0, so ln ahat_dec does not exist");
      }
    }
    if (truth.empty()) continue;
    G.localisation = localisation_summary(truth, peak, lo);
    const EqualBins bins(truth, ro.position_bins);
    for (std::size_t b = 0; b < bins.count; ++b) {
      PositionBin bin;
      bin.lo = bins.lower(b);
      bin.hi = bins.upper(b);
      std::vector<double> t, p;
      for (std::size_t k = 0; k < truth.size(); ++k) {
        if (bins.of(truth[k]) != b) continue;
        t.push_back(truth[k]);
        p.push_back(peak[k]);
      }
      bin.n = t.size();
      if (!t.empty()) bin.localisation = localisation_summary(t, p, lo);
      G.bins.push_back(std::move(bin));
    }
  }
  return out;
}

}  // namespace driveby::stats
