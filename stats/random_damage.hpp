#pragma once
// Detection statistics of damage drawn per sample (a random damage case):
// each assessment carries the severity and position its sample drew, so
// POD is fitted against the drawn severities (hit/miss, stats/pod), the
// response against them (a-hat vs a, stats/ahat), and the localisation
// error is followed along the drawn positions. Groups, thresholds and
// tolerance are those of stats::analyze (a variant x condition group's
// null threshold; the analysis' localisation tolerance).
#include "stats/ahat.hpp"
#include "stats/analysis.hpp"

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace driveby::stats {

struct RandomDamageOptions {
  std::size_t position_bins = 6;  ///< equal-width bins over the drawn positions, >= 1
  std::size_t severity_bands = 5; ///< equal-width bands over the drawn severities, >= 1
  bool IsValid(Problem* problem = nullptr) const;
};

/// Detection in one band of drawn severity: hits = summary > the group's
/// threshold. Across the groups of one feature and condition (one per n),
/// the bands give the frontier per severity: the smallest n whose
/// Clopper-Pearson lower bound reaches the target (crossings_needed).
struct SeverityBand {
  double lo = 0.0, hi = 0.0;            ///< [lo, hi) of the drawn severity (the last band includes hi)
  std::optional<Proportion> detection;  ///< when the band holds records and the group has a threshold
};

struct PositionBin {
  double lo = 0.0, hi = 0.0;   ///< [lo, hi) of the drawn position (the last bin includes hi)
  std::size_t n = 0;
  std::optional<LocalisationSummary> localisation;  ///< when n > 0
};

struct RandomDamageGroup {
  std::size_t group = 0;              ///< AnalysisResult group (variant x condition)
  std::vector<std::size_t> records;   ///< indices into the input records, in order
  double threshold = 0.0;             ///< the group's null threshold (NaN without one)
  std::optional<PodFit> pod;          ///< hit = summary > threshold, vs drawn severity
  std::optional<AhatFit> ahat;        ///< summary vs drawn severity, decision = threshold
  std::vector<std::string> warnings;  ///< why a fit is missing, and the fits' own
  std::optional<LocalisationSummary> localisation;  ///< over every record of the group
  std::vector<PositionBin> bins;
  std::vector<SeverityBand> bands;    ///< over the severities > 0 the group drew
};

/// The random-damage statistics of every group with such records.
/// `severity` and `position`: per input record, the drawn values of the
/// most severe region (NaN for records that are not of a random case).
/// std::invalid_argument for sizes that do not match the records.
std::vector<RandomDamageGroup> analyze_random_damage(const AnalysisInput& input, const AnalysisResult& result,
                                                     std::span<const double> severity,
                                                     std::span<const double> position,
                                                     const AnalysisOptions& options,
                                                     const RandomDamageOptions& random_options = {});

}  // namespace driveby::stats
