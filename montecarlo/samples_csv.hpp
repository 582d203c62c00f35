#pragma once
// samples.csv (layout: docs/studies.md): the header of a study's columns,
// the rows of a finished sample, the reader with the checks of every format
// (results_schema.hpp, SampleBlocks), the resume check of its header and the
// writer. Built on results_schema.hpp alone; results.hpp's read_samples,
// scan_samples and open_samples_writer come here for samples.csv.
#include "montecarlo/results_schema.hpp"

#include <filesystem>
#include <functional>
#include <memory>
#include <string>

namespace driveby::montecarlo {

/// Header line of samples.csv (with '\n'), without the assessment and damage columns.
std::string samples_header();
/// Header line of the study's samples.csv (assessment columns when
/// multi_assessment(study)).
std::string samples_header(const Study& study);
/// Appends one row in the column order of samples_header() (of
/// samples_header(study) with assessment_columns and damage_columns as the study has them).
void append_row(std::string& out, const SampleRow& row, bool assessment_columns = false, bool damage_columns = false);
/// Appends the rows of one sample to `out`: for each (variant, n) in the
/// order of SampleResult::assessments, frames rows, or one row with
/// frame = -1 and empty DI when that assessment failed.
void append_sample_rows(std::string& out, const Study& study, const SampleResult& r);

/// read_samples for samples.csv (results.hpp: what it refuses).
SamplesReadSummary read_samples_csv(const std::filesystem::path& path, const SamplesLayout& layout,
                                    const std::function<void(const SampleView&)>& on_sample,
                                    const SamplesReadOptions& options = {});

/// The resume check of samples.csv before its rows are read: its header is
/// this study's. Returns false when the file ends inside the header (then
/// scan.file_bytes is its size: nothing valid to keep); throws ResultsError
/// for another header.
bool check_csv_for_resume(const std::filesystem::path& path, const Study& study, ResumeScan& scan);

/// The CSV SamplesWriter (open_samples_writer with SamplesFormat::csv).
std::unique_ptr<SamplesWriter> open_csv_writer(const std::filesystem::path& path, const Study& study,
                                               const ResumeScan& scan);

}  // namespace driveby::montecarlo
