#pragma once
// The writers of `driveby analyze`: CSV tables, report.json and the printed
// summary, all from one stats::AnalysisResult (docs/analysis.md lists every
// column). Each CSV table's columns are one field list (name and value
// together), so a header and its rows cannot drift apart. One file per family:
// analysis_tables.cpp, analysis_warnings.cpp, analysis_report.cpp (report.json),
// analysis_summary.cpp and random_damage_report.cpp; their shared helpers are
// in analysis_internal.hpp.
#include "apps/analyze/study_results.hpp"
#include "stats/analysis.hpp"
#include "stats/random_damage.hpp"

#include <nlohmann/json.hpp>

#include <string>
#include <utility>
#include <vector>

namespace driveby::app {

/// What the writers need beside the result: the study, the records fed to
/// the analysis and the options in force.
struct AnalysisContext {
  const StudyResults& study;
  const stats::AnalysisInput& input;
  const stats::AnalysisOptions& options;
  std::string study_dir;
  std::string summary, summary_axis;  ///< the --summary text and its axis label
  bool no_figures = false;
  std::vector<std::string> extra_warnings;  ///< appended to analysis_warnings
  std::string score = "di";                 ///< the --score summarised
  /// A study with [scores]: every score's analysis (the chosen one among
  /// them), for frontier.csv's score column; empty: the one result, no column.
  std::vector<std::pair<std::string, const stats::AnalysisResult*>> frontier_scores;
};

/// The CSV files, by name, in the order they are listed in report.json.
std::vector<std::pair<std::string, std::string>> analysis_tables(const AnalysisContext& c,
                                                                  const stats::AnalysisResult& r);

/// Everything flagged, in a fixed order: the study's, then per cell (no
/// samples), per group (threshold), per damaged cell (AUC), per group (POD),
/// then the context's extra_warnings.
std::vector<std::string> analysis_warnings(const AnalysisContext& c, const stats::AnalysisResult& r);

/// report.json (figures: "skipped" or "pending"; the caller updates them).
nlohmann::json analysis_report(const AnalysisContext& c, const stats::AnalysisResult& r,
                               const std::vector<std::string>& outputs, const std::vector<std::string>& warnings);

/// The printed summary: per group its threshold, damaged cells and POD, the
/// frontier when the study has variants, then the warnings collapsed by kind
/// (the random damage lines, the condition tail and written_line follow it).
std::string analysis_summary(const AnalysisContext& c, const stats::AnalysisResult& r,
                             const std::vector<std::string>& warnings);
/// The closing line: exactly the files written (`outputs`, as report.json lists them) in out_dir.
std::string written_line(const std::string& out_dir, const std::vector<std::string>& outputs);

/// Damage drawn per sample (a random damage case): the drawn severity and
/// position of each input record (NaN for records of other cases) and the
/// statistics against them.
struct RandomDamageContext {
  std::vector<double> severity, position;
  std::vector<stats::RandomDamageGroup> groups;
};

/// pod_severity.csv, pod_severity_curve.csv, ahat.csv,
/// localisation_position.csv, random_damage_data.csv and
/// frontier_severity.csv (docs/analysis.md).
std::vector<std::pair<std::string, std::string>> random_damage_tables(const AnalysisContext& c,
                                                                       const stats::AnalysisResult& r,
                                                                       const RandomDamageContext& d);
/// report.json's "random_damage" entry: one object per group.
nlohmann::json random_damage_report(const AnalysisContext& c, const stats::AnalysisResult& r,
                                    const RandomDamageContext& d);
/// Printed lines: per group a90 and a90/95 of both methods, the localisation.
std::string random_damage_summary(const AnalysisContext& c, const stats::AnalysisResult& r,
                                  const RandomDamageContext& d);

}  // namespace driveby::app
