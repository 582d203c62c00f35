#include "montecarlo/samples_hdf5.hpp"

#include "montecarlo/hdf5_file.hpp"
#include "montecarlo/samples_hdf5_columns.hpp"
#include "montecarlo/samples_hdf5_grid.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

namespace driveby::montecarlo {

using namespace hdf5;
using namespace detail;

namespace {

/// A column of the file being read, and the block of values read from it.
struct ReadColumn {
  std::size_t index = 0;  // in DRIVEBY_SAMPLES_COLUMNS
  std::string name;
  Kind kind = Kind::real;
  Handle dset;
  std::vector<std::uint64_t> u;
  std::vector<std::int64_t> i;
  std::vector<std::uint8_t> b;
  std::vector<double> d;
  std::vector<std::string> t;
};

void read_block(ReadColumn& c, hsize_t at, hsize_t n, const std::string& file, const std::string& name) {
  Handle fs(ok(H5Dget_space(c.dset.get()), file, name), H5Sclose);
  ok(H5Sselect_hyperslab(fs.get(), H5S_SELECT_SET, &at, nullptr, &n, nullptr), file, name, 0);
  Handle ms(H5Screate_simple(1, &n, nullptr), H5Sclose);
  const std::string what = "read /samples/" + name + " rows " + std::to_string(at + 1) + " to " + std::to_string(at + n);
  switch (c.kind) {
    case Kind::count:
    case Kind::opt_count:
      c.u.resize(n);
      ok(H5Dread(c.dset.get(), H5T_NATIVE_UINT64, ms.get(), fs.get(), H5P_DEFAULT, c.u.data()), file, what, 0);
      break;
    case Kind::index:
      c.i.resize(n);
      ok(H5Dread(c.dset.get(), H5T_NATIVE_INT64, ms.get(), fs.get(), H5P_DEFAULT, c.i.data()), file, what, 0);
      break;
    case Kind::flag:
      c.b.resize(n);
      ok(H5Dread(c.dset.get(), H5T_NATIVE_UINT8, ms.get(), fs.get(), H5P_DEFAULT, c.b.data()), file, what, 0);
      break;
    case Kind::real:
      c.d.resize(n);
      ok(H5Dread(c.dset.get(), H5T_NATIVE_DOUBLE, ms.get(), fs.get(), H5P_DEFAULT, c.d.data()), file, what, 0);
      break;
    case Kind::text: {
      const Handle t = vlen_string();
      std::vector<char*> p(n, nullptr);
      ok(H5Dread(c.dset.get(), t.get(), ms.get(), fs.get(), H5P_DEFAULT, p.data()), file, what, 0);
      c.t.assign(n, std::string());
      for (hsize_t k = 0; k < n; ++k)
        if (p[k]) c.t[k] = p[k];
      H5Dvlen_reclaim(t.get(), ms.get(), H5P_DEFAULT, p.data());
      break;
    }
  }
}

/// Whether a dataset's stored type can hold a column of kind k.
bool type_fits(hid_t dset, Kind k) {
  Handle t(H5Dget_type(dset), H5Tclose);
  if (t.get() < 0) return false;
  const H5T_class_t c = H5Tget_class(t.get());
  if (k == Kind::text) return c == H5T_STRING && H5Tis_variable_str(t.get()) > 0;
  if (k == Kind::real) return c == H5T_FLOAT || c == H5T_INTEGER;
  return c == H5T_INTEGER;
}

}  // namespace

SamplesReadSummary read_samples_hdf5(const std::filesystem::path& path, const SamplesLayout& layout,
                                     const std::function<void(const SampleView&)>& on_sample,
                                     const SamplesReadOptions& options) {
  quiet();
  const std::string file = path.string();
  Handle h5 = open_file(path, H5F_ACC_RDONLY);
  SamplesReadSummary sum;
  {
    std::error_code ec;
    sum.file_bytes = std::filesystem::file_size(path, ec);
  }
  if (H5Lexists(h5.get(), kSamplesGroup, H5P_DEFAULT) <= 0)
    throw ResultsError(file + ": no group /samples: not a driveby samples.h5");
  const std::uint64_t rows = read_u64_attribute(h5.get(), "rows_committed", file, kSamplesFile);
  Handle g(ok(H5Gopen2(h5.get(), kSamplesGroup, H5P_DEFAULT), file, "open /samples"), H5Gclose);
  std::vector<ReadColumn> columns;
  std::size_t index = 0;
  SampleRow probe;
  for_each_cell(probe, [&](const char* name, const auto& cell) {
    const std::size_t k = index++;
    const bool scored = std::find(layout.scores.begin(), layout.scores.end(), name) != layout.scores.end();
    if (H5Lexists(g.get(), name, H5P_DEFAULT) <= 0) {
      if (scored)
        throw ResultsError(file + ": malformed: no dataset /samples/" + name + " although study.json lists that score");
      if (may_be_absent(name)) return;
      throw ResultsError(file + ": malformed: no dataset /samples/" + std::string(name) +
                         "; not a driveby study's output?");
    }
    ReadColumn c;
    c.index = k;
    c.name = name;
    c.kind = kind_of(cell);
    c.dset = Handle(ok(H5Dopen2(g.get(), name, H5P_DEFAULT), file, std::string("open /samples/") + name), H5Dclose);
    if (!type_fits(c.dset.get(), c.kind))
      throw ResultsError(file + ": /samples/" + name + " has the wrong type for that column");
    Handle space(ok(H5Dget_space(c.dset.get()), file, name), H5Sclose);
    hsize_t n = 0;
    if (H5Sget_simple_extent_ndims(space.get()) != 1) throw ResultsError(file + ": /samples/" + name + " is not 1-D");
    H5Sget_simple_extent_dims(space.get(), &n, nullptr);
    if (n < rows)
      throw ResultsError(file + ": /samples/" + name + " has " + std::to_string(n) + " rows, rows_committed says " +
                         std::to_string(rows) + " (damaged file?)");
    sum.rows_past_commit = std::max<std::uint64_t>(sum.rows_past_commit, n - rows);
    columns.push_back(std::move(c));
  });
  SampleBlocks blocks(layout, file, on_sample, options, /*rows=*/true);
  constexpr hsize_t kBlock = 16384;
  for (hsize_t at = 0; at < rows; at += kBlock) {
    const hsize_t n = std::min<hsize_t>(kBlock, rows - at);
    for (auto& c : columns) read_block(c, at, n, file, c.name);
    for (hsize_t r = 0; r < n; ++r) {
      SampleRow row;
      std::size_t k = 0, next = 0;
      for_each_cell(row, [&](const char*, auto& cell) {
        const std::size_t here = k++;
        if (next >= columns.size() || columns[next].index != here) return;
        const ReadColumn& c = columns[next++];
        using T = std::decay_t<decltype(cell)>;
        if constexpr (std::is_same_v<T, cell::OptCount>) {
          if (c.u[r] == kHdf5EmptyId) cell.reset();
          else cell = c.u[r];
        } else if constexpr (std::is_same_v<T, cell::Count>) {
          cell = c.u[r];
        } else if constexpr (std::is_same_v<T, cell::Index>) {
          cell = c.i[r];
        } else if constexpr (std::is_same_v<T, cell::Flag>) {
          cell = c.b[r] != 0;
        } else if constexpr (std::is_same_v<T, cell::Real>) {
          cell = c.d[r];
        } else {
          cell = c.t[r];
        }
      });
      blocks.take(std::move(row), static_cast<std::size_t>(at + r + 1), at + r + 1);
    }
  }
  sum.samples = blocks.samples();
  sum.valid_bytes = blocks.valid_end();
  sum.incomplete_last_sample = blocks.incomplete();
  return sum;
}

/// Reads the rows of dataset `d` (any type and trailing shape) in the chunk
/// holding row `rows` - 1, the last committed: appending reads that chunk
/// back, so its checksum and compression are checked here, before a resume
/// changes anything.
void check_last_chunk(hid_t d, hsize_t rows, const std::string& file, const std::string& name) {
  if (rows == 0) return;
  Handle plist(ok(H5Dget_create_plist(d), file, name), H5Pclose);
  Handle space(ok(H5Dget_space(d), file, name), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 1 || rank > 3) throw ResultsError(file + ": " + name + " is not a table (damaged file?)");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank)), chunk(dims.size(), 1), start(dims.size(), 0);
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  if (H5Pget_layout(plist.get()) != H5D_CHUNKED || H5Pget_chunk(plist.get(), rank, chunk.data()) < 0 || chunk[0] == 0)
    throw ResultsError(file + ": " + name + " is not chunked as driveby writes it (damaged file?)");
  std::vector<hsize_t> count = dims;
  start[0] = (rows - 1) / chunk[0] * chunk[0];
  count[0] = rows - start[0];
  ok(H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr), file, name, 0);
  Handle mem(ok(H5Screate_simple(rank, count.data(), nullptr), file, name), H5Sclose);
  Handle type(ok(H5Dget_type(d), file, name), H5Tclose);
  std::size_t bytes = H5Tget_size(type.get());
  for (hsize_t c : count) bytes *= static_cast<std::size_t>(c);
  std::vector<unsigned char> buf(bytes);
  if (H5Dread(d, type.get(), mem.get(), space.get(), H5P_DEFAULT, buf.data()) < 0)
    throw ResultsError(file + ": " + name + ": rows " + std::to_string(start[0]) + " to " + std::to_string(rows - 1) +
                       ", the chunk a resume appends to, cannot be read (" + hdf5_error() +
                       "): the file is damaged; run the study anew in another directory");
}

