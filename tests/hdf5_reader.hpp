#pragma once
// A reader of samples.h5 for tests, on the HDF5 C API directly (not through
// montecarlo/samples_hdf5): what the tests compare is what the file holds.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace driveby::test::h5 {

class File {
 public:
  explicit File(const std::filesystem::path& p, bool write = false) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    id_ = H5Fopen(p.c_str(), write ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT);
  }
  ~File() {
    if (id_ >= 0) H5Fclose(id_);
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  hid_t id() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  hid_t id_ = -1;
};

/// Names of a group's members in creation order.
inline std::vector<std::string> names(const File& f, const std::string& group) {
  std::vector<std::string> out;
  const hid_t g = H5Gopen2(f.id(), group.c_str(), H5P_DEFAULT);
  if (g < 0) return out;
  H5Literate(
      g, H5_INDEX_CRT_ORDER, H5_ITER_INC, nullptr,
      [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
        static_cast<std::vector<std::string>*>(data)->emplace_back(name);
        return 0;
      },
      &out);
  H5Gclose(g);
  return out;
}

inline std::vector<hsize_t> dims(const File& f, const std::string& name) {
  const hid_t d = H5Dopen2(f.id(), name.c_str(), H5P_DEFAULT);
  if (d < 0) return {};
  const hid_t s = H5Dget_space(d);
  std::vector<hsize_t> out(static_cast<std::size_t>(H5Sget_simple_extent_ndims(s)));
  H5Sget_simple_extent_dims(s, out.data(), nullptr);
  H5Sclose(s);
  H5Dclose(d);
  return out;
}

/// A numeric dataset (any rank) as T, flattened row-major.
template <class T>
std::vector<T> read(const File& f, const std::string& name) {
  std::size_t n = 1;
  for (hsize_t x : dims(f, name)) n *= static_cast<std::size_t>(x);
  std::vector<T> out(n);
  hid_t mem = H5T_NATIVE_DOUBLE;
  if constexpr (std::is_same_v<T, std::uint64_t>) mem = H5T_NATIVE_UINT64;
  else if constexpr (std::is_same_v<T, std::int64_t>) mem = H5T_NATIVE_INT64;
  else if constexpr (std::is_same_v<T, std::uint8_t>) mem = H5T_NATIVE_UINT8;
  const hid_t d = H5Dopen2(f.id(), name.c_str(), H5P_DEFAULT);
  EXPECT_GE(d, 0) << name;
  if (d < 0) return {};
  EXPECT_GE(H5Dread(d, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), 0) << name;
  H5Dclose(d);
  return out;
}

inline hid_t vlen_string() {
  const hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, H5T_VARIABLE);
  H5Tset_cset(t, H5T_CSET_UTF8);
  return t;
}

/// File offset and stored size of the first chunk of a chunked dataset.
inline std::pair<haddr_t, hsize_t> first_chunk(const File& f, const std::string& name) {
  const hid_t d = H5Dopen2(f.id(), name.c_str(), H5P_DEFAULT);
  const hid_t s = H5Dget_space(d);
  hsize_t offset[3] = {0, 0, 0};
  unsigned mask = 0;
  haddr_t addr = HADDR_UNDEF;
  hsize_t size = 0;
  EXPECT_GE(H5Dget_chunk_info(d, s, 0, offset, &mask, &addr, &size), 0) << name;
  H5Sclose(s);
  H5Dclose(d);
  return {addr, size};
}

inline std::vector<std::string> read_strings(const File& f, const std::string& name) {
  const std::size_t n = dims(f, name).empty() ? 0 : static_cast<std::size_t>(dims(f, name)[0]);
  std::vector<char*> p(n, nullptr);
  const hid_t d = H5Dopen2(f.id(), name.c_str(), H5P_DEFAULT);
  const hid_t t = vlen_string();
  const hid_t s = H5Dget_space(d);
  EXPECT_GE(H5Dread(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()), 0) << name;
  std::vector<std::string> out;
  for (char* c : p) out.emplace_back(c ? c : "");
  H5Dvlen_reclaim(t, s, H5P_DEFAULT, p.data());
  H5Sclose(s);
  H5Tclose(t);
  H5Dclose(d);
  return out;
}

/// A string attribute (scalar or a list) of object `obj` ("/" for the root).
inline std::vector<std::string> string_attribute(const File& f, const std::string& obj, const std::string& name) {
  std::vector<std::string> out;
  const hid_t a = H5Aopen_by_name(f.id(), obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) return out;
  const hid_t s = H5Aget_space(a);
  const auto n = static_cast<std::size_t>(H5Sget_simple_extent_npoints(s));
  std::vector<char*> p(n, nullptr);
  const hid_t t = vlen_string();
  H5Aread(a, t, p.data());
  for (char* c : p) out.emplace_back(c ? c : "");
  H5Dvlen_reclaim(t, s, H5P_DEFAULT, p.data());
  H5Tclose(t);
  H5Sclose(s);
  H5Aclose(a);
  return out;
}

inline std::uint64_t u64_attribute(const File& f, const std::string& obj, const std::string& name) {
  std::uint64_t v = ~std::uint64_t{0};
  const hid_t a = H5Aopen_by_name(f.id(), obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) return v;
  H5Aread(a, H5T_NATIVE_UINT64, &v);
  H5Aclose(a);
  return v;
}

}  // namespace driveby::test::h5
