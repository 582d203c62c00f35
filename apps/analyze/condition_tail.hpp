#pragma once
// `driveby analyze`: the healthy score's tail against the measured
// conditions (issue 27 item 3). Healthy assessments are binned by their
// speed's offset from the grid speed and by their payload's offset from the
// nominal factor 1; per bin, how many there are and how many exceed the
// detection threshold of their (feature, n, speed, track class). A few
// off-nominal crossings that set the threshold show up as the exceedances
// piling into the outer bins. Also the condition gates' kept fractions
// (study.json runs[].gates).
#include "apps/analyze/study_results.hpp"
#include "stats/analysis.hpp"

#include <nlohmann/json.hpp>

#include <string>

namespace driveby::app {

struct ConditionTail {
  std::string csv;        ///< condition_tail.csv
  nlohmann::json report;  ///< report.json "condition_tail": the same rows, and the gates
  std::string printed;    ///< a line for the printed summary (the gates), may be empty
};

/// `in` and `result`: the analysis of the chosen score (its summaries and thresholds).
ConditionTail condition_tail(const StudyResults& s, const stats::AnalysisInput& in,
                             const stats::AnalysisResult& result);

}  // namespace driveby::app
