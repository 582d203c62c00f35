#pragma once
// study.json, the record a study's output directory carries (docs/studies.md
// "study.json"): what was run (the resolved study and its hash), how its
// samples are laid out, and one entry per run into the directory. This is the
// one place that knows the file: one writer (to_json), one reader
// (read_study_record: every field type-checked, a wrong one named by its key)
// and the resume check (resumable). What a study.json of an earlier driveby
// leaves out (damage_cases, samples_file) is inferred by the reader, here and
// nowhere else. The values themselves (the descriptions, the counts) come
// from the study runner (apps/study/); this file holds the format only.
#include "kernels/common/problem.hpp"
#include "kernels/simd/instruction_set.hpp"
#include "montecarlo/results_schema.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace driveby::montecarlo {

/// runs[].gates: the condition gates' counts of one run (docs/studies.md).
struct GateCountsRecord {
  std::uint64_t test_crossings = 0, test_kept = 0, training_crossings = 0, training_kept = 0;
  bool operator==(const GateCountsRecord&) const = default;
};

/// runs[].rank0: what rank 0 of an MPI job received and how long it wrote.
struct Rank0Record {
  std::uint64_t received_bytes = 0, received_samples = 0;
  double commit_seconds = 0.0;
  bool operator==(const Rank0Record&) const = default;
};

/// One run into the directory (runs[]). Every field is optional: a run
/// records what it knew when study.json was last written (a killed run has
/// no counts), and earlier versions wrote fewer fields.
struct StudyRunRecord {
  std::optional<std::string> started, finished, device, instruction_set, error;
  std::optional<std::int64_t> ranks, threads, arithmetic_revision;
  std::optional<std::uint64_t> lanes, simd_width, resumed_at_sample, samples, crossings, structures_factorised,
      failed_samples, training_crossings, next_sample;
  std::optional<double> wall_seconds, crossings_per_second, training_seconds, scoring_seconds;
  std::optional<std::vector<std::int64_t>> peak_rss_kib;
  std::optional<Rank0Record> rank0;
  std::optional<std::vector<std::string>> training_failures;
  std::optional<GateCountsRecord> gates;
  /// Keys this version does not know, kept as read so that a resume rewrites
  /// an earlier run's entry unchanged.
  nlohmann::json other = nlohmann::json::object();

  /// Runs recorded before the revision was were made with revision 1.
  std::int64_t revision() const { return arithmetic_revision.value_or(1); }
  /// "cpu" or the GPU's name; runs recorded before the GPU backend ran on the CPU.
  std::string device_name() const { return device.value_or("cpu"); }
  /// Runs recorded before the instruction set was ran the portable SSE2 build.
  std::string instruction_set_name() const { return instruction_set.value_or("sse2"); }
  bool operator==(const StudyRunRecord&) const = default;
};

/// output: the resolved [output] section.
struct OutputRecord {
  std::optional<std::string> format;  ///< "csv" or "hdf5"
  std::optional<bool> features;
  std::optional<std::uint64_t> chunk_rows;
  bool operator==(const OutputRecord&) const = default;
};

/// damage_cases[]: the grid's damage cases in study order, and which of them
/// draw their regions per sample (a random damage case).
struct DamageCaseRecord {
  std::string name;
  bool random = false;
  bool operator==(const DamageCaseRecord&) const = default;
};

/// samples_file: where the sample rows are and in which format.
struct SamplesFileRecord {
  SamplesFormat format = SamplesFormat::csv;
  std::string name = "samples.csv";
  bool operator==(const SamplesFileRecord&) const = default;
};

/// study.json. Fields in the file's key order (alphabetical); every one is
/// optional to the reader (a hand-written study.json for analyze may hold
/// only study_hash, seed, frames and samples_per_scenario: analysable()
/// says whether it is enough), and the writer writes those that are set.
struct StudyRecord {
  std::optional<nlohmann::json> assessment;  ///< the resolved [assessment]: crossings() reads it
  std::optional<std::vector<DamageCaseRecord>> damage_cases;
  std::optional<std::string> driveby_version;
  std::optional<std::vector<std::string>> feature_variants;
  std::optional<std::uint64_t> frames;
  std::optional<OutputRecord> output;
  std::optional<std::vector<std::string>> outputs;
  std::optional<nlohmann::json> reference;  ///< how references pair with tests, in words
  std::vector<StudyRunRecord> runs;
  std::optional<SamplesFileRecord> samples_file;
  std::optional<std::uint64_t> samples_per_scenario, samples_total, scenarios;
  /// The resolved [scores] and what the engine keeps, less `columns`.
  std::optional<nlohmann::json> scores;
  std::optional<std::vector<std::string>> score_columns;  ///< scores.columns: the samples' score columns
  std::optional<std::uint64_t> seed;
  std::optional<std::string> status, streams, study_file, study_hash;
  std::optional<nlohmann::json> study;        ///< the resolved study file
  std::optional<nlohmann::json> variability;  ///< the drawn operating conditions, in words

  /// assessment.crossings (ascending, >= 1; the reader checked it), {1} without [assessment].
  std::vector<std::uint64_t> crossings() const;
  /// feature_variants, {"default"} without them.
  std::vector<std::string> variants() const;
  /// Whether the damage case of this name is a random one (none in a study without damage_cases).
  bool random_case(const std::string& damage) const;
  /// The samples written before: the most any run says it reached (next_sample, resumed_at_sample).
  std::uint64_t samples_recorded() const;
  bool operator==(const StudyRecord&) const = default;
};

/// study.json's text: to_json(record).dump(2) and a newline.
nlohmann::json to_json(const StudyRecord& record);
std::string study_json_text(const StudyRecord& record);

/// Reads a parsed study.json into *out, each field present checked for its
/// type and range; false with *problem = {key, what} at the first wrong one
/// ({"runs[0].arithmetic_revision", "must be an integer (got string)"}; key
/// "" when the document is not an object). A field absent from a study.json
/// of an earlier version is inferred (damage_cases from the resolved
/// study's grid, samples_file from output.format or else from which samples
/// file `dir` holds); `dir` empty: no inference from the directory.
bool read_study_record(const nlohmann::json& document, const std::filesystem::path& dir, StudyRecord* out,
                       Problem* problem = nullptr);

/// Whether `record` names a study well enough to analyse its samples:
/// study_hash, seed, frames >= 1 and samples_per_scenario >= 1.
bool analysable(const StudyRecord& record, Problem* problem = nullptr);

/// What a run about to continue a study computes with.
struct ResumingRun {
  std::string study_hash;  ///< of the study file given now
  std::string study_file;  ///< its name, for the message
  std::int64_t arithmetic_revision = 0;
  simd::InstructionSet instruction_set = simd::InstructionSet::sse2;
  bool gpu = false;  ///< the crossings run on the GPU's lane step
};

/// Whether the study recorded in `previous` may be continued by `now`: the
/// same study (study_hash) computed with the same arithmetic (every earlier
/// run's arithmetic_revision, and fused multiply-adds or not: SSE2 does not
/// fuse, AVX2, AVX-512 and the GPU do). Else *problem says which field of
/// study.json differs and what to do ("study_hash", "runs[1].instruction_set").
bool resumable(const StudyRecord& previous, const ResumingRun& now, Problem* problem = nullptr);

}  // namespace driveby::montecarlo
