#include "montecarlo/samples_hdf5.hpp"

#include <hdf5.h>
#include <hdf5_hl.h>  // H5DS: dimension scales

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace driveby::montecarlo {

namespace {

// ---------------------------------------------------------------- handles and errors

/// An HDF5 id closed by its own close function.
class Handle {
 public:
  Handle() = default;
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), close_(o.close_) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
      close_ = o.close_;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }
  hid_t get() const { return id_; }
  hid_t release() { return std::exchange(id_, H5I_INVALID_HID); }
  void reset() {
    if (id_ >= 0 && close_) close_(id_);
    id_ = H5I_INVALID_HID;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
  herr_t (*close_)(hid_t) = nullptr;
};

/// HDF5 prints its error stack to stderr by default; driveby reports one
/// message instead. The setting is per thread in a thread-safe HDF5, and the
/// engine's commits may run on any thread: every entry point calls this.
void quiet() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

herr_t innermost(unsigned, const H5E_error2_t* e, void* out) {
  auto& s = *static_cast<std::string*>(out);
  if (e->desc && *e->desc) s = e->desc;  // walked downward: the last is the innermost
  return 0;
}

/// The innermost description of the current error stack, cleared.
std::string hdf5_error() {
  std::string s;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, innermost, &s);
  H5Eclear2(H5E_DEFAULT);
  return s.empty() ? "unknown HDF5 error" : s;
}

[[noreturn]] void fail(const std::string& file, const std::string& what) {
  throw ResultsError(file + ": HDF5: " + what + ": " + hdf5_error());
}

hid_t ok(hid_t id, const std::string& file, const std::string& what) {
  if (id < 0) fail(file, what);
  return id;
}
void ok(herr_t e, const std::string& file, const std::string& what, int) {
  if (e < 0) fail(file, what);
}

// ---------------------------------------------------------------- types and attributes

enum class Kind { count, opt_count, index, flag, real, text };
Kind kind_of(const cell::Count&) { return Kind::count; }
Kind kind_of(const cell::OptCount&) { return Kind::opt_count; }
Kind kind_of(const cell::Index&) { return Kind::index; }
Kind kind_of(const cell::Flag&) { return Kind::flag; }
Kind kind_of(const cell::Real&) { return Kind::real; }
Kind kind_of(const cell::Text&) { return Kind::text; }

Handle vlen_string() {
  Handle t(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(t.get(), H5T_VARIABLE);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  return t;
}

/// The file type of a column (little-endian, what h5py and MATLAB read as is).
hid_t file_type(Kind k) {
  switch (k) {
    case Kind::count:
    case Kind::opt_count: return H5T_STD_U64LE;
    case Kind::index: return H5T_STD_I64LE;
    case Kind::flag: return H5T_STD_U8LE;
    case Kind::real: return H5T_IEEE_F64LE;
    case Kind::text: break;
  }
  return H5T_IEEE_F64LE;  // text has its own type
}
hid_t memory_type(Kind k) {
  switch (k) {
    case Kind::count:
    case Kind::opt_count: return H5T_NATIVE_UINT64;
    case Kind::index: return H5T_NATIVE_INT64;
    case Kind::flag: return H5T_NATIVE_UINT8;
    case Kind::real: return H5T_NATIVE_DOUBLE;
    case Kind::text: break;
  }
  return H5T_NATIVE_DOUBLE;
}

void write_attribute(hid_t obj, const char* name, hid_t file_t, hid_t mem_t, const void* data, hsize_t n,
                     const std::string& file) {
  if (H5Aexists(obj, name) > 0) ok(H5Adelete(obj, name), file, std::string("replace attribute ") + name, 0);
  Handle space(n == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), H5Sclose);
  Handle a(ok(H5Acreate2(obj, name, file_t, space.get(), H5P_DEFAULT, H5P_DEFAULT), file,
              std::string("create attribute ") + name),
           H5Aclose);
  ok(H5Awrite(a.get(), mem_t, data), file, std::string("write attribute ") + name, 0);
}
void write_string_attribute(hid_t obj, const char* name, const std::string& value, const std::string& file) {
  const Handle t = vlen_string();
  const char* p = value.c_str();
  write_attribute(obj, name, t.get(), t.get(), &p, 0, file);
}
void write_strings_attribute(hid_t obj, const char* name, const std::vector<std::string>& values,
                             const std::string& file) {
  const Handle t = vlen_string();
  std::vector<const char*> p;
  for (const auto& v : values) p.push_back(v.c_str());
  write_attribute(obj, name, t.get(), t.get(), p.data(), p.size(), file);
}
/// An attribute rewritten in place (same type and size): rows_committed and
/// samples_committed change after every chunk.
void set_u64_attribute(hid_t obj, const char* name, std::uint64_t v, const std::string& file) {
  if (H5Aexists(obj, name) > 0) {
    Handle a(ok(H5Aopen(obj, name, H5P_DEFAULT), file, std::string("open attribute ") + name), H5Aclose);
    ok(H5Awrite(a.get(), H5T_NATIVE_UINT64, &v), file, std::string("write attribute ") + name, 0);
    return;
  }
  write_attribute(obj, name, H5T_STD_U64LE, H5T_NATIVE_UINT64, &v, 0, file);
}

