#pragma once
// Exclusive advisory locks on output directories (flock(2) on the directory
// itself, no lock file: nothing is added to a directory that a refused run
// must leave as it was). The kernel drops a lock when its process dies,
// however it dies, so kill -9 leaves nothing to clean up.
#include <filesystem>
#include <string>

namespace driveby::app {

class DirectoryLock {
 public:
  /// Takes the lock or throws InputError: `busy` is the message when another
  /// process holds it (the directory's name is put before it).
  DirectoryLock(const std::filesystem::path& dir, const std::string& busy);
  DirectoryLock(const DirectoryLock&) = delete;
  DirectoryLock& operator=(const DirectoryLock&) = delete;
  ~DirectoryLock();

 private:
  int fd_ = -1;
};

/// DirectoryLock's message for an analysis's output directory.
inline constexpr const char* kAnalysisOutputBusy =
    "another driveby process holds this directory's lock (a study running there, or another analyze writing its "
    "tables); wait for it to end or choose another --out (nothing was written)";

/// Whether another process holds a DirectoryLock on `dir` now (a study that
/// is running there). False when `dir` cannot be opened.
bool directory_locked(const std::filesystem::path& dir);

}  // namespace driveby::app
