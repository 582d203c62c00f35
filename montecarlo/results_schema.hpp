#pragma once
// The results of a study, whatever file they are written to: the columns of
// samples.csv / samples.h5, scenarios.csv and crossings.csv (docs/studies.md)
// as typed rows, the rows a finished sample gives, the layout a study
// declares, the checks every reader applies (SampleBlocks) and the writer
// interface. No file format here: samples_csv.hpp and samples_hdf5.hpp each
// build on this header alone, and results.hpp picks between them.
//
// Each file's columns are listed once, in the X-macros below: the typed row,
// the header, the writer and the reader all expand the same list, so a new
// column (a feature variant, crossings per assessment, another score) is one
// line there plus where its value comes from.
#include "montecarlo/engine.hpp"
#include "montecarlo/results_error.hpp"

#include <array>
#include <concepts>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace driveby::montecarlo {

// Cell kinds: Count = unsigned integer; OptCount = unsigned integer or an
// empty cell; Index = signed integer; Flag = 0/1; Real = double, empty = NaN;
// Text = raw text (no commas). `feature` and `crossings` are the assessment
// columns: written only when multi_assessment(study), read as "default" and 1
// when a file has neither. The damage_* columns (the damage a sample's test
// crossings have: damage_regions = every region as position:length:severity,
// ';' between regions; the most severe region's values beside it) are
// written only when the study has a random damage case (random_damage),
// read as empty when a file lacks them.
// The score columns (mahalanobis, pca, regressed: per frame, like di) are
// written for the kinds of study.scores only, and read as NaN when a file
// lacks them. The third entry of a samples column is its unit as
// docs/studies.md gives it ("" for a count, a factor or a DI): samples.h5
// carries it as the dataset's `units` attribute.
#define DRIVEBY_SAMPLES_COLUMNS(X)              \
  X(scenario, Count, "")                  \
  X(sample, Count, "")                    \
  X(feature, Text, "")                    \
  X(crossings, Count, "")                 \
  X(speed_kmh, Real, "km/h")              \
  X(payload, Real, "")                    \
  X(ei_factor, Real, "")                  \
  X(profile_scenario, OptCount, "")       \
  X(profile_sample, OptCount, "")         \
  X(profile_substream, OptCount, "")      \
  X(ref_speed_kmh, Real, "km/h")          \
  X(ref_payload, Real, "")                \
  X(ref_ei_factor, Real, "")              \
  X(ref_profile_scenario, OptCount, "")   \
  X(ref_profile_sample, OptCount, "")     \
  X(ref_profile_substream, OptCount, "")  \
  X(damage_regions, Text, "")             \
  X(damage_count, OptCount, "")           \
  X(damage_severity, Real, "")            \
  X(damage_position, Real, "m")           \
  X(damage_length, Real, "m")             \
  X(ok, Flag, "")                         \
  X(frame, Index, "")                     \
  X(position, Real, "m")                  \
  X(di, Real, "")                         \
  X(di_max, Real, "")                     \
  X(di_max_position, Real, "m")           \
  X(mahalanobis, Real, "")                \
  X(pca, Real, "")                        \
  X(regressed, Real, "")                  \
  X(joint, Real, "")

#define DRIVEBY_SCENARIOS_COLUMNS(X) \
  X(scenario, Count)                 \
  X(speed_kmh, Real)                 \
  X(track_class, Text)               \
  X(damage, Text)                    \
  X(regions, Count)                  \
  X(severity, Real)                  \
  X(position, Real)                  \
  X(length, Real)                    \
  X(samples, Count)

// crossings.csv: one row per simulated crossing. role = baseline (a fixed
// reference of (speed, track class): group set, scenario and sample empty),
// reference or test; index = crossing k of its role. The profile and noise
// columns are the stream ids (docs/assessments.md: re-running a crossing).
#define DRIVEBY_CROSSINGS_COLUMNS(X) \
  X(role, Text)                      \
  X(group, OptCount)                 \
  X(scenario, OptCount)              \
  X(sample, OptCount)                \
  X(index, Count)                    \
  X(speed_kmh, Real)                 \
  X(payload, Real)                   \
  X(ei_factor, Real)                 \
  X(damage, Index)                   \
  X(damage_regions, Text)            \
  X(damage_count, OptCount)          \
  X(damage_severity, Real)           \
  X(damage_position, Real)           \
  X(damage_length, Real)             \
  X(profile_scenario, OptCount)      \
  X(profile_sample, OptCount)        \
  X(profile_substream, OptCount)     \
  X(profile_crossing, OptCount)      \
  X(noise_scenario, Count)           \
  X(noise_sample, Count)             \
  X(noise_substream, Count)          \
  X(noise_crossing, Count)           \
  X(paired_noise_scenario, Count)    \
  X(paired_noise_sample, Count)      \
  X(paired_noise_substream, Count)   \
  X(paired_noise_crossing, Count)

