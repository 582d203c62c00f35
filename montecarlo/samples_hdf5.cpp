#include "montecarlo/samples_hdf5.hpp"

#include "montecarlo/hdf5_file.hpp"
#include "montecarlo/samples_hdf5_columns.hpp"
#include "montecarlo/samples_hdf5_grid.hpp"

#include <hdf5.h>
#include <hdf5_hl.h>  // H5DS: dimension scales

#include <algorithm>
#include <deque>
#include <limits>
#include <string>
#include <vector>

namespace driveby::montecarlo {

using namespace hdf5;
using namespace detail;

namespace {

// ---------------------------------------------------------------- writer

class Hdf5SamplesWriter final : public SamplesWriter {
 public:
  Hdf5SamplesWriter(const std::filesystem::path& path, const Study& study, const SamplesOutput& output,
                    const ResumeScan& scan)
      : file_(path.string()), study_(study), chunk_(std::max<std::size_t>(1, output.chunk_rows)),
        features_(output.features), per_sample_(test_crossings(study)), frames_(study.features.frames),
        grid_(study, path.string(), chunk_) {
    for (const FeatureVariant& v : feature_variants(study)) coefficients_.push_back(coefficients_of(v));
    const std::size_t V = coefficients_.size();
    mfcc_.resize(V);
    window_.resize(V);
    mfcc_buffer_.resize(V);
    window_buffer_.resize(V);
    quiet();
    const std::vector<std::string> names = samples_columns(study);
    const bool resume = scan.samples_done > 0;
    if (resume) {
      h5_ = open_file(path, H5F_ACC_RDWR);
    } else {
      h5_ = Handle(ok(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), file_, "create the file"),
                   H5Fclose);
      const hid_t root = h5_.get();
      write_string_attribute(root, "study_hash", output.study_hash, file_);
      write_string_attribute(root, "driveby_version", output.version, file_);
      write_strings_attribute(root, "columns", names, file_);
      // Datasets listed in creation order (the CSV's column order), not by name.
      Handle gcpl(ok(H5Pcreate(H5P_GROUP_CREATE), file_, "group properties"), H5Pclose);
      ok(H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED), file_,
         "creation order", 0);
      Handle g(ok(H5Gcreate2(root, kSamplesGroup, H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), file_, "create /samples"),
               H5Gclose);
      if (features_) {
        Handle fg(ok(H5Gcreate2(root, kFeaturesGroup, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), file_,
                     "create /features"),
                  H5Gclose);
      }
    }
    Handle g(ok(H5Gopen2(h5_.get(), kSamplesGroup, H5P_DEFAULT), file_, "open /samples"), H5Gclose);
    SampleRow probe;
    for_each_cell(probe, [&](const char* name, const auto& cell) {
      if (std::find(names.begin(), names.end(), name) == names.end()) return;
      Column c;
      c.name = name;
      c.kind = kind_of(cell);
      reset_values(c);
      c.dset = resume ? open_dataset(g.get(), name) : create_series(g.get(), c, chunk_, samples_unit(c.name), file_);
      columns_.push_back(std::move(c));
    });
    // The columns' common dimension lives in the root group, so /samples
    // keeps one dataset per samples.csv column.
    if (!resume) {
      row_ = create_row_scale(h5_.get());
      for (const Column& c : columns_) attach(c.dset.get(), row_.get(), 0, c.name);
      grid_.create(h5_.get());
    } else {
      if (H5Lexists(h5_.get(), "row", H5P_DEFAULT) > 0) row_ = open_dataset(h5_.get(), "row");
      grid_.open(h5_.get());
    }
    if (features_) {
      Handle fg(ok(H5Gopen2(h5_.get(), kFeaturesGroup, H5P_DEFAULT), file_, "open /features"), H5Gclose);
      if (resume) {
        for (std::size_t v = 0; v < V; ++v) {
          mfcc_[v] = open_dataset(fg.get(), features_dataset(study_, v, "mfcc").c_str());
          window_[v] = open_dataset(fg.get(), features_dataset(study_, v, "window").c_str());
        }
        crossing_ = open_dataset(fg.get(), "crossing");
        sample_ = open_dataset(fg.get(), "sample");
        crossing_conditions_.open(fg.get(), file_);
      } else {
        create_features(fg.get());
      }
    }
    if (resume) {
      // Cut back to the scanned samples: rows of a sample a kill cut short go.
      rows_ = scan.rows;
      features_rows_ = scan.samples_done * per_sample_;
      for (auto& c : columns_) {
        const hsize_t n = rows_;
        ok(H5Dset_extent(c.dset.get(), &n), file_, "truncate " + c.name, 0);
      }
      if (row_.get() >= 0) {
        const hsize_t n = rows_;
        ok(H5Dset_extent(row_.get(), &n), file_, "truncate row", 0);
      }
      if (features_) {
        const hsize_t n1 = features_rows_;
        for (std::size_t v = 0; v < V; ++v) {
          const hsize_t n3[3] = {features_rows_, frames_, coefficients_[v]};
          ok(H5Dset_extent(mfcc_[v].get(), n3), file_, "truncate mfcc", 0);
          ok(H5Dset_extent(window_[v].get(), &n1), file_, "truncate window", 0);
        }
        ok(H5Dset_extent(crossing_.get(), &n1), file_, "truncate crossing", 0);
        ok(H5Dset_extent(sample_.get(), &n1), file_, "truncate sample", 0);
        if (crossing_conditions_.enabled()) crossing_conditions_.truncate(n1, file_);
      }
      if (grid_.enabled()) grid_.truncate(scan.samples_done);
    }
    samples_ = scan.samples_done;
    commit(rows_, samples_);
  }

