#pragma once
// The detection analysis of a study, as a pure function: labelled
// assessment records in, every statistic `driveby analyze` reports out
// (thresholds per condition, ROC/AUC and localisation per damaged scenario,
// POD per condition, per-scenario distributions and span profiles). No I/O:
// the command line reads the study and writes the result (docs/analysis.md).
//
// Grouping: records are split by their variant, a (feature, crossings)
// pair (in order of first appearance); within a variant, a condition's null sample is the DI of every healthy record of
// that condition; each damaged scenario is compared with the null sample of
// its own condition; the AUC bootstrap stream's scenario counter is the
// scenario's index, so a scenario's interval does not depend on the others.
#include "kernels/common/problem.hpp"
#include "stats/distribution.hpp"
#include "stats/localisation.hpp"
#include "stats/pod.hpp"
#include "stats/proportion.hpp"
#include "stats/records.hpp"
#include "stats/roc.hpp"
#include "stats/threshold.hpp"

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace driveby::stats {

struct AnalysisOptions {
  /// Largest accepted bootstrap_replicates: the AUC interval settles well
  /// before it, and beyond it time and memory grow with no gain.
  static constexpr std::size_t kMaxBootstrapReplicates = 100000;

  double far = 0.01;         ///< false-alarm rate of the threshold, in (0, 1)
  double confidence = 0.95;  ///< of every interval and bound, in (0, 1)
  std::optional<double> tolerance;  ///< localisation tolerance (>= 0, finite); default: the frame spacing
  std::size_t bootstrap_replicates = 2000;  ///< 0 = none, at most kMaxBootstrapReplicates
  std::uint64_t seed = 0;                   ///< bootstrap stream key (the study seed)
  PodLink pod_link = PodLink::logit;
  double pod_level = 0.9;  ///< p of a_p (0.9: a90)
  /// The detection rate whose Clopper-Pearson lower bound (at `confidence`)
  /// a number of crossings must reach to be `crossings_needed`, in (0, 1).
  double frontier_pod = 0.9;

  /// False when an option is out of range: the problem's key is analyze's
  /// flag ("far", "pod"), its `what` starts with the value (phrase():
  /// "far 0: the false-alarm rate must lie in (0, 1), e.g. 0.01").
  bool IsValid(Problem* problem = nullptr) const;
};

struct AnalysisInput {
  std::vector<ScenarioLabel> scenarios;    ///< by index
  std::vector<std::string> features{"default"};  ///< names of AssessmentRecord::feature
  std::size_t conditions = 0;              ///< conditions are 0 .. conditions-1
  std::vector<std::string> condition_names;  ///< for messages (optional; the index when absent)
  std::vector<AssessmentRecord> records;   ///< in study order
  std::size_t frames = 0;
  /// records.size() x frames, row-major: the DI profile of every record
  /// along the span and its frame positions.
  std::span<const double> frame_position, frame_di;
};

struct SpanPoint {
  double position = 0.0;  ///< of the scenario's first record
  std::size_t n = 0;
  Moments moments;
  std::vector<double> q;  ///< at 0.05, 0.25, 0.5, 0.75, 0.95 (type 7)
};

struct ScenarioResult {
  std::vector<std::size_t> records;  ///< indices into the input records, in order
  Moments moments;                   ///< of the summary DI (when records exist)
  Kde kde;
  std::vector<SpanPoint> span;       ///< per frame
};

struct ThresholdResult {
  ThresholdReport report;
  bool resolved = false;   ///< an order statistic certifies far: n >= min_n_for_far(far)
  Moments null;
  std::vector<std::string> warnings;  ///< the report's, and a poor GPD fit
};

struct PodBin {
  double severity = 0.0;
  std::size_t n = 0, hits = 0;
  Proportion rate;
};

struct PodResult {
  std::vector<PodBin> bins;  ///< by severity
  PodFit fit;
  bool has_estimates = false;  ///< beta0, beta1, mu, sigma are meaningful
  bool has_a_p = false;        ///< a_p and its bounds are meaningful
  double max_severity = 0.0;
  std::vector<std::string> warnings;
};

struct ConditionResult {
  std::size_t n_null = 0;
  bool has_damaged = false;
  std::optional<ThresholdResult> threshold;  ///< when the null sample is not empty
  std::optional<PodResult> pod;              ///< when there are damaged records and a threshold
  double threshold_value() const;            ///< NaN without a threshold
};

struct Detection {
  Roc roc;
  AucResult auc;
  OperatingPoint at_far;
  Proportion rate;  ///< DI > the condition's threshold
  Moments damaged, null;
};

struct DamagedResult {
  std::size_t scenario = 0;  ///< the cell (AnalysisResult::cell_scenario gives the scenario)
  LocalisationSummary localisation;
  std::optional<LocalisationSummary> detected;  ///< over the records above the threshold, if any
  /// The same from the DI maximum's frame, when the records carry max_peak_position.
  std::optional<LocalisationSummary> max_localisation, max_detected;
  std::optional<Detection> detection;           ///< when the condition has a null sample
};

/// A (feature, crossings) pair: the records of one variant form their own
/// thresholds, ROC, POD and localisation.
struct Variant {
  std::size_t feature = 0;
  std::uint64_t crossings = 1;
  friend bool operator==(const Variant&, const Variant&) = default;
};

/// One damage case of one feature over every n it was assessed at.
struct FrontierSeries {
  std::size_t scenario = 0;  ///< the input scenario
  std::size_t feature = 0;
  std::vector<std::size_t> damaged;  ///< indices into AnalysisResult::damaged (with a detection), n ascending
  /// The smallest n whose detection rate's Clopper-Pearson lower bound
  /// reaches frontier_pod; none when no n does.
  std::optional<std::uint64_t> crossings_needed;
};

struct AnalysisResult {
  double tolerance = 0.0;  ///< the localisation tolerance used
  /// Cells: for each variant v, for each input scenario s, cell v * S + s
  /// (S scenarios); groups: v * C + c (C conditions). With one variant the
  /// cells are the scenarios and the groups the conditions.
  std::vector<Variant> variants;
  std::size_t input_scenarios = 0, input_conditions = 0;
  std::vector<ScenarioResult> scenarios;    ///< by cell
  std::vector<ConditionResult> conditions;  ///< by group
  std::vector<DamagedResult> damaged;       ///< damaged cells with records, in cell order
  std::vector<FrontierSeries> frontier;     ///< by feature, then scenario
  std::size_t cell_scenario(std::size_t cell) const { return cell % input_scenarios; }
  const Variant& cell_variant(std::size_t cell) const { return variants[cell / input_scenarios]; }
  std::size_t group_condition(std::size_t g) const { return g % input_conditions; }
  const Variant& group_variant(std::size_t g) const { return variants[g / input_conditions]; }
  std::size_t group_of_cell(std::size_t cell, std::size_t condition) const {
    return cell / input_scenarios * input_conditions + condition;
  }
};

/// The smallest n among `points` (n ascending, each with its detection rate)
/// whose rate's Clopper-Pearson lower bound reaches `pod`; none otherwise.
std::optional<std::uint64_t> crossings_needed(std::span<const std::pair<std::uint64_t, Proportion>> points, double pod);

/// The variants of `records` in order of first appearance, and each record's variant.
std::vector<Variant> record_variants(std::span<const AssessmentRecord> records, std::vector<std::size_t>* of_record);

/// The whole analysis. std::invalid_argument on invalid options, a record
/// outside the scenarios, a scenario outside the conditions, no records, or
/// no healthy record at all (no null distribution).
AnalysisResult analyze(const AnalysisInput& input, const AnalysisOptions& options);

}  // namespace driveby::stats