std::uint64_t read_u64_attribute(hid_t obj, const char* name, const std::string& file) {
  if (H5Aexists(obj, name) <= 0) throw ResultsError(file + ": no attribute '" + name + "': not a driveby samples.h5");
  Handle a(ok(H5Aopen(obj, name, H5P_DEFAULT), file, std::string("open attribute ") + name), H5Aclose);
  std::uint64_t v = 0;
  ok(H5Aread(a.get(), H5T_NATIVE_UINT64, &v), file, std::string("read attribute ") + name, 0);
  return v;
}

std::vector<std::string> read_strings_attribute(hid_t obj, const char* name, const std::string& file) {
  if (H5Aexists(obj, name) <= 0) throw ResultsError(file + ": no attribute '" + name + "': not a driveby samples.h5");
  Handle a(ok(H5Aopen(obj, name, H5P_DEFAULT), file, std::string("open attribute ") + name), H5Aclose);
  Handle space(ok(H5Aget_space(a.get()), file, name), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  Handle ft(ok(H5Aget_type(a.get()), file, name), H5Tclose);
  if (n < 0 || H5Tget_class(ft.get()) != H5T_STRING || H5Tis_variable_str(ft.get()) <= 0)
    throw ResultsError(file + ": attribute '" + name + "' is not a list of strings: not a driveby samples.h5");
  const Handle t = vlen_string();
  std::vector<char*> p(static_cast<std::size_t>(n), nullptr);
  ok(H5Aread(a.get(), t.get(), p.data()), file, std::string("read attribute ") + name, 0);
  std::vector<std::string> out;
  for (char* c : p) out.emplace_back(c ? c : "");
  H5Dvlen_reclaim(t.get(), space.get(), H5P_DEFAULT, p.data());
  return out;
}

std::string read_string_attribute(hid_t obj, const char* name, const std::string& file) {
  const auto v = read_strings_attribute(obj, name, file);
  if (v.size() != 1) throw ResultsError(file + ": attribute '" + name + "' is not one string");
  return v.front();
}

Handle open_file(const std::filesystem::path& path, unsigned flags) {
  const std::string file = path.string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw ResultsError(file + ": cannot be read (no such file)");
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    throw ResultsError(file + ": not an HDF5 file (damaged or cut short?)");
  }
  const hid_t f = H5Fopen(path.c_str(), flags, H5P_DEFAULT);
  if (f < 0)
    throw ResultsError(file + ": cannot be opened as HDF5 (" + hdf5_error() +
                       "): the file is damaged or cut short (a crash while it was written?)");
  return Handle(f, H5Fclose);
}

constexpr const char* kSamplesGroup = "samples";
constexpr const char* kFeaturesGroup = "features";

/// Coefficients per frame of a variant's /features dataset.
std::size_t coefficients_of(const FeatureVariant& v) { return signal::coefficient_count(v.options.mfcc); }

/// /features/<base> of variant v: the first variant's keeps the bare name
/// (the layout of a single-variant study), every further one <base>_<name>.
std::string features_dataset(const Study& study, std::size_t v, const std::string& base) {
  return v == 0 ? base : base + "_" + feature_variants(study)[v].name;
}

/// Test crossings stored per sample: every one the sample simulates.
std::uint64_t test_crossings(const Study& study) { return study.assessment.max_crossings(); }

// ---------------------------------------------------------------- writer

