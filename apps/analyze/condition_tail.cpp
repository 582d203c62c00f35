#include "apps/analyze/condition_tail.hpp"

#include "apps/common/csv_table.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

namespace driveby::app {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// Bin edges: speed offset in km/h (the gate is +-1.5 km/h), payload
/// offset as a factor (the in-service payload spread is +-0.05).
const std::vector<double> kSpeedEdges{-kInf, -2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, kInf};
const std::vector<double> kPayloadEdges{-kInf, -0.04, -0.02, 0.0, 0.02, 0.04, kInf};

struct Row {
  std::string feature;
  std::uint64_t crossings = 1;
  double speed = 0.0;
  std::string track, axis;
  double lo = 0.0, hi = 0.0;
  std::size_t healthy = 0, above = 0;
  double threshold = 0.0, median = 0.0, max = 0.0;
};

/// The bin of x among edges (lo, hi]; the first bin also takes -inf.
std::size_t bin_of(const std::vector<double>& edges, double x) {
  for (std::size_t b = 1; b + 1 < edges.size(); ++b)
    if (x <= edges[b]) return b - 1;
  return edges.size() - 2;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

ConditionTail condition_tail(const StudyResults& s, const stats::AnalysisInput& in,
                             const stats::AnalysisResult& result) {
  ConditionTail out;
  std::vector<std::size_t> variant_of;
  (void)stats::record_variants(in.records, &variant_of);  // the grouping analyze used
  const std::size_t C = result.input_conditions;
  struct Axis {
    const char* name;
    const std::vector<double>* edges;
  };
  const Axis axes[] = {{"speed_offset_kmh", &kSpeedEdges}, {"payload_offset", &kPayloadEdges}};
  std::vector<Row> rows;
  for (std::size_t g = 0; g < result.conditions.size(); ++g) {
    const double threshold = result.conditions[g].threshold_value();
    if (!std::isfinite(threshold)) continue;
    const std::size_t c = result.group_condition(g);
    const stats::Variant& var = result.group_variant(g);
    for (const Axis& axis : axes) {
      const std::size_t B = axis.edges->size() - 1;
      std::vector<std::vector<double>> values(B);
      for (std::size_t i = 0; i < in.records.size(); ++i) {
        const stats::AssessmentRecord& r = in.records[i];
        if (variant_of[i] * C + s.condition_of[r.scenario] != g || !s.scenarios[r.scenario].healthy()) continue;
        const double x = axis.edges == &kSpeedEdges ? s.sample_speed[i] - s.conditions[c].speed
                                                    : s.sample_payload[i] - 1.0;
        if (!std::isfinite(x) || !std::isfinite(r.di)) continue;
        values[bin_of(*axis.edges, x)].push_back(r.di);
      }
      for (std::size_t b = 0; b < B; ++b) {
        if (values[b].empty()) continue;
        Row row;
        row.feature = s.features.at(var.feature);
        row.crossings = var.crossings;
        row.speed = s.conditions[c].speed;
        row.track = s.conditions[c].track;
        row.axis = axis.name;
        row.lo = (*axis.edges)[b];
        row.hi = (*axis.edges)[b + 1];
        row.healthy = values[b].size();
        row.above = static_cast<std::size_t>(
            std::count_if(values[b].begin(), values[b].end(), [&](double v) { return v > threshold; }));
        row.threshold = threshold;
        row.median = median(values[b]);
        row.max = *std::max_element(values[b].begin(), values[b].end());
        rows.push_back(std::move(row));
      }
    }
  }
  // An open end is written as an empty cell in the CSV and null in JSON: no inf.
  auto edge = [](double v) { return std::isfinite(v) ? v : std::nan(""); };
  const std::vector<CsvField<Row>> fields{
      {"feature", [](const Row& r) { return CsvCell(r.feature); }},
      {"crossings", [](const Row& r) { return CsvCell(r.crossings); }},
      {"speed_kmh", [](const Row& r) { return CsvCell(r.speed); }},
      {"track_class", [](const Row& r) { return CsvCell(r.track); }},
      {"axis", [](const Row& r) { return CsvCell(r.axis); }},
      {"bin_lo", [&](const Row& r) { return CsvCell(edge(r.lo)); }},
      {"bin_hi", [&](const Row& r) { return CsvCell(edge(r.hi)); }},
      {"healthy", [](const Row& r) { return CsvCell(r.healthy); }},
      {"above_threshold", [](const Row& r) { return CsvCell(r.above); }},
      {"threshold", [](const Row& r) { return CsvCell(r.threshold); }},
      {"median", [](const Row& r) { return CsvCell(r.median); }},
      {"max", [](const Row& r) { return CsvCell(r.max); }},
  };
  out.csv = csv_header(fields);
  nlohmann::json jrows = nlohmann::json::array();
  for (const Row& r : rows) {
    csv_append(out.csv, fields, r);
    nlohmann::json j = {{"feature", r.feature},  {"crossings", r.crossings}, {"speed_kmh", r.speed},
                        {"track_class", r.track}, {"axis", r.axis},          {"healthy", r.healthy},
                        {"above_threshold", r.above}, {"threshold", r.threshold}, {"median", r.median},
                        {"max", r.max}};
    j["bin_lo"] = std::isfinite(r.lo) ? nlohmann::json(r.lo) : nlohmann::json(nullptr);
    j["bin_hi"] = std::isfinite(r.hi) ? nlohmann::json(r.hi) : nlohmann::json(nullptr);
    jrows.push_back(std::move(j));
  }
  out.report = {{"file", "condition_tail.csv"},
                {"conditions", "each healthy assessment binned by the speed (offset from its grid speed, km/h) and "
                               "payload factor (offset from 1) of its first test crossing (samples.csv speed_kmh, "
                               "payload; exact for n = 1); above_threshold counts the summaries above the "
                               "threshold of its (feature, n, speed, track class)"},
                {"rows", std::move(jrows)}};

  // The gates' kept fractions, summed over the runs that wrote the samples.
  std::uint64_t tc = 0, tk = 0, rc = 0, rk = 0;
  bool gated = false;
  for (const montecarlo::StudyRunRecord& run : s.record.runs) {
    if (!run.gates) continue;
    gated = true;
    tc += run.gates->test_crossings;
    tk += run.gates->test_kept;
    rc = std::max(rc, run.gates->training_crossings);  // every run trains on the same set
    rk = std::max(rk, run.gates->training_kept);
  }
  if (gated) {
    out.report["gates"] = {{"test_crossings", tc}, {"test_kept", tk}, {"training_crossings", rc},
                           {"training_kept", rk}};
    char buf[256];
    std::snprintf(buf, sizeof buf, "gates: kept %llu of %llu test crossings", static_cast<unsigned long long>(tk),
                  static_cast<unsigned long long>(tc));
    out.printed = buf;
    if (tc > 0) {
      std::snprintf(buf, sizeof buf, " (%.1f %%)", 100.0 * static_cast<double>(tk) / static_cast<double>(tc));
      out.printed += buf;
    }
    if (rc > 0) {
      std::snprintf(buf, sizeof buf, ", %llu of %llu training crossings (%.1f %%)",
                    static_cast<unsigned long long>(rk), static_cast<unsigned long long>(rc),
                    100.0 * static_cast<double>(rk) / static_cast<double>(rc));
      out.printed += buf;
    }
    out.printed += "; an assessment averages its kept crossings, one with none kept is left out (failed)\n";
  }
  return out;
}

}  // namespace driveby::app