  ~Hdf5SamplesWriter() override = default;  // a writer not closed leaves the last commit (the handles close)

  void append(std::span<const SampleResult> samples) override {
    quiet();
    for (const SampleResult& r : samples) {
      for_each_sample_row(study_, r, [&](const SampleRow& row) { push(row); });
      if (features_) push_features(r);
      grid_.push(r);
      pending_.push_back(rows_ + buffered_rows_);
    }
    // Whole chunks only: each chunk is written once, never rewritten.
    const std::size_t rows = buffered_rows_ / chunk_ * chunk_;
    const std::size_t crossings = features_ ? buffered_features_ / feature_chunk() * feature_chunk() : 0;
    const std::size_t grid = grid_.buffered() / grid_.chunk() * grid_.chunk();
    if (rows > 0 || crossings > 0 || grid > 0) write(rows, crossings, grid);
  }

  void close() override {
    quiet();
    if (h5_.get() < 0) return;
    write(buffered_rows_, buffered_features_, grid_.buffered());
    grid_.close();
    crossing_conditions_ = Conditions();
    columns_.clear();
    mfcc_.clear();
    window_.clear();
    crossing_.reset();
    sample_.reset();
    if (H5Fclose(h5_.release()) < 0) fail(file_, "close");
  }

 private:
  Handle open_dataset(hid_t group, const char* name) { return montecarlo::open_dataset(group, name, file_); }

  /// Crossings per /features chunk: about 1 MiB (HDF5's chunk cache) of the widest variant.
  std::size_t feature_chunk() const {
    const std::size_t K = *std::max_element(coefficients_.begin(), coefficients_.end());
    return std::max<std::size_t>(1, (std::size_t{1} << 17) / std::max<std::size_t>(1, frames_ * K));
  }

  void create_features(hid_t group) {
    const hsize_t zero = 0, unlimited = H5S_UNLIMITED, chunk = feature_chunk() * 16;
    Handle s1(H5Screate_simple(1, &zero, &unlimited), H5Sclose);
    Handle p1 = chunked_plist(1, &chunk, file_);
    for (std::size_t v = 0; v < coefficients_.size(); ++v) {
      const hsize_t zero3[3] = {0, frames_, coefficients_[v]};
      const hsize_t max3[3] = {H5S_UNLIMITED, frames_, coefficients_[v]};
      const hsize_t chunk3[3] = {feature_chunk(), frames_, coefficients_[v]};
      Handle s3(H5Screate_simple(3, zero3, max3), H5Sclose);
      Handle p3 = chunked_plist(3, chunk3, file_);
      const std::string name = features_dataset(study_, v, "mfcc"), wname = features_dataset(study_, v, "window");
      mfcc_[v] = Handle(ok(H5Dcreate2(group, name.c_str(), H5T_IEEE_F64LE, s3.get(), H5P_DEFAULT, p3.get(),
                                      H5P_DEFAULT),
                           file_, "create " + name),
                        H5Dclose);
      write_string_attribute(mfcc_[v].get(), "feature", feature_variants(study_)[v].name, file_);
      window_[v] = Handle(ok(H5Dcreate2(group, wname.c_str(), H5T_STD_U64LE, s1.get(), H5P_DEFAULT, p1.get(),
                                        H5P_DEFAULT),
                             file_, "create " + wname),
                          H5Dclose);
      write_string_attribute(window_[v].get(), "feature", feature_variants(study_)[v].name, file_);
      write_string_attribute(window_[v].get(), "units", "samples per frame", file_);
    }
    crossing_ = Handle(ok(H5Dcreate2(group, "crossing", H5T_STD_U64LE, s1.get(), H5P_DEFAULT, p1.get(), H5P_DEFAULT),
                          file_, "create crossing"),
                       H5Dclose);
    sample_ = Handle(ok(H5Dcreate2(group, "sample", H5T_STD_U64LE, s1.get(), H5P_DEFAULT, p1.get(), H5P_DEFAULT),
                        file_, "create sample"),
                     H5Dclose);
    // netCDF-4 dimensions (HDF5 dimension scales): mfcc[crossing, frame,
    // coefficient] (a coefficient dimension per variant, named like its
    // mfcc dataset: K may differ), window and sample [crossing], so xarray /
    // netCDF readers name them; `crossing` (the crossing ids) is their coordinate.
    ok(H5DSset_scale(crossing_.get(), "crossing"), file_, "dimension scale crossing", 0);
    crossing_conditions_.create(group, crossing_.get(), chunk, file_);
    const std::string coordinates = "sample " + Conditions::names();
    const Handle frame = index_scale(group, "frame", frames_, file_);
    attach(sample_.get(), crossing_.get(), 0, "sample");
    for (std::size_t v = 0; v < coefficients_.size(); ++v) {
      const std::string name = features_dataset(study_, v, "mfcc");
      const Handle coefficient =
          index_scale(group, features_dataset(study_, v, "coefficient").c_str(), coefficients_[v], file_);
      attach(mfcc_[v].get(), crossing_.get(), 0, name);
      attach(mfcc_[v].get(), frame.get(), 1, name);
      attach(mfcc_[v].get(), coefficient.get(), 2, name);
      attach(window_[v].get(), crossing_.get(), 0, features_dataset(study_, v, "window"));
      write_string_attribute(mfcc_[v].get(), "coordinates", coordinates, file_);
      write_string_attribute(window_[v].get(), "coordinates", coordinates, file_);
    }
  }