/// One buffered column: its dataset and the values not yet in the file.
struct Column {
  std::string name;
  Kind kind = Kind::real;
  Handle dset;
  std::variant<std::vector<std::uint64_t>, std::vector<std::int64_t>, std::vector<std::uint8_t>,
               std::vector<double>, std::vector<std::string>>
      values;
};

/// Chunked and deflated; numbers byte-shuffled first (doubles compress
/// better) and checksummed (Fletcher-32). HDF5 takes neither on
/// variable-length strings, whose chunks hold heap references (a damaged
/// one fails the heap lookup instead).
Handle chunked_plist(int rank, const hsize_t* chunk, const std::string& file, bool numeric = true) {
  Handle p(ok(H5Pcreate(H5P_DATASET_CREATE), file, "dataset properties"), H5Pclose);
  ok(H5Pset_chunk(p.get(), rank, chunk), file, "chunking", 0);
  if (numeric) {
    ok(H5Pset_fletcher32(p.get()), file, "fletcher32", 0);
    ok(H5Pset_shuffle(p.get()), file, "shuffle", 0);
  }
  ok(H5Pset_deflate(p.get(), 4), file, "deflate", 0);
  return p;
}

/// Appends n rows (rank 1), n x F (rank 2) or n x F x K (rank 3) at row `at` of `dset`.
void append_rows(hid_t dset, hid_t mem_t, const void* data, int rank, hsize_t at, hsize_t n, const hsize_t* inner,
                 const std::string& file, const std::string& name) {
  if (n == 0) return;
  hsize_t size[3] = {at + n, rank >= 2 ? inner[0] : 0, rank == 3 ? inner[1] : 0};
  ok(H5Dset_extent(dset, size), file, "extend " + name, 0);
  Handle fs(ok(H5Dget_space(dset), file, name), H5Sclose);
  hsize_t start[3] = {at, 0, 0}, count[3] = {n, size[1], size[2]};
  ok(H5Sselect_hyperslab(fs.get(), H5S_SELECT_SET, start, nullptr, count, nullptr), file, name, 0);
  Handle ms(H5Screate_simple(rank, count, nullptr), H5Sclose);
  ok(H5Dwrite(dset, mem_t, ms.get(), fs.get(), H5P_DEFAULT, data), file, "write " + name, 0);
}

// ---------------------------------------------------------------- columns and the sample grid

/// The empty value vector of a column of kind k.
void reset_values(Column& c) {
  switch (c.kind) {
    case Kind::count:
    case Kind::opt_count: c.values = std::vector<std::uint64_t>{}; break;
    case Kind::index: c.values = std::vector<std::int64_t>{}; break;
    case Kind::flag: c.values = std::vector<std::uint8_t>{}; break;
    case Kind::real: c.values = std::vector<double>{}; break;
    case Kind::text: c.values = std::vector<std::string>{}; break;
  }
}

/// A growing 1-D dataset for column c (chunked, deflated; an optional id's
/// empty cell as _FillValue, a real one's as NaN), with its `units`.
Handle create_series(hid_t group, const Column& c, hsize_t chunk, std::string_view units, const std::string& file) {
  const hsize_t zero = 0, unlimited = H5S_UNLIMITED;
  Handle space(H5Screate_simple(1, &zero, &unlimited), H5Sclose);
  Handle dcpl = chunked_plist(1, &chunk, file, c.kind != Kind::text);
  Handle str;
  hid_t ft = file_type(c.kind);
  if (c.kind == Kind::text) {
    str = vlen_string();
    ft = str.get();
  }
  if (c.kind == Kind::opt_count) {
    const std::uint64_t fill = kHdf5EmptyId;
    ok(H5Pset_fill_value(dcpl.get(), H5T_NATIVE_UINT64, &fill), file, "fill value", 0);
  }
  Handle d(ok(H5Dcreate2(group, c.name.c_str(), ft, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), file,
              "create " + c.name),
           H5Dclose);
  if (c.kind == Kind::opt_count) {
    const std::uint64_t fill = kHdf5EmptyId;
    write_attribute(d.get(), "_FillValue", H5T_STD_U64LE, H5T_NATIVE_UINT64, &fill, 0, file);
  }
  if (!units.empty()) write_string_attribute(d.get(), "units", std::string(units), file);
  return d;
}