namespace cell {
using Count = std::uint64_t;
using OptCount = std::optional<std::uint64_t>;
using Index = std::int64_t;
using Flag = bool;
using Real = double;
using Text = std::string;
}  // namespace cell

/// One row of samples.csv.
struct SampleRow {
#define DRIVEBY_FIELD(name, kind, ...) cell::kind name{};
  DRIVEBY_SAMPLES_COLUMNS(DRIVEBY_FIELD)
#undef DRIVEBY_FIELD
  SampleRow() : feature("default"), crossings(1) {}
};

/// Calls f(name, cell) for every cell of a samples row, in column order.
template <class Row, class F>
  requires std::same_as<std::remove_const_t<Row>, SampleRow>
void for_each_cell(Row& row, F&& f) {
#define DRIVEBY_VISIT(name, kind, ...) f(#name, row.name);
  DRIVEBY_SAMPLES_COLUMNS(DRIVEBY_VISIT)
#undef DRIVEBY_VISIT
}

/// The score column of kind `k` of a row (NaN when the file has none).
double score_of(const SampleRow& row, ScoreKind k);

/// One row of scenarios.csv.
struct ScenarioRow {
#define DRIVEBY_FIELD(name, kind, ...) cell::kind name{};
  DRIVEBY_SCENARIOS_COLUMNS(DRIVEBY_FIELD)
#undef DRIVEBY_FIELD
  bool healthy() const { return severity == 0.0; }
};

/// One row of crossings.csv.
struct CrossingRow {
#define DRIVEBY_FIELD(name, kind, ...) cell::kind name{};
  DRIVEBY_CROSSINGS_COLUMNS(DRIVEBY_FIELD)
#undef DRIVEBY_FIELD
};

/// Appends a cell as text: a number as the shortest text that reads back to
/// the same double (so equal results give equal bytes), NaN and an empty
/// optional as nothing, a flag as 0 or 1.
namespace cell {
void put(std::string& out, double v);
void put(std::string& out, std::uint64_t v);
void put(std::string& out, std::int64_t v);
void put(std::string& out, const std::optional<std::uint64_t>& v);
void put(std::string& out, bool v);
void put(std::string& out, const std::string& v);
}  // namespace cell

// Every cell of a scenarios or crossings row, in its file's column order (const or not).
#define DRIVEBY_VISIT(name, kind, ...) f(#name, row.name);
template <class Row, class F>
  requires std::same_as<std::remove_const_t<Row>, ScenarioRow>
void for_each_cell(Row& row, F&& f) {
  DRIVEBY_SCENARIOS_COLUMNS(DRIVEBY_VISIT)
}
template <class Row, class F>
  requires std::same_as<std::remove_const_t<Row>, CrossingRow>
void for_each_cell(Row& row, F&& f) {
  DRIVEBY_CROSSINGS_COLUMNS(DRIVEBY_VISIT)
}
#undef DRIVEBY_VISIT

/// Every column of each file, in order, optional ones included.
#define DRIVEBY_NAME(name, kind, ...) #name,
inline constexpr std::array kSampleColumns{DRIVEBY_SAMPLES_COLUMNS(DRIVEBY_NAME)};
inline constexpr std::array kScenarioColumns{DRIVEBY_SCENARIOS_COLUMNS(DRIVEBY_NAME)};
inline constexpr std::array kCrossingColumns{DRIVEBY_CROSSINGS_COLUMNS(DRIVEBY_NAME)};
#undef DRIVEBY_NAME