  void attach(hid_t dset, hid_t scale, unsigned dim, const std::string& name) {
    attach_scale(dset, scale, dim, name, file_);
  }

  /// /row, growing with the columns: their common dimension.
  Handle create_row_scale(hid_t group) { return growing_scale(group, "row", chunk_, file_); }

  void push(const SampleRow& row) {
    std::size_t k = 0;
    for_each_cell(row, [&](const char* name, const auto& cell) {
      if (k >= columns_.size() || columns_[k].name != name) return;
      Column& c = columns_[k++];
      using T = std::decay_t<decltype(cell)>;
      if constexpr (std::is_same_v<T, cell::OptCount>)
        std::get<std::vector<std::uint64_t>>(c.values).push_back(cell ? *cell : kHdf5EmptyId);
      else if constexpr (std::is_same_v<T, cell::Flag>)
        std::get<std::vector<std::uint8_t>>(c.values).push_back(cell ? 1 : 0);
      else
        std::get<std::vector<T>>(c.values).push_back(cell);
    });
    ++buffered_rows_;
  }

  void push_features(const SampleResult& r) {
    const std::size_t V = coefficients_.size();
    if (r.features.size() != per_sample_ * V || r.windows.size() != r.features.size())
      throw ResultsError(file_ + ": sample " + std::to_string(r.index) + " has " + std::to_string(r.features.size()) +
                         " feature matrices, the study has " + std::to_string(per_sample_) + " test crossings x " +
                         std::to_string(V) + " feature variants");
    for (std::size_t v = 0; v < V; ++v) {
      const std::size_t K = coefficients_[v];
      for (std::size_t k = 0; k < per_sample_; ++k) {
        const Eigen::MatrixXd& m = r.features[v * per_sample_ + k];
        const bool have =
            m.rows() == static_cast<Eigen::Index>(frames_) && m.cols() == static_cast<Eigen::Index>(K);
        if (m.size() != 0 && !have)
          throw ResultsError(file_ + ": sample " + std::to_string(r.index) + ": a feature matrix is " +
                             std::to_string(m.rows()) + " x " + std::to_string(m.cols()) + ", the study's is " +
                             std::to_string(frames_) + " x " + std::to_string(K));
        for (std::size_t f = 0; f < frames_; ++f)
          for (std::size_t j = 0; j < K; ++j)
            mfcc_buffer_[v].push_back(have ? m(static_cast<Eigen::Index>(f), static_cast<Eigen::Index>(j))
                                           : std::numeric_limits<double>::quiet_NaN());
        window_buffer_[v].push_back(have ? r.windows[v * per_sample_ + k] : 0);
      }
    }
    for (std::size_t k = 0; k < per_sample_; ++k) {
      crossing_buffer_.push_back(k);
      sample_buffer_.push_back(r.index);
      crossing_conditions_.push(study_, r.draw.scenario,
                                draw_crossing(study_, r.draw.scenario, r.draw.sample, Role::test,
                                              static_cast<std::uint32_t>(k)));
    }
    buffered_features_ += per_sample_;
  }

