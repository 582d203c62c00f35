#pragma once
// Internal to samples.h5 (samples_hdf5.cpp, samples_hdf5_grid.cpp): how a
// column of results_schema.hpp is stored, its kinds as HDF5 types, the
// buffered column and its growing dataset, and the /features names.
#include "montecarlo/hdf5_file.hpp"
#include "montecarlo/results_schema.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace driveby::montecarlo::detail {

using hdf5::Handle;

enum class Kind { count, opt_count, index, flag, real, text };
Kind kind_of(const cell::Count&);
Kind kind_of(const cell::OptCount&);
Kind kind_of(const cell::Index&);
Kind kind_of(const cell::Flag&);
Kind kind_of(const cell::Real&);
Kind kind_of(const cell::Text&);

/// The file type of a column (little-endian, what h5py and MATLAB read as is).
hid_t file_type(Kind k);
hid_t memory_type(Kind k);

/// What a file read as samples.h5 must be (hdf5::read_*_attribute).
constexpr std::string_view kSamplesFile = "a driveby samples.h5";
constexpr const char* kSamplesGroup = "samples";
constexpr const char* kFeaturesGroup = "features";

/// Coefficients per frame of a variant's /features dataset.
std::size_t coefficients_of(const FeatureVariant& v);

/// /features/<base> of variant v: the first variant's keeps the bare name
/// (the layout of a single-variant study), every further one <base>_<name>.
std::string features_dataset(const Study& study, std::size_t v, const std::string& base);

/// Test crossings stored per sample: every one the sample simulates.
std::uint64_t test_crossings(const Study& study);

/// One buffered column: its dataset and the values not yet in the file.
struct Column {
  std::string name;
  Kind kind = Kind::real;
  Handle dset;
  std::variant<std::vector<std::uint64_t>, std::vector<std::int64_t>, std::vector<std::uint8_t>,
               std::vector<double>, std::vector<std::string>>
      values;
};

/// The empty value vector of a column of kind k.
void reset_values(Column& c);

/// A growing 1-D dataset for column c (chunked, deflated; an optional id's
/// empty cell as _FillValue, a real one's as NaN), with its `units`.
Handle create_series(hid_t group, const Column& c, hsize_t chunk, std::string_view units, const std::string& file);

/// Writes the first `rows` buffered values of c at row `at` and drops them from the buffer.
void append_column(Column& c, hsize_t at, std::size_t rows, const std::string& file);

}  // namespace driveby::montecarlo::detail
