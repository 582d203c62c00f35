#pragma once
// HDF5 through its C API, knowing no file layout: ids closed by RAII
// (Handle), HDF5 failures as ResultsError naming the file, attributes,
// chunked datasets grown by appending rows, and dimension scales (netCDF-4
// dimensions). samples_hdf5.cpp builds samples.h5 on it; it includes no
// study, samples or results header (Layering.Hdf5FileKnowsNoFormat).
#include "montecarlo/results_error.hpp"

#include <hdf5.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace driveby::montecarlo::hdf5 {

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
/// engine's commits may run on any thread: every entry point of a file
/// format built on these helpers calls this.
void quiet();

/// The innermost description of the current error stack, cleared.
std::string hdf5_error();

/// Throws ResultsError "file: HDF5: what: <innermost HDF5 message>".
[[noreturn]] void fail(const std::string& file, const std::string& what);

/// An id or a status checked: a negative one fails (fail). The status form
/// takes an unused int, so that a status is never taken for an id.
hid_t ok(hid_t id, const std::string& file, const std::string& what);
void ok(herr_t e, const std::string& file, const std::string& what, int);

/// The UTF-8 variable-length string type (what h5py reads as str).
Handle vlen_string();

void write_attribute(hid_t obj, const char* name, hid_t file_t, hid_t mem_t, const void* data, hsize_t n,
                     const std::string& file);
void write_string_attribute(hid_t obj, const char* name, const std::string& value, const std::string& file);
void write_strings_attribute(hid_t obj, const char* name, const std::vector<std::string>& values,
                             const std::string& file);
/// A scalar uint64 attribute, rewritten in place when it exists (same type
/// and size, nothing reallocated): a counter that changes after every write.
void set_u64_attribute(hid_t obj, const char* name, std::uint64_t v, const std::string& file);

/// Attributes a file of some layout must have: `expected` names that layout
/// ("a driveby samples.h5") in the message when the attribute is missing or
/// not of the type asked for.
std::uint64_t read_u64_attribute(hid_t obj, const char* name, const std::string& file, std::string_view expected);
std::vector<std::string> read_strings_attribute(hid_t obj, const char* name, const std::string& file,
                                                std::string_view expected);
std::string read_string_attribute(hid_t obj, const char* name, const std::string& file, std::string_view expected);

/// Opens an existing file (H5F_ACC_RDONLY / RDWR); a missing file, one that
/// is not HDF5 or one HDF5 cannot open (cut short by a crash) is a
/// ResultsError saying which.
Handle open_file(const std::filesystem::path& path, unsigned flags);

/// Chunked and deflated; numbers byte-shuffled first (doubles compress
/// better) and checksummed (Fletcher-32). HDF5 takes neither on
/// variable-length strings, whose chunks hold heap references (a damaged
/// one fails the heap lookup instead).
Handle chunked_plist(int rank, const hsize_t* chunk, const std::string& file, bool numeric = true);

/// Appends n rows (rank 1), n x F (rank 2) or n x F x K (rank 3) at row `at` of `dset`.
void append_rows(hid_t dset, hid_t mem_t, const void* data, int rank, hsize_t at, hsize_t n, const hsize_t* inner,
                 const std::string& file, const std::string& name);

/// Makes `scale` the dimension scale of dimension `dim` of `dset` (`name`: the dataset, for the message).
void attach_scale(hid_t dset, hid_t scale, unsigned dim, const std::string& name, const std::string& file);
Handle open_dataset(hid_t group, const char* name, const std::string& file);

/// A fixed dimension of n entries whose coordinate is the index 0..n-1.
Handle index_scale(hid_t group, const char* name, std::size_t n, const std::string& file);

/// A dimension that grows with the rows written (uint64, chunked).
Handle growing_scale(hid_t group, const char* name, hsize_t chunk, const std::string& file);

}  // namespace driveby::montecarlo::hdf5