  /// Writes the first `rows` buffered rows and `crossings` buffered feature
  /// rows, then records the complete samples now in the file.
  void write(std::size_t rows, std::size_t crossings, std::size_t grid_samples) {
    for (Column& c : columns_) append_column(c, rows_, rows, file_);
    if (row_.get() >= 0 && rows > 0) {
      std::vector<std::uint64_t> index(rows);
      for (std::size_t i = 0; i < rows; ++i) index[i] = rows_ + i;
      append_rows(row_.get(), H5T_NATIVE_UINT64, index.data(), 1, rows_, rows, nullptr, file_, "row");
    }
    rows_ += rows;
    buffered_rows_ -= rows;
    if (features_ && crossings > 0) {
      for (std::size_t v = 0; v < coefficients_.size(); ++v) {
        const hsize_t inner[2] = {frames_, coefficients_[v]};
        append_rows(mfcc_[v].get(), H5T_NATIVE_DOUBLE, mfcc_buffer_[v].data(), 3, features_rows_, crossings, inner,
                    file_, "mfcc");
        append_rows(window_[v].get(), H5T_NATIVE_UINT64, window_buffer_[v].data(), 1, features_rows_, crossings,
                    nullptr, file_, "window");
        mfcc_buffer_[v].erase(mfcc_buffer_[v].begin(),
                              mfcc_buffer_[v].begin() +
                                  static_cast<std::ptrdiff_t>(crossings * frames_ * coefficients_[v]));
        window_buffer_[v].erase(window_buffer_[v].begin(),
                                window_buffer_[v].begin() + static_cast<std::ptrdiff_t>(crossings));
      }
      append_rows(crossing_.get(), H5T_NATIVE_UINT64, crossing_buffer_.data(), 1, features_rows_, crossings, nullptr,
                  file_, "crossing");
      append_rows(sample_.get(), H5T_NATIVE_UINT64, sample_buffer_.data(), 1, features_rows_, crossings, nullptr,
                  file_, "sample");
      crossing_conditions_.write(features_rows_, crossings, file_);
      crossing_buffer_.erase(crossing_buffer_.begin(), crossing_buffer_.begin() + static_cast<std::ptrdiff_t>(crossings));
      sample_buffer_.erase(sample_buffer_.begin(), sample_buffer_.begin() + static_cast<std::ptrdiff_t>(crossings));
      features_rows_ += crossings;
      buffered_features_ -= crossings;
    }
    grid_.write(grid_samples);
    // The samples whose rows (and features, and grid rows) are all in the file now.
    std::uint64_t done_rows = committed_rows_;
    while (!pending_.empty() && pending_.front() <= rows_ &&
           (!features_ || (samples_ + 1) * per_sample_ <= features_rows_) &&
           (!grid_.enabled() || samples_ + 1 <= grid_.in_file())) {
      done_rows = pending_.front();
      pending_.pop_front();
      ++samples_;
    }
    commit(done_rows, samples_);
  }

  void commit(std::uint64_t rows, std::uint64_t samples) {
    committed_rows_ = rows;
    set_u64_attribute(h5_.get(), "rows_committed", rows, file_);
    set_u64_attribute(h5_.get(), "samples_committed", samples, file_);
    ok(H5Fflush(h5_.get(), H5F_SCOPE_GLOBAL), file_, "flush", 0);
  }

  std::string file_;
  const Study& study_;
  std::size_t chunk_;
  bool features_;
  std::uint64_t per_sample_;
  std::size_t frames_;
  std::vector<std::size_t> coefficients_;  // per variant
  Handle h5_;
  std::vector<Column> columns_;
  std::vector<Handle> mfcc_, window_;  // per variant
  Handle crossing_, sample_;
  /// /row: the dimension scale of every /samples column (row index;
  /// absent in files written before it, which then go on without).
  Handle row_;
  /// The root group's arrays, and the test crossings' conditions over
  /// /features/crossing (both absent in files written before them: a resume goes on without).
  SampleGrid grid_;
  Conditions crossing_conditions_;
  std::vector<std::vector<double>> mfcc_buffer_;
  std::vector<std::vector<std::uint64_t>> window_buffer_;
  std::vector<std::uint64_t> crossing_buffer_, sample_buffer_;
  std::uint64_t rows_ = 0, features_rows_ = 0;  // in the file
  std::size_t buffered_rows_ = 0, buffered_features_ = 0;
  std::uint64_t samples_ = 0, committed_rows_ = 0;  // complete samples in the file, and their rows
  std::deque<std::uint64_t> pending_;  // row end of each sample not yet complete in the file
};

// ---------------------------------------------------------------- reader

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

std::unique_ptr<SamplesWriter> open_hdf5_writer(const std::filesystem::path& path, const Study& study,
                                                const SamplesOutput& output, const ResumeScan& scan) {
  return std::make_unique<Hdf5SamplesWriter>(path, study, output, scan);
}

}  // namespace driveby::montecarlo
