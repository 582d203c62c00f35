#include "apps/directory_lock.hpp"

#include "apps/input_error.hpp"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

namespace driveby::app {

DirectoryLock::DirectoryLock(const std::filesystem::path& dir, const std::string& busy) {
  fd_ = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd_ < 0)
    throw InputError(dir.string() + ": cannot open the output directory to lock it: " + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    ::close(fd_);
    if (err == EWOULDBLOCK) throw InputError(dir.string() + ": " + busy);
    throw InputError(dir.string() + ": cannot take the lock (flock) on the output directory: " + std::strerror(err) +
                     "; driveby writes only to a directory it can lock (nothing was changed)");
  }
}

DirectoryLock::~DirectoryLock() { ::close(fd_); }

bool directory_locked(const std::filesystem::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool locked = ::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);  // drops the shared lock, if it was taken
  return locked;
}

}  // namespace driveby::app
