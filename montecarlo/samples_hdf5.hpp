#pragma once
// samples.h5: the HDF5 form of samples.csv (layout: docs/studies.md), built
// on results_schema.hpp (the columns and the row checks) alone; use the
// format-free entry points of results.hpp (read_samples, scan_samples,
// open_samples_writer), which come here for samples.h5 (format_of).
//
// Durability: rows reach the file a chunk at a time (SamplesOutput::
// chunk_rows). After each write the root attributes rows_committed and
// samples_committed name the complete samples written, and the file is
// flushed (H5Fflush); anything past them (the rows of a sample cut by a
// kill) is dropped on resume. Every numeric chunk carries a Fletcher-32 checksum, so
// a chunk a crash left half written is reported, never read as numbers.
// HDF5's own error printing is turned off: every failure is a ResultsError
// naming the file.
#include "montecarlo/results_schema.hpp"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>

namespace driveby::montecarlo {

/// read_samples for samples.h5: the first rows_committed rows of /samples,
/// checked like samples.csv's lines (SampleBlocks, rows numbered from 1).
SamplesReadSummary read_samples_hdf5(const std::filesystem::path& path, const SamplesLayout& layout,
                                     const std::function<void(const SampleView&)>& on_sample,
                                     const SamplesReadOptions& options = {});

/// The resume checks of samples.h5 before its rows are read: a driveby
/// samples.h5 with this study's columns (root attribute `columns`) and
/// study_hash, with /features exactly when output.features, the /features
/// chunk a resume appends to readable; returns the rows in /samples (at
/// least rows_committed: a kill may leave more). Throws ResultsError.
std::uint64_t check_hdf5_for_resume(const std::filesystem::path& path, const Study& study,
                                    const SamplesOutput& output);

/// The root attribute study_hash of samples.h5 (the study that wrote it).
/// Throws ResultsError.
std::string hdf5_study_hash(const std::filesystem::path& path);
/// The HDF5 SamplesWriter (open_samples_writer with SamplesFormat::hdf5).
std::unique_ptr<SamplesWriter> open_hdf5_writer(const std::filesystem::path& path, const Study& study,
                                                const SamplesOutput& output, const ResumeScan& scan);

/// The empty cell of an optional id column (profile_*, damage_count) in
/// samples.h5: the datasets' `_FillValue`. Ids stop below it (docs/studies.md,
/// Limits); 2^64 - 1 is a real id (the baseline references' sample).
inline constexpr std::uint64_t kHdf5EmptyId = ~std::uint64_t{0} - 1;

}  // namespace driveby::montecarlo
