#pragma once
// run.json of `driveby simulate` (docs/outputs.md): the typed record, its one
// writer (simulation_run.cpp fills it) and its one reader (every field
// type-checked, a wrong one named by its key), which the healthy-reference
// check of [features] (features.cpp) reads a reference run with. The field
// list and its checks are montecarlo/json_record.hpp's, as for study.json.
#include "kernels/common/problem.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace driveby::app {

struct RayleighRecord {
  double alpha = 0.0, beta = 0.0;  ///< C = alpha M + beta K
  bool operator==(const RayleighRecord&) const = default;
};

/// run.json, fields in the file's key order. Every one is optional to the
/// reader (a run.json of an earlier version may lack some); the writer
/// writes those that are set.
struct RunRecord {
  std::optional<std::vector<std::string>> channels;  ///< response.csv's columns
  std::optional<nlohmann::json> config;              ///< the resolved configuration
  std::optional<std::string> config_file;
  std::optional<double> crossing_end_time_s;
  std::optional<std::string> device;  ///< "cpu" or the GPU's name
  std::optional<std::uint64_t> dofs;
  std::optional<std::string> driveby_version;
  /// The [features] block (channel, fs, framing, mfcc, noise, reference,
  /// warnings: features.cpp); absent in a run without features.
  std::optional<nlohmann::json> features;
  std::optional<std::string> instruction_set;  ///< the fast solver's only
  std::optional<std::vector<std::string>> outputs;
  std::optional<RayleighRecord> rayleigh;
  std::optional<std::string> solver;
  std::optional<std::int64_t> steps;
  std::optional<std::string> units;
  std::optional<double> wall_seconds;
  bool operator==(const RunRecord&) const = default;
};

nlohmann::json to_json(const RunRecord& record);
/// Reads a parsed run.json; false with *problem = {key, what} at the first
/// field of the wrong type (key "" when the document is not an object).
bool read_run_record(const nlohmann::json& document, RunRecord* out, Problem* problem = nullptr);

}  // namespace driveby::app
