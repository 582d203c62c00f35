#pragma once
// Internal to the writers of `driveby analyze` (analysis_tables.cpp,
// analysis_warnings.cpp, analysis_report.cpp, analysis_summary.cpp,
// random_damage_report.cpp): the small helpers and the field-list machinery
// they share. Not an interface: apps/analyze/analysis_report.hpp is.
#include "apps/analyze/analysis_report.hpp"
#include "apps/common/csv_table.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace driveby::app::report_detail {

namespace st = driveby::stats;
using nlohmann::json;

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using Scenario = montecarlo::ScenarioRow;

inline std::string join(const std::vector<std::string>& v, const char* sep = "; ") {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

/// Three significant digits, for the printed summary.
inline std::string num(double v, int digits = 3) {
  if (std::isnan(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

inline json jnum(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

inline const char* gpd_status(st::GpdStatus g) {
  switch (g) {
    case st::GpdStatus::ok: return "ok";
    case st::GpdStatus::too_few_exceedances: return "too_few_exceedances";
    case st::GpdStatus::degenerate: return "degenerate";
    case st::GpdStatus::failed: return "failed";
  }
  return "failed";
}

inline const char* interval_name(st::AucInterval i) { return i == st::AucInterval::logit ? "logit" : "clamp"; }

/// The variant a row belongs to (its feature name and n).
struct Label {
  std::string_view feature;
  std::uint64_t crossings = 1;
};

template <class Row>
using Fields = std::vector<CsvField<Row>>;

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

inline const Condition& condition_of(const AnalysisContext& c, std::size_t scenario) {
  return c.study.conditions[c.study.condition_of[scenario]];
}

inline bool show_labels(const AnalysisContext& c, const st::AnalysisResult& r) {
  return c.study.labelled || r.variants.size() > 1 || c.input.features.at(r.variants.at(0).feature) != "default" ||
         r.variants[0].crossings != 1;
}

inline Label label_of(const AnalysisContext& c, const st::Variant& v) { return {c.input.features.at(v.feature), v.crossings}; }

/// A group's condition, and its variant when there are several to tell apart.
inline std::string group_text(const AnalysisContext& c, const st::AnalysisResult& r, std::size_t g) {
  std::string t = c.study.conditions[r.group_condition(g)].text();
  if (show_labels(c, r)) {
    const Label l = label_of(c, r.group_variant(g));
    t += ", feature " + std::string(l.feature) + ", n = " + std::to_string(l.crossings);
  }
  return t;
}

/// A cell's scenario, and its variant when there are several to tell apart.
inline std::string cell_text(const AnalysisContext& c, const st::AnalysisResult& r, std::size_t cell) {
  std::string t = "scenario " + std::to_string(c.study.scenarios[r.cell_scenario(cell)].scenario);
  if (show_labels(c, r)) {
    const Label l = label_of(c, r.cell_variant(cell));
    t += " (feature " + std::string(l.feature) + ", n = " + std::to_string(l.crossings) + ")";
  }
  return t;
}

/// The group (condition x variant) of a damaged cell.
inline std::size_t group_of(const AnalysisContext& c, const st::AnalysisResult& r, std::size_t cell) {
  return r.group_of_cell(cell, c.study.condition_of[r.cell_scenario(cell)]);
}

/// Whether a scenario is a random damage case (damage drawn per sample): its
/// scenario row then holds the bounds of the draws, not one damage.
inline bool is_drawn(const AnalysisContext& c, const Scenario& sc) {
  return sc.scenario < c.study.scenario_random.size() && c.study.scenario_random[sc.scenario];
}

/// A report.json entry `j` with the variant's keys (feature, crossings) when
/// the study has variants to tell apart.
inline json tagged(const AnalysisContext& c, const st::AnalysisResult& r, json j, const st::Variant& v) {
  if (!show_labels(c, r)) return j;
  json t = {{"feature", c.input.features.at(v.feature)}, {"crossings", v.crossings}};
  t.update(j);
  return t;
}

/// The printed form of `warnings` (analysis_warnings.cpp): one line per kind
/// of warning with the groups or cells it concerns.
std::string collapsed_warnings(const AnalysisContext& c, const st::AnalysisResult& r,
                               const std::vector<std::string>& warnings);

}  // namespace driveby::app::report_detail
