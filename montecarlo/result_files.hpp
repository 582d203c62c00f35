#pragma once
// How a result file reaches the disk, whatever its format: written whole
// through a temporary renamed into place, or appended to one write(2) at a
// time. Failures are ResultsError naming the file and the system's reason.
#include "montecarlo/results_schema.hpp"

#include <filesystem>
#include <string_view>

namespace driveby::montecarlo {

/// Writes `text` to `path` through `<path>.tmp.<pid>` in the same directory,
/// renamed over `path` (a reader sees the old file or the new one). The
/// temporary is created O_EXCL | O_NOFOLLOW after a leftover of its name is
/// unlinked, so a symlink planted there is never followed. Throws
/// ResultsError naming the file and the system's reason (errno).
void write_file_atomically(const std::filesystem::path& path, std::string_view text);

/// A file rows are appended to, one write(2) per call (a crash leaves at
/// worst a partial last row). Throws ResultsError naming the file.
class AppendedFile {
 public:
  explicit AppendedFile(const std::filesystem::path& path);
  AppendedFile(const AppendedFile&) = delete;
  AppendedFile& operator=(const AppendedFile&) = delete;
  ~AppendedFile();
  void write(std::string_view bytes);
  void close();

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

}  // namespace driveby::montecarlo