/// Columns a file may lack (the assessment columns of a single-assessment study).
bool optional_column(std::string_view name);
/// Columns of a study with a random damage case only.
bool damage_column(std::string_view name);
/// The score columns of samples.csv: present for the study's score kinds only.
bool score_column(std::string_view name);
/// Whether a file may lack column `name` (any of the three above).
bool may_be_absent(std::string_view name);

/// Which optional column groups a file has: the assessment columns, the
/// drawn-damage columns, the score columns of these kinds (none if null).
struct Columns {
  bool optional = true;
  bool damage = false;
  const std::vector<std::string>* scores = nullptr;
};
/// Whether a file written with these columns carries column `name`.
bool written(std::string_view name, const Columns& c);
/// The study's score kinds as column names, in column order.
std::vector<std::string> score_names(const Study& study);
/// The optional columns a study's samples file has.
struct StudyColumns {
  std::vector<std::string> scores;
  Columns columns;
  explicit StudyColumns(const Study& study);
  StudyColumns(const StudyColumns&) = delete;
  StudyColumns& operator=(const StudyColumns&) = delete;
};

/// The rows append_sample_rows writes, handed to `on_row` one at a time
/// (the row is reused between calls): one source of values for every format.
void for_each_sample_row(const Study& study, const SampleResult& r, const std::function<void(const SampleRow&)>& on_row);
/// The column names of samples_header(study), in order.
std::vector<std::string> samples_columns(const Study& study);
/// The unit of a samples column (DRIVEBY_SAMPLES_COLUMNS), "" for none or an unknown name.
std::string_view samples_unit(std::string_view column);
/// The damage cells of a crossing (all empty for a crossing without damage).
void set_damage(const std::vector<vtbi::DamageRegion>& regions, cell::Text& cell_regions, cell::OptCount& count,
                cell::Real& severity, cell::Real& position, cell::Real& length);

/// What a study declares about its samples.csv (study.json, scenarios.csv).
struct SamplesLayout {
  std::uint64_t scenarios = 0;
  std::uint64_t samples_per_scenario = 0;
  std::size_t frames = 0;
  std::vector<std::string> variants{"default"};  ///< feature variant names, study order
  std::vector<std::uint64_t> crossings{1};       ///< n of the assessments, ascending
  /// Score columns the study writes (study.scores.kinds names); each must be
  /// present, and finite and >= 0 on every ok row.
  std::vector<std::string> scores;
};

/// The layout study.json and scenarios.csv declare for this study.
SamplesLayout samples_layout(const Study& study);

/// One assessment of one sample as read, (scenario, sample, variant, n): its
/// rows (frames rows, or one row when it failed). A sample is complete once
/// every variant's every n has been seen.
struct SampleView {
  std::uint64_t scenario = 0, sample = 0;
  std::size_t variant = 0;      ///< index into SamplesLayout::variants
  std::size_t assessment = 0;   ///< index into SamplesLayout::crossings
  std::string feature = "default";
  std::uint64_t crossings = 1;
  bool ok = false;
  std::span<const SampleRow> rows;
  std::size_t line = 0;           ///< 1-based line of its first row
  std::uintmax_t end_byte = 0;    ///< file offset just past its last row
};

/// The largest DI or score a reader accepts (analyze: SamplesReadOptions::
/// finite_di): the statistics sum squares of these values, and below 1e100
/// the squares of 10^9 samples sum far below DBL_MAX (1.8e308); a study's own
/// DI values are below 1e3.
inline constexpr double kMaxResultValue = 1e100;

struct SamplesReadOptions {
  /// A last line that does not parse or is out of order is dropped like a
  /// partial one (resume: the study may have died mid-write) instead of refused.
  bool drop_bad_last_line = false;
  /// Refuse an infinite DI (analyze: no statistic takes one). Resume leaves
  /// it: Eq. 9 gives +inf for an all-zero reference, and the study wrote it.
  bool finite_di = true;
};

struct SamplesReadSummary {
  std::uint64_t samples = 0;          ///< complete (sample, variant, n) blocks passed to the visitor
  bool partial_line = false;          ///< the file ends in a line without '\n' (ignored)
  bool dropped_last_line = false;     ///< drop_bad_last_line applied
  bool incomplete_last_sample = false;  ///< the last sample lacks frame rows (ignored)
  /// samples.h5: rows written past rows_committed (a study killed, or still
  /// running, mid-write): not read.
  std::uint64_t rows_past_commit = 0;
  std::uintmax_t valid_bytes = 0;     ///< end of the last complete sample (or of the header)
  std::uintmax_t file_bytes = 0;
};

