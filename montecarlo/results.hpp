#pragma once
// The front door to a study's result files: scenarios.csv, crossings.csv,
// and samples.csv or samples.h5 (one row per sample, assessment and frame)
// with the resume scan of an existing samples file; the command line and
// the Python module's load_study read samples through it (python/driveby
// reads scenarios.csv with pandas and samples.h5's /features with h5py
// itself). Columns: docs/studies.md. The columns and checks are
// results_schema.hpp's, each samples format has one owner (samples_csv.hpp,
// samples_hdf5.hpp), and the functions here pick between them by format_of.
#include "montecarlo/result_files.hpp"
#include "montecarlo/results_schema.hpp"
#include "montecarlo/samples_csv.hpp"

#include <cstdint>
#include <optional>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace driveby::montecarlo {

/// scenarios.csv text.
std::string scenarios_csv(const Study& study);

/// Header line of crossings.csv (with '\n') of a study with one feature
/// variant and no random damage: the columns above, then `window`.
std::string crossings_header();
/// Header line of the study's crossings.csv (damage columns when
/// random_damage(study)), ending in the window columns: `window` (samples
/// per frame of the first feature variant) and `window_<name>` for every
/// further variant, as samples.h5's /features/window and window_<name>.
std::string crossings_header(const Study& study);
/// Appends the rows of the crossings of global sample `index`: its fresh
/// references (index order), then its test crossings (index order).
void append_crossing_rows(std::string& out, const Study& study, std::uint64_t index,
                          const CrossingWindows& windows);
/// Writes crossings.csv afresh (a temporary file renamed over `path`): the
/// header, every baseline reference, and the rows of the first
/// `samples_done` samples, the prefix a resumed samples.csv keeps. The
/// draws are pure functions of the ids, so nothing is simulated.
void write_crossings_head(const std::filesystem::path& path, const Study& study, std::uint64_t samples_done);

/// Reads scenarios.csv: ids 0, 1, 2, ... in order, severities in [0, 1), a
/// position for every damaged scenario. Throws ResultsError.
std::vector<ScenarioRow> read_scenarios(const std::filesystem::path& path);

/// Streams samples.csv (samples.h5 when the path ends in .h5: the same
/// checks, rows numbered from 1), one sample at a time, into `on_sample` (the view's
/// rows live until the next call). Refuses (ResultsError, naming the line):
/// a header without this version's columns, a ragged row, a cell that is not
/// of its column's kind, a negative DI (or an infinite one, unless allowed),
/// a scenario outside the layout, a sample id >= samples_per_scenario (more samples than declared),
/// a feature or crossings value the layout does not declare, a
/// (scenario, sample, variant, n) seen before (duplicate) or smaller than the
/// one before it (out of order), frames out of order and a block with the
/// wrong number of frame rows (except the last one of the file, which may be cut).
SamplesReadSummary read_samples(const std::filesystem::path& path, const SamplesLayout& layout,
                                const std::function<void(const SampleView&)>& on_sample,
                                const SamplesReadOptions& options = {});

/// The study_hash a samples file records of the study that wrote it
/// (samples.h5's root attribute), or none for a format that records none
/// (samples.csv). Throws ResultsError.
std::optional<std::string> samples_study_hash(const std::filesystem::path& path);

/// Reads samples.csv (or samples.h5, by its extension .h5) for a resume:
/// checks the header (the datasets), counts the complete samples at its head
/// (every sample in global order, none missing) and where they end. Throws
/// ResultsError (a std::runtime_error) if the header is not this version's
/// or a row is refused by read_samples or not the next sample; for samples.h5
/// also if `output` asks for features the file lacks, or the reverse.
ResumeScan scan_samples(const std::filesystem::path& path, const Study& study, const SamplesOutput& output = {});

/// The rows of crossings.csv for committed samples (after
/// write_crossings_head), in sample order.
class CrossingsWriter {
 public:
  CrossingsWriter(const std::filesystem::path& path, const Study& study)
      : file_(path), study_(study), windows_(study) {}
  void append(std::span<const SampleResult> samples);
  void close() { file_.close(); }

 private:
  AppendedFile file_;
  const Study& study_;
  CrossingWindows windows_;
  std::string buffer_;
};

/// Opens samples.csv / samples.h5 (`path`) for a run: a fresh file when
/// scan.samples_done == 0 and nothing valid is there, else the file cut back
/// to the scanned prefix. Throws ResultsError naming the file.
std::unique_ptr<SamplesWriter> open_samples_writer(const std::filesystem::path& path, const Study& study,
                                                   const SamplesOutput& output, const ResumeScan& scan);

}  // namespace driveby::montecarlo
