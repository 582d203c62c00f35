#include "montecarlo/samples_hdf5_columns.hpp"

#include "montecarlo/samples_hdf5.hpp"

namespace driveby::montecarlo::detail {

using namespace hdf5;

Kind kind_of(const cell::Count&) { return Kind::count; }

Kind kind_of(const cell::OptCount&) { return Kind::opt_count; }

Kind kind_of(const cell::Index&) { return Kind::index; }

Kind kind_of(const cell::Flag&) { return Kind::flag; }

Kind kind_of(const cell::Real&) { return Kind::real; }

Kind kind_of(const cell::Text&) { return Kind::text; }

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

std::size_t coefficients_of(const FeatureVariant& v) { return signal::coefficient_count(v.options.mfcc); }

std::string features_dataset(const Study& study, std::size_t v, const std::string& base) {
  return v == 0 ? base : base + "_" + feature_variants(study)[v].name;
}

std::uint64_t test_crossings(const Study& study) { return study.assessment.max_crossings(); }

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

}  // namespace driveby::montecarlo::detail