/// Writes the first `rows` buffered values of c at row `at` and drops them from the buffer.
void append_column(Column& c, hsize_t at, std::size_t rows, const std::string& file) {
  std::visit(
      [&](auto& v) {
        using V = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<V, std::vector<std::string>>) {
          std::vector<const char*> p;
          p.reserve(rows);
          for (std::size_t i = 0; i < rows; ++i) p.push_back(v[i].c_str());
          const Handle t = vlen_string();
          append_rows(c.dset.get(), t.get(), p.data(), 1, at, rows, nullptr, file, c.name);
        } else {
          append_rows(c.dset.get(), memory_type(c.kind), v.data(), 1, at, rows, nullptr, file, c.name);
        }
        v.erase(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(rows));
      },
      c.values);
}

void attach_scale(hid_t dset, hid_t scale, unsigned dim, const std::string& name, const std::string& file) {
  ok(H5DSattach_scale(dset, scale, dim), file, "attach a dimension scale to " + name, 0);
}

Handle open_dataset(hid_t group, const char* name, const std::string& file) {
  return Handle(ok(H5Dopen2(group, name, H5P_DEFAULT), file, std::string("open ") + name), H5Dclose);
}

/// A fixed dimension of n entries whose coordinate is the index 0..n-1.
Handle index_scale(hid_t group, const char* name, std::size_t n, const std::string& file) {
  const hsize_t dims = n;
  Handle space(H5Screate_simple(1, &dims, nullptr), H5Sclose);
  Handle d(ok(H5Dcreate2(group, name, H5T_STD_U64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), file,
              std::string("create ") + name),
           H5Dclose);
  std::vector<std::uint64_t> index(n);
  for (std::size_t i = 0; i < n; ++i) index[i] = i;
  if (n) ok(H5Dwrite(d.get(), H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, index.data()), file, name, 0);
  ok(H5DSset_scale(d.get(), name), file, std::string("dimension scale ") + name, 0);
  return d;
}

/// A dimension that grows with the rows written (uint64, chunked).
Handle growing_scale(hid_t group, const char* name, hsize_t chunk, const std::string& file) {
  const hsize_t zero = 0, unlimited = H5S_UNLIMITED;
  Handle space(H5Screate_simple(1, &zero, &unlimited), H5Sclose);
  Handle dcpl = chunked_plist(1, &chunk, file);
  Handle d(ok(H5Dcreate2(group, name, H5T_STD_U64LE, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), file,
              std::string("create ") + name),
           H5Dclose);
  ok(H5DSset_scale(d.get(), name), file, std::string("dimension scale ") + name, 0);
  return d;
}

/// The conditions of a crossing over a dimension (`sample` of the grid,
/// `crossing` of /features): the coordinates xarray attaches to the arrays
/// along it (the `coordinates` attribute, CF conventions).
class Conditions {
 public:
  /// scenario; the drawn speed, payload and EI factor; the damage case's
  /// name and its most severe region (drawn, for a random case).
  static const std::vector<std::pair<const char*, Kind>>& specs() {
    static const std::vector<std::pair<const char*, Kind>> s{
        {"scenario", Kind::count},  {"speed_kmh", Kind::real}, {"payload", Kind::real},
        {"ei_factor", Kind::real},  {"damage", Kind::text},    {"damage_severity", Kind::real},
        {"damage_position", Kind::real}};
    return s;
  }
  static std::string names() {
    std::string out;
    for (const auto& [name, kind] : specs()) out += std::string(out.empty() ? "" : " ") + name;
    return out;
  }

  void create(hid_t group, hid_t scale, hsize_t chunk, const std::string& file) {
    init();
    for (Column& c : columns_) {
      c.dset = create_series(group, c, chunk, samples_unit(c.name), file);
      attach_scale(c.dset.get(), scale, 0, c.name, file);
    }
  }
  /// False (nothing opened) for a file written before them.
  bool open(hid_t group, const std::string& file) {
    init();
    for (const Column& c : columns_)
      if (H5Lexists(group, c.name.c_str(), H5P_DEFAULT) <= 0) {
        columns_.clear();
        return false;
      }
    for (Column& c : columns_)
      c.dset = Handle(ok(H5Dopen2(group, c.name.c_str(), H5P_DEFAULT), file, "open " + c.name), H5Dclose);
    return true;
  }
  bool enabled() const { return !columns_.empty(); }