/// "sample S of scenario C", and its (feature, n) when the layout has several.
std::string describe_block(const SamplesLayout& layout, std::uint64_t scenario, std::uint64_t sample, std::size_t v,
                           std::size_t a);

/// The checks of read_samples on rows one at a time, whatever file they come
/// from: assembles blocks and hands each complete one to `on_sample`.
/// Messages start "FILE:LINE: " (CSV) or "FILE: row N: " (`rows`, HDF5).
class SampleBlocks {
 public:
  SampleBlocks(const SamplesLayout& layout, std::string file, const std::function<void(const SampleView&)>& on_sample,
               const SamplesReadOptions& options, bool rows = false);
  /// Takes row `r`, found at line (or row) `at`; `end` is where it ends
  /// (file offset or row count), recorded as the end of a block it completes.
  void take(SampleRow&& r, std::size_t at, std::uintmax_t end);
  std::uint64_t samples() const { return samples_; }     ///< blocks emitted
  std::uintmax_t valid_end() const { return valid_end_; } ///< `end` of the last block emitted
  bool incomplete() const { return !rows_.empty(); }     ///< a block is waiting for frame rows
  /// "FILE:LINE: " or "FILE: row N: ".
  std::string where(std::size_t at) const;

 private:
  std::string describe_key(std::uint64_t key) const;
  const SamplesLayout& layout_;
  std::string file_;
  const std::function<void(const SampleView&)>& on_sample_;
  SamplesReadOptions options_;
  bool row_numbers_ = false;
  std::vector<SampleRow> rows_;
  std::size_t first_at_ = 0, variant_ = 0, assessment_ = 0;
  std::vector<std::uint64_t> seen_;
  bool have_last_ = false;
  std::uint64_t last_key_ = 0, samples_ = 0;
  std::uintmax_t valid_end_ = 0;
};
struct ResumeScan {
  std::uint64_t samples_done = 0;   ///< complete samples at the head of the file, in order
  std::uint64_t samples_failed = 0; ///< of those, the samples with a row of ok = 0
  std::uintmax_t valid_bytes = 0;   ///< CSV: length of the file holding exactly those samples
  std::uintmax_t file_bytes = 0;
  std::uint64_t rows = 0;           ///< HDF5: rows of those samples (the committed prefix kept)
  std::uint64_t file_rows = 0;      ///< HDF5: rows in the file (past `rows`: dropped)
};

/// How a study writes its samples: samples.csv or samples.h5 ([output]).
enum class SamplesFormat { csv, hdf5 };
const char* to_string(SamplesFormat f);
/// The format to_string names ("csv", "hdf5"), or none for any other text.
std::optional<SamplesFormat> samples_format_named(std::string_view name);
/// "samples.csv" or "samples.h5".
const char* samples_file_name(SamplesFormat f);

struct SamplesOutput {
  SamplesFormat format = SamplesFormat::csv;
  /// HDF5 only: every test crossing's MFCC in /features (docs/studies.md).
  bool features = false;
  /// HDF5 only: rows per chunk, and per commit of the file (docs/studies.md, Limits).
  std::size_t chunk_rows = 4096;
  std::string study_hash, version;  ///< root attributes of samples.h5
};
inline constexpr std::size_t kMaxChunkRows = std::size_t{1} << 20;
/// The format of a samples file by its name (samples.h5, or any path ending
/// in .h5: hdf5; else csv), or, given a study directory, of the samples
/// file in it (samples.h5 when it exists, else samples.csv): the one place
/// the format is told from a path.
SamplesFormat format_of(const std::filesystem::path& file_or_dir);

/// Where the sample rows of a study go, in sample order; one per study run.
class SamplesWriter {
 public:
  virtual ~SamplesWriter() = default;
  /// Writes committed samples (the engine's sink calls it).
  virtual void append(std::span<const SampleResult> samples) = 0;
  /// Writes what is buffered and closes the file; throws ResultsError.
  virtual void close() = 0;
};

}  // namespace driveby::montecarlo
