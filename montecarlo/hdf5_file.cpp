#include "montecarlo/hdf5_file.hpp"

#include <hdf5_hl.h>  // H5DS: dimension scales

namespace driveby::montecarlo::hdf5 {

namespace {

herr_t innermost(unsigned, const H5E_error2_t* e, void* out) {
  auto& s = *static_cast<std::string*>(out);
  if (e->desc && *e->desc) s = e->desc;  // walked downward: the last is the innermost
  return 0;
}

}  // namespace

void quiet() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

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

Handle vlen_string() {
  Handle t(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(t.get(), H5T_VARIABLE);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  return t;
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

void set_u64_attribute(hid_t obj, const char* name, std::uint64_t v, const std::string& file) {
  if (H5Aexists(obj, name) > 0) {
    Handle a(ok(H5Aopen(obj, name, H5P_DEFAULT), file, std::string("open attribute ") + name), H5Aclose);
    ok(H5Awrite(a.get(), H5T_NATIVE_UINT64, &v), file, std::string("write attribute ") + name, 0);
    return;
  }
  write_attribute(obj, name, H5T_STD_U64LE, H5T_NATIVE_UINT64, &v, 0, file);
}

std::uint64_t read_u64_attribute(hid_t obj, const char* name, const std::string& file, std::string_view expected) {
  if (H5Aexists(obj, name) <= 0) throw ResultsError(file + ": no attribute '" + name + "': not " + std::string(expected));
  Handle a(ok(H5Aopen(obj, name, H5P_DEFAULT), file, std::string("open attribute ") + name), H5Aclose);
  std::uint64_t v = 0;
  ok(H5Aread(a.get(), H5T_NATIVE_UINT64, &v), file, std::string("read attribute ") + name, 0);
  return v;
}

std::vector<std::string> read_strings_attribute(hid_t obj, const char* name, const std::string& file,
                                                std::string_view expected) {
  if (H5Aexists(obj, name) <= 0) throw ResultsError(file + ": no attribute '" + name + "': not " + std::string(expected));
  Handle a(ok(H5Aopen(obj, name, H5P_DEFAULT), file, std::string("open attribute ") + name), H5Aclose);
  Handle space(ok(H5Aget_space(a.get()), file, name), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  Handle ft(ok(H5Aget_type(a.get()), file, name), H5Tclose);
  if (n < 0 || H5Tget_class(ft.get()) != H5T_STRING || H5Tis_variable_str(ft.get()) <= 0)
    throw ResultsError(file + ": attribute '" + name + "' is not a list of strings: not " + std::string(expected));
  const Handle t = vlen_string();
  std::vector<char*> p(static_cast<std::size_t>(n), nullptr);
  ok(H5Aread(a.get(), t.get(), p.data()), file, std::string("read attribute ") + name, 0);
  std::vector<std::string> out;
  for (char* c : p) out.emplace_back(c ? c : "");
  H5Dvlen_reclaim(t.get(), space.get(), H5P_DEFAULT, p.data());
  return out;
}

std::string read_string_attribute(hid_t obj, const char* name, const std::string& file, std::string_view expected) {
  const auto v = read_strings_attribute(obj, name, file, expected);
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

Handle chunked_plist(int rank, const hsize_t* chunk, const std::string& file, bool numeric) {
  Handle p(ok(H5Pcreate(H5P_DATASET_CREATE), file, "dataset properties"), H5Pclose);
  ok(H5Pset_chunk(p.get(), rank, chunk), file, "chunking", 0);
  if (numeric) {
    ok(H5Pset_fletcher32(p.get()), file, "fletcher32", 0);
    ok(H5Pset_shuffle(p.get()), file, "shuffle", 0);
  }
  ok(H5Pset_deflate(p.get(), 4), file, "deflate", 0);
  return p;
}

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

void attach_scale(hid_t dset, hid_t scale, unsigned dim, const std::string& name, const std::string& file) {
  ok(H5DSattach_scale(dset, scale, dim), file, "attach a dimension scale to " + name, 0);
}

Handle open_dataset(hid_t group, const char* name, const std::string& file) {
  return Handle(ok(H5Dopen2(group, name, H5P_DEFAULT), file, std::string("open ") + name), H5Dclose);
}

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

}  // namespace driveby::montecarlo::hdf5
