#pragma once
// A finished (or interrupted) study's output directory, read for analysis:
// study.json (montecarlo::read_study_record), scenarios.csv
// (montecarlo::read_scenarios) and samples.csv or
// samples.h5 (montecarlo::read_samples, streamed into compact arrays: a sample costs
// its ids and 2 x frames doubles, whatever the file's text). Every problem
// is an InputError naming the file, the line and what is wrong.
#include "montecarlo/results.hpp"
#include "montecarlo/study_json.hpp"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace driveby::app {

/// (speed, track class): the group of scenarios sharing a null distribution.
struct Condition {
  double speed = 0.0;
  std::string track;
  std::string label() const;  ///< "144kmh_low" (figure names)
  std::string text() const;   ///< "144 km/h, track low"
};

struct StudyResults {
  montecarlo::StudyRecord record;                     ///< study.json read by montecarlo's one reader
  std::vector<montecarlo::ScenarioRow> scenarios;     ///< by id
  std::vector<std::size_t> condition_of;              ///< condition of each scenario
  std::vector<Condition> conditions;                  ///< in order of first appearance
  std::size_t frames = 0;
  // The complete, successful assessments (sample x variant x n) in file order.
  std::vector<std::uint32_t> sample_scenario;
  std::vector<std::uint64_t> sample_id;
  /// Each assessment's feature variant (index into `features`, in order of
  /// first appearance) and number of crossings; a sample gives one
  /// assessment per (variant, n), so these are per assessment, like sample_id.
  std::vector<std::uint32_t> sample_feature;
  std::vector<std::uint64_t> sample_crossings;
  std::vector<std::string> features{"default"};  ///< the study's variant names, study order
  /// The study has variants to tell apart (more than one, one not named
  /// default, or crossings != [1]): samples.csv, and so every analyze table, carries them.
  bool labelled = false;
  /// Per assessment: the most severe region its sample drew, for scenarios
  /// of a random damage case (NaN otherwise, and in studies without one).
  std::vector<double> sample_damage_severity, sample_damage_position;
  std::vector<bool> scenario_random;  ///< by scenario id: a random damage case
  /// Per assessment: its sample's first test crossing's speed (km/h) and payload factor.
  std::vector<double> sample_speed, sample_payload;
  bool random_damage() const;
  std::vector<double> position, di;  ///< samples x frames, row-major
  /// The score columns of a study with [scores] (study.json scores.columns),
  /// each samples x frames like `di`.
  std::vector<std::string> score_names;
  std::vector<std::vector<double>> score_values;
  /// The values of score `name` ("di" or a score column); null if the study has none.
  const std::vector<double>* values(const std::string& name) const;
  std::size_t failed = 0;
  std::vector<std::string> warnings;
  std::size_t samples() const { return sample_id.size(); }  ///< assessments
};

/// How read_study reads (Python's load_study: the same reader as analyze).
struct StudyReadOptions {
  std::string source = "auto";  ///< "auto" (study.json's samples_file; without it samples.h5 when the folder has one), "csv" or "h5"
  /// Called with every block read, failed samples too, before it is kept.
  std::function<void(const montecarlo::SampleView&)> on_sample;
};

StudyResults read_study(const std::filesystem::path& dir, const StudyReadOptions& options = {});

}  // namespace driveby::app