  void push(const Study& study, std::uint64_t scenario_id, const CrossingDraw& d) {
    if (!enabled()) return;
    cell::Text regions;
    cell::OptCount count;
    double severity = 0.0, position = 0.0, length = 0.0;
    set_damage(crossing_damage(study, d), regions, count, severity, position, length);
    std::get<std::vector<std::uint64_t>>(columns_[0].values).push_back(scenario_id);
    std::get<std::vector<double>>(columns_[1].values).push_back(d.speed_kmh);
    std::get<std::vector<double>>(columns_[2].values).push_back(d.payload);
    std::get<std::vector<double>>(columns_[3].values).push_back(d.ei_factor);
    std::get<std::vector<std::string>>(columns_[4].values)
        .push_back(study.damage[scenario(study, scenario_id).damage].name);
    std::get<std::vector<double>>(columns_[5].values).push_back(severity);
    std::get<std::vector<double>>(columns_[6].values).push_back(position);
  }
  void write(hsize_t at, std::size_t n, const std::string& file) {
    for (Column& c : columns_) append_column(c, at, n, file);
  }
  void truncate(hsize_t n, const std::string& file) {
    for (Column& c : columns_) ok(H5Dset_extent(c.dset.get(), &n), file, "truncate " + c.name, 0);
  }

 private:
  void init() {
    columns_.clear();
    for (const auto& [name, kind] : specs()) {
      Column c;
      c.name = name;
      c.kind = kind;
      reset_values(c);
      columns_.push_back(std::move(c));
    }
  }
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
  SampleGrid(const Study& study, std::string file, std::size_t chunk_rows)
      : study_(study), file_(std::move(file)), frames_(study.features.frames) {
    for (const FeatureVariant& v : feature_variants(study))
      for (std::uint64_t n : study.assessment.crossings) {
        feature_.push_back(v.name);
        crossings_.push_back(n);
      }
    arrays_.push_back("di");
    for (ScoreKind k : study.scores.kinds) arrays_.push_back(to_string(k));
    // About chunk_rows values per chunk, as a /samples column's.
    chunk_ = std::max<std::size_t>(1, chunk_rows / std::max<std::size_t>(1, assessments() * frames_));
    buffer_.resize(arrays_.size());
  }

  std::size_t assessments() const { return feature_.size(); }
  bool enabled() const { return sample_.get() >= 0; }
  std::size_t chunk() const { return chunk_; }
  std::size_t buffered() const { return buffered_; }
  std::uint64_t in_file() const { return in_file_; }

  void create(hid_t root) {
    const hsize_t chunk = chunk_;
    sample_ = growing_scale(root, "sample", chunk, file_);
    write_string_attribute(sample_.get(), "long_name", "global sample index: scenario x samples + sample", file_);
    const Handle frame = index_scale(root, "frame", frames_, file_);
    Handle assessment = fixed_strings(root, "assessment", labels());
    ok(H5DSset_scale(assessment.get(), "assessment"), file_, "dimension scale assessment", 0);
    {
      Handle f = fixed_strings(root, "feature", feature_);
      attach_scale(f.get(), assessment.get(), 0, "feature", file_);
      Handle n = fixed_dataset(root, "crossings", H5T_STD_U64LE, assessments());
      write_all(n.get(), H5T_NATIVE_UINT64, crossings_.data(), "crossings");
      attach_scale(n.get(), assessment.get(), 0, "crossings", file_);
    }
    {
      const hsize_t dims = frames_;
      Handle space(H5Screate_simple(1, &dims, nullptr), H5Sclose);
      Handle dcpl(ok(H5Pcreate(H5P_DATASET_CREATE), file_, "dataset properties"), H5Pclose);
      const double nan = std::numeric_limits<double>::quiet_NaN();
      ok(H5Pset_fill_value(dcpl.get(), H5T_NATIVE_DOUBLE, &nan), file_, "fill value", 0);
      position_ = Handle(ok(H5Dcreate2(root, "position", H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, dcpl.get(),
                                       H5P_DEFAULT),
                            file_, "create position"),
                         H5Dclose);
      write_string_attribute(position_.get(), "units", "m", file_);
      write_string_attribute(position_.get(), "long_name", "frame centre on the bridge, from the left support", file_);
      attach_scale(position_.get(), frame.get(), 0, "position", file_);
    }
    conditions_.create(root, sample_.get(), chunk, file_);
    const std::string coordinates = Conditions::names() + " position feature crossings";
    for (std::size_t a = 0; a < arrays_.size(); ++a) {
      Handle d = grid_dataset(root, arrays_[a].c_str(), 3, H5T_IEEE_F64LE);
      attach_scale(d.get(), sample_.get(), 0, arrays_[a], file_);
      attach_scale(d.get(), assessment.get(), 1, arrays_[a], file_);
      attach_scale(d.get(), frame.get(), 2, arrays_[a], file_);
      write_string_attribute(d.get(), "coordinates", coordinates + " ok", file_);
      arrays_dset_.push_back(std::move(d));
    }
    ok_ = grid_dataset(root, "ok", 2, H5T_STD_U8LE);
    attach_scale(ok_.get(), sample_.get(), 0, "ok", file_);
    attach_scale(ok_.get(), assessment.get(), 1, "ok", file_);
  }

