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
    if (r.crossing_mfcc.size() != per_sample_ * V || r.crossing_windows.size() != r.crossing_mfcc.size())
      throw ResultsError(file_ + ": sample " + std::to_string(r.index) + " has " + std::to_string(r.crossing_mfcc.size()) +
                         " feature matrices, the study has " + std::to_string(per_sample_) + " test crossings x " +
                         std::to_string(V) + " feature variants");
    for (std::size_t v = 0; v < V; ++v) {
      const std::size_t K = coefficients_[v];
      for (std::size_t k = 0; k < per_sample_; ++k) {
        const Eigen::MatrixXd& m = r.crossing_mfcc[v * per_sample_ + k];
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
        window_buffer_[v].push_back(have ? r.crossing_windows[v * per_sample_ + k] : 0);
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

}  // namespace

std::unique_ptr<SamplesWriter> open_hdf5_writer(const std::filesystem::path& path, const Study& study,
                                                const SamplesOutput& output, const ResumeScan& scan) {
  return std::make_unique<Hdf5SamplesWriter>(path, study, output, scan);
}

}  // namespace driveby::montecarlo