std::uint64_t check_hdf5_for_resume(const std::filesystem::path& path, const Study& study,
                                    const SamplesOutput& output) {
  quiet();
  const std::string file = path.string();
  Handle h5 = open_file(path, H5F_ACC_RDONLY);
  const std::vector<std::string> columns = read_strings_attribute(h5.get(), "columns", file, kSamplesFile);
  if (columns != samples_columns(study))
    throw ResultsError(file + ": its columns (root attribute 'columns') are not those of this study's samples.h5");
  const std::string hash = read_string_attribute(h5.get(), "study_hash", file, kSamplesFile);
  if (!output.study_hash.empty() && hash != output.study_hash)
    throw ResultsError(file + ": study_hash " + hash + " is not this study's (" + output.study_hash + ")");
  const std::uint64_t rows = read_u64_attribute(h5.get(), "rows_committed", file, kSamplesFile);
  // What a kill left past rows_committed counts too: the rows a resume drops.
  std::uint64_t extent = rows;
  if (H5Lexists(h5.get(), kSamplesGroup, H5P_DEFAULT) > 0) {
    Handle g(ok(H5Gopen2(h5.get(), kSamplesGroup, H5P_DEFAULT), file, "open /samples"), H5Gclose);
    for (const std::string& name : columns) {
      if (H5Lexists(g.get(), name.c_str(), H5P_DEFAULT) <= 0) continue;
      Handle d(ok(H5Dopen2(g.get(), name.c_str(), H5P_DEFAULT), file, name), H5Dclose);
      Handle space(ok(H5Dget_space(d.get()), file, name), H5Sclose);
      hsize_t n = 0;
      if (H5Sget_simple_extent_ndims(space.get()) == 1) H5Sget_simple_extent_dims(space.get(), &n, nullptr);
      extent = std::max<std::uint64_t>(extent, n);
    }
  }
  if (rows > 0 && H5Lexists(h5.get(), "di", H5P_DEFAULT) > 0) {
    // The arrays of the root group grow with the samples: the chunk a resume appends to must read back.
    const std::uint64_t samples = read_u64_attribute(h5.get(), "samples_committed", file, kSamplesFile);
    std::vector<std::string> names{"sample", "ok", "di"};
    for (ScoreKind k : study.scores.kinds) names.emplace_back(to_string(k));
    for (const auto& [name, kind] : Conditions::specs()) names.emplace_back(name);
    for (const std::string& name : names) {
      if (H5Lexists(h5.get(), name.c_str(), H5P_DEFAULT) <= 0)
        throw ResultsError(file + ": no dataset /" + name + " beside /di (damaged file?)");
      Handle d(ok(H5Dopen2(h5.get(), name.c_str(), H5P_DEFAULT), file, name), H5Dclose);
      Handle space(ok(H5Dget_space(d.get()), file, name), H5Sclose);
      hsize_t dims[3] = {0, 0, 0};
      if (H5Sget_simple_extent_ndims(space.get()) < 1 || H5Sget_simple_extent_ndims(space.get()) > 3)
        throw ResultsError(file + ": /" + name + " is not an array of samples (damaged file?)");
      H5Sget_simple_extent_dims(space.get(), dims, nullptr);
      if (dims[0] < samples)
        throw ResultsError(file + ": /" + name + " has " + std::to_string(dims[0]) + " samples, samples_committed says " +
                           std::to_string(samples) + " (damaged file?)");
      check_last_chunk(d.get(), samples, file, "/" + name);
    }
  }
  const bool has = H5Lexists(h5.get(), kFeaturesGroup, H5P_DEFAULT) > 0;
  if (rows > 0 && has != output.features)
    throw ResultsError(file + (has ? ": holds /features, but this run does not ask for them (output.features = "
                                     "false); resume with output.features = true"
                                   : ": has no /features (the study was started without output.features = true); "
                                     "resume with output.features = false"));
  if (rows > 0 && has) {
    const std::uint64_t samples = read_u64_attribute(h5.get(), "samples_committed", file, kSamplesFile);
    Handle fg(ok(H5Gopen2(h5.get(), kFeaturesGroup, H5P_DEFAULT), file, "open /features"), H5Gclose);
    std::vector<std::string> names{"crossing", "sample"};
    for (std::size_t v = 0; v < feature_variants(study).size(); ++v)
      for (const char* base : {"mfcc", "window"}) names.push_back(features_dataset(study, v, base));
    for (const std::string& name : names) {
      if (H5Lexists(fg.get(), name.c_str(), H5P_DEFAULT) <= 0)
        throw ResultsError(file + ": no dataset /features/" + name + " (damaged file?)");
      Handle d(ok(H5Dopen2(fg.get(), name.c_str(), H5P_DEFAULT), file, name), H5Dclose);
      Handle space(ok(H5Dget_space(d.get()), file, name), H5Sclose);
      hsize_t dims[3] = {0, 0, 0};
      H5Sget_simple_extent_dims(space.get(), dims, nullptr);
      if (dims[0] < samples * test_crossings(study))
        throw ResultsError(file + ": /features/" + name + " has " + std::to_string(dims[0]) +
                           " rows, samples_committed needs " + std::to_string(samples * test_crossings(study)) +
                           " (damaged file?)");
      check_last_chunk(d.get(), samples * test_crossings(study), file, std::string("/features/") + name);
    }
  }
  return extent;
}

std::string hdf5_study_hash(const std::filesystem::path& path) {
  quiet();
  const Handle h5 = open_file(path, H5F_ACC_RDONLY);
  return read_string_attribute(h5.get(), "study_hash", path.string(), kSamplesFile);
}

}  // namespace driveby::montecarlo
