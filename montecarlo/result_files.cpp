#include "montecarlo/result_files.hpp"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <string>
#include <unistd.h>

namespace driveby::montecarlo {

void write_file_atomically(const std::filesystem::path& path, std::string_view text) {
  const std::string tmp = path.string() + ".tmp." + std::to_string(::getpid());
  auto fail = [&](const std::string& what, int err) {
    ::unlink(tmp.c_str());
    throw ResultsError(path.string() + ": " + what + " (" + tmp + "): " + std::strerror(err) + " (errno " +
                       std::to_string(err) + ")");
  };
  // A leftover of this name (an earlier process of this pid, or a planted
  // link) goes first; unlink removes a symlink itself, never its target.
  if (::unlink(tmp.c_str()) != 0 && errno != ENOENT) fail("cannot remove the leftover temporary file", errno);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    throw ResultsError(path.string() + ": cannot create its temporary file " + tmp + ": " + std::strerror(err) +
                       " (errno " + std::to_string(err) + ")");
  }
  const char* p = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : ENOSPC;
      ::close(fd);
      fail("write failed", err);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) fail("write failed", errno);
  if (::rename(tmp.c_str(), path.c_str()) != 0) fail("cannot rename the finished temporary file into place", errno);
}

AppendedFile::AppendedFile(const std::filesystem::path& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd_ < 0) throw ResultsError(path.string() + ": cannot open for appending: " + std::strerror(errno));
}

AppendedFile::~AppendedFile() {
  if (fd_ >= 0) ::close(fd_);
}

void AppendedFile::write(std::string_view bytes) {
  const char* p = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    const ssize_t n = ::write(fd_, p, left);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      throw ResultsError(path_.string() + ": write failed: " + std::strerror(err) + " (errno " + std::to_string(err) +
                         ")");
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
}

void AppendedFile::close() {
  const int fd = fd_;
  fd_ = -1;
  if (fd >= 0 && ::close(fd) != 0) throw ResultsError(path_.string() + ": close failed: " + std::strerror(errno));
}

}  // namespace driveby::montecarlo