  /// Resume: false for a file written before the grid (it goes on without).
  bool open(hid_t root) {
    if (H5Lexists(root, "di", H5P_DEFAULT) <= 0) return false;
    sample_ = open_dataset(root, "sample", file_);
    position_ = open_dataset(root, "position", file_);
    ok_ = open_dataset(root, "ok", file_);
    for (const std::string& a : arrays_) arrays_dset_.push_back(open_dataset(root, a.c_str(), file_));
    if (!conditions_.open(root, file_)) throw ResultsError(file_ + ": /di without /speed_kmh (damaged file?)");
    std::vector<double> p(frames_);
    ok(H5Dread(position_.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()), file_, "read position",
       0);
    have_position_ = frames_ == 0 || !std::isnan(p[0]);
    return true;
  }

  void truncate(std::uint64_t samples) {
    in_file_ = samples;
    const hsize_t n1 = samples, n2[2] = {samples, assessments()}, n3[3] = {samples, assessments(), frames_};
    ok(H5Dset_extent(sample_.get(), &n1), file_, "truncate sample", 0);
    ok(H5Dset_extent(ok_.get(), n2), file_, "truncate ok", 0);
    for (std::size_t a = 0; a < arrays_.size(); ++a)
      ok(H5Dset_extent(arrays_dset_[a].get(), n3), file_, "truncate " + arrays_[a], 0);
    conditions_.truncate(n1, file_);
  }

  void push(const SampleResult& r) {
    if (!enabled()) return;
    const std::size_t A = assessments(), F = frames_, first = buffered_ * A * F;
    for (auto& b : buffer_) b.resize(first + A * F, std::numeric_limits<double>::quiet_NaN());
    ok_buffer_.resize((buffered_ + 1) * A, 0);
    for_each_sample_row(study_, r, [&](const SampleRow& row) {
      std::size_t a = 0;
      while (a < A && !(feature_[a] == row.feature && crossings_[a] == row.crossings)) ++a;
      if (a == A) throw ResultsError(file_ + ": sample " + std::to_string(r.index) + ": a row of assessment " +
                                     row.feature + ", n = " + std::to_string(row.crossings) + " the study does not have");
      ok_buffer_[buffered_ * A + a] = row.ok ? 1 : 0;
      if (row.frame < 0 || static_cast<std::size_t>(row.frame) >= F) return;
      const auto j = static_cast<std::size_t>(row.frame);
      buffer_[0][first + a * F + j] = row.di;
      for (std::size_t s = 1; s < arrays_.size(); ++s)
        buffer_[s][first + a * F + j] = score_of(row, study_.scores.kinds[s - 1]);
      if (!have_position_) {
        position_values_.resize(F, std::numeric_limits<double>::quiet_NaN());
        position_values_[j] = row.position;
      }
    });
    // The positions are the same in every sample: written with the first one that has frames.
    if (!have_position_ && !position_values_.empty()) {
      write_all(position_.get(), H5T_NATIVE_DOUBLE, position_values_.data(), "position");
      have_position_ = true;
    }
    sample_buffer_.push_back(r.index);
    conditions_.push(study_, r.draw.scenario, r.draw.test);
    ++buffered_;
  }

