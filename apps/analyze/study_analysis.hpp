#pragma once
// `driveby analyze` without the command line: the detection statistics of a
// study directory as the tables and report.json the command writes, in
// memory, and the folder they go to, for the command
// (apps/cli/cmd_analyze.cpp, which writes them and draws the figures) and
// the Python module. Options and their ranges: docs/analysis.md; messages
// name them by their command-line flags.
#include "apps/common/directory_lock.hpp"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace driveby::app {

struct AnalyzeRequest {
  std::string dir;                 ///< the study's output directory
  std::string out;                 ///< where the tables go (empty: analysis_folder's default); named in the summary
  std::string summary = "max", score = "di";
  std::string pod_link = "logit";  ///< logit, probit or cloglog
  double far = 0.01, confidence = 0.95, pod = 0.9;
  std::optional<double> tolerance;  ///< unset: the frame spacing
  std::size_t bootstrap = 2000;
  bool no_figures = false;          ///< recorded in report.json
};

struct AnalyzeOutcome {
  /// The CSV tables by name, then "report.json" (figures "skipped" or
  /// "pending"), in the order the command writes them.
  std::vector<std::pair<std::string, std::string>> files;
  nlohmann::json report;
  std::string summary;  ///< what the command prints on stdout, before the figures
  std::filesystem::path out;  ///< the folder the files go to (analysis_folder)
};

/// Throws InputError for bad options or a study that cannot be analysed.
AnalyzeOutcome analyze_study(const AnalyzeRequest& request);

/// Where an analysis goes: `request.out` when given, else
/// DIR/analysis/<summary>-<score> (max-di, zmax-joint, at22.5-di, ...), so
/// analyses with another summary rule or score do not overwrite each other.
/// InputError for an unknown summary rule (checked only without `out`).
std::filesystem::path analysis_folder(const AnalyzeRequest& request);

/// Creates outcome.out, takes its lock (InputError, nothing written, when
/// another analyze or a study holds it) and writes outcome.files into it all
/// or nothing. The folder stays locked while the returned lock lives: the
/// command draws its figures and rewrites report.json under it.
std::unique_ptr<DirectoryLock> write_analysis(const AnalyzeOutcome& outcome);

}  // namespace driveby::app
