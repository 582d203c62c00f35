#pragma once
// Internal to samples.h5 (samples_hdf5.cpp): the root group's arrays for
// xarray (SampleGrid) and the crossings' conditions over a dimension
// (Conditions, also over /features/crossing).
#include "montecarlo/samples_hdf5_columns.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace driveby::montecarlo::detail {

/// The conditions of a crossing over a dimension (`sample` of the grid,
/// `crossing` of /features): the coordinates xarray attaches to the arrays
/// along it (the `coordinates` attribute, CF conventions).
class Conditions {
 public:
  /// scenario; the drawn speed, payload and EI factor; the damage case's
  /// name and its most severe region (drawn, for a random case).
  static const std::vector<std::pair<const char*, Kind>>& specs();
  static std::string names();

  void create(hid_t group, hid_t scale, hsize_t chunk, const std::string& file);
  /// False (nothing opened) for a file written before them.
  bool open(hid_t group, const std::string& file);
  bool enabled() const { return !columns_.empty(); }

  void push(const Study& study, std::uint64_t scenario_id, const CrossingDraw& d);
  void write(hsize_t at, std::size_t n, const std::string& file);
  void truncate(hsize_t n, const std::string& file);

 private:
  void init();
  std::vector<Column> columns_;
};

/// samples.h5's root group as arrays (docs/studies.md, "samples.h5 as
/// arrays"): di and every score kind as [sample, assessment, frame], ok as
/// [sample, assessment], the conditions of each sample (its test crossing
/// 0) over `sample`, each assessment's feature variant and n over
/// `assessment`, the frame positions over `frame`; all netCDF-4 dimensions
/// (HDF5 dimension scales), so xarray opens the root as one Dataset. The
/// same values as /samples, taken from the same rows (for_each_sample_row).
class SampleGrid {
 public:
  SampleGrid(const Study& study, std::string file, std::size_t chunk_rows);

  std::size_t assessments() const { return feature_.size(); }
  bool enabled() const { return sample_.get() >= 0; }
  std::size_t chunk() const { return chunk_; }
  std::size_t buffered() const { return buffered_; }
  std::uint64_t in_file() const { return in_file_; }

  void create(hid_t root);

  /// Resume: false for a file written before the grid (it goes on without).
  bool open(hid_t root);

  void truncate(std::uint64_t samples);

  void push(const SampleResult& r);

  /// Writes the first n buffered samples after the ones in the file.
  void write(std::size_t n);

  void close();

 private:
  std::vector<std::string> labels() const;
  Handle fixed_dataset(hid_t group, const char* name, hid_t type, std::size_t n);
  void write_all(hid_t d, hid_t mem_t, const void* data, const char* name);
  Handle fixed_strings(hid_t group, const char* name, const std::vector<std::string>& values);
  /// [sample, assessment(, frame)], growing along sample, NaN (0 for ok) where nothing was written.
  Handle grid_dataset(hid_t group, const char* name, int rank, hid_t type);

  const Study& study_;
  std::string file_;
  std::size_t frames_, chunk_ = 1;
  std::vector<std::string> feature_;       // per assessment: variant name
  std::vector<std::uint64_t> crossings_;   // per assessment: n
  std::vector<std::string> arrays_;        // di, then the score kinds
  std::vector<Handle> arrays_dset_;
  Handle sample_, position_, ok_;
  Conditions conditions_;
  std::vector<std::vector<double>> buffer_;  // per array: buffered samples x A x F
  std::vector<std::uint8_t> ok_buffer_;
  std::vector<std::uint64_t> sample_buffer_;
  std::vector<double> position_values_;
  bool have_position_ = false;
  std::size_t buffered_ = 0;
  std::uint64_t in_file_ = 0;
};

}  // namespace driveby::montecarlo::detail