  /// Writes the first n buffered samples after the ones in the file.
  void write(std::size_t n) {
    if (!enabled() || n == 0) return;
    const std::size_t A = assessments(), F = frames_;
    const hsize_t inner3[2] = {A, F}, inner2[1] = {A};
    append_rows(sample_.get(), H5T_NATIVE_UINT64, sample_buffer_.data(), 1, in_file_, n, nullptr, file_, "sample");
    append_rows(ok_.get(), H5T_NATIVE_UINT8, ok_buffer_.data(), 2, in_file_, n, inner2, file_, "ok");
    for (std::size_t a = 0; a < arrays_.size(); ++a) {
      append_rows(arrays_dset_[a].get(), H5T_NATIVE_DOUBLE, buffer_[a].data(), 3, in_file_, n, inner3, file_,
                  arrays_[a]);
      buffer_[a].erase(buffer_[a].begin(), buffer_[a].begin() + static_cast<std::ptrdiff_t>(n * A * F));
    }
    conditions_.write(in_file_, n, file_);
    sample_buffer_.erase(sample_buffer_.begin(), sample_buffer_.begin() + static_cast<std::ptrdiff_t>(n));
    ok_buffer_.erase(ok_buffer_.begin(), ok_buffer_.begin() + static_cast<std::ptrdiff_t>(n * A));
    in_file_ += n;
    buffered_ -= n;
  }

  void close() {
    sample_.reset();
    position_.reset();
    ok_.reset();
    arrays_dset_.clear();
    conditions_ = Conditions();
  }

 private:
  std::vector<std::string> labels() const {
    std::vector<std::string> out;
    for (std::size_t a = 0; a < assessments(); ++a) out.push_back(feature_[a] + ":n" + std::to_string(crossings_[a]));
    return out;
  }
  Handle fixed_dataset(hid_t group, const char* name, hid_t type, std::size_t n) {
    const hsize_t dims = n;
    Handle space(H5Screate_simple(1, &dims, nullptr), H5Sclose);
    return Handle(ok(H5Dcreate2(group, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), file_,
                     std::string("create ") + name),
                  H5Dclose);
  }
  void write_all(hid_t d, hid_t mem_t, const void* data, const char* name) {
    ok(H5Dwrite(d, mem_t, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), file_, std::string("write ") + name, 0);
  }
  Handle fixed_strings(hid_t group, const char* name, const std::vector<std::string>& values) {
    const Handle t = vlen_string();
    Handle d = fixed_dataset(group, name, t.get(), values.size());
    std::vector<const char*> p;
    for (const auto& v : values) p.push_back(v.c_str());
    write_all(d.get(), t.get(), p.data(), name);
    return d;
  }
  /// [sample, assessment(, frame)], growing along sample, NaN (0 for ok) where nothing was written.
  Handle grid_dataset(hid_t group, const char* name, int rank, hid_t type) {
    const hsize_t zero[3] = {0, assessments(), frames_}, max[3] = {H5S_UNLIMITED, assessments(), frames_};
    const hsize_t chunk[3] = {chunk_, assessments(), frames_};
    Handle space(H5Screate_simple(rank, zero, max), H5Sclose);
    Handle dcpl = chunked_plist(rank, chunk, file_);
    if (rank == 3) {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      ok(H5Pset_fill_value(dcpl.get(), H5T_NATIVE_DOUBLE, &nan), file_, "fill value", 0);
    }
    return Handle(ok(H5Dcreate2(group, name, type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), file_,
                     std::string("create ") + name),
                  H5Dclose);
  }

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
  const std::uint64_t rows = read_u64_attribute(h5.get(), "rows_committed", file);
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
  const std::vector<std::string> columns = read_strings_attribute(h5.get(), "columns", file);
  if (columns != samples_columns(study))
    throw ResultsError(file + ": its columns (root attribute 'columns') are not those of this study's samples.h5");
  const std::string hash = read_string_attribute(h5.get(), "study_hash", file);
  if (!output.study_hash.empty() && hash != output.study_hash)
    throw ResultsError(file + ": study_hash " + hash + " is not this study's (" + output.study_hash + ")");
  const std::uint64_t rows = read_u64_attribute(h5.get(), "rows_committed", file);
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
    const std::uint64_t samples = read_u64_attribute(h5.get(), "samples_committed", file);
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
    const std::uint64_t samples = read_u64_attribute(h5.get(), "samples_committed", file);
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
  return read_string_attribute(h5.get(), "study_hash", path.string());
}

std::unique_ptr<SamplesWriter> open_hdf5_writer(const std::filesystem::path& path, const Study& study,
                                                const SamplesOutput& output, const ResumeScan& scan) {
  return std::make_unique<Hdf5SamplesWriter>(path, study, output, scan);
}

}  // namespace driveby::montecarlo
