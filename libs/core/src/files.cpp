// Durable appends and atomic replacement of files (see files.hpp).
#include "fgmcal/core/files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace fgmcal::files {
namespace {

[[noreturn]] void fail(const std::string& path, const char* what) {
  throw std::runtime_error(path + ": " + what + " failed: " + std::strerror(errno));
}

// Writes all octets to an open descriptor, retrying partial writes and EINTR.
void write_all(int fd, const std::string& path, const char* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const int e = errno;
      ::close(fd);
      errno = e;
      fail(path, "write");
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
}

void sync_and_close(int fd, const std::string& path) {
  if (::fsync(fd) != 0) {
    const int e = errno;
    ::close(fd);
    errno = e;
    fail(path, "fsync");
  }
  if (::close(fd) != 0) fail(path, "close");
}

}  // namespace

void append_durable(const std::string& path, const void* data, std::size_t size) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) fail(path, "open");
  write_all(fd, path, static_cast<const char*>(data), size);
  sync_and_close(fd, path);
}

void truncate_durable(const std::string& path, std::uint64_t size) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) fail(path, "open");
  if (::ftruncate(fd, static_cast<off_t>(size)) != 0) {
    const int e = errno;
    ::close(fd);
    errno = e;
    fail(path, "truncate");
  }
  sync_and_close(fd, path);
}

void write_atomic(const std::string& path, std::string_view content) {
  AtomicFile f(path);
  f.write(content.data(), content.size());
  f.commit();
}

namespace {
constexpr std::size_t kBuffer = std::size_t{1} << 20;
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)), tmp_(path_ + ".part") {
  fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) fail(tmp_, "open");
  buffer_.reserve(kBuffer);
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_) ::unlink(tmp_.c_str());
}

void AtomicFile::flush() {
  if (buffer_.empty()) return;
  const int fd = fd_;
  fd_ = -1;  // write_all closes the descriptor on failure
  write_all(fd, tmp_, buffer_.data(), buffer_.size());
  fd_ = fd;
  buffer_.clear();
}

void AtomicFile::write(const void* data, std::size_t size) {
  if (fd_ < 0) throw std::logic_error(tmp_ + ": write after commit or failure");
  const char* p = static_cast<const char*>(data);
  written_ += size;
  if (buffer_.size() + size > kBuffer) flush();
  if (size >= kBuffer) {
    const int fd = fd_;
    fd_ = -1;
    write_all(fd, tmp_, p, size);
    fd_ = fd;
    return;
  }
  buffer_.append(p, size);
}

void AtomicFile::commit() {
  if (fd_ < 0) throw std::logic_error(tmp_ + ": commit after commit or failure");
  flush();
  const int fd = fd_;
  fd_ = -1;
  sync_and_close(fd, tmp_);
  if (::rename(tmp_.c_str(), path_.c_str()) != 0) {
    const int e = errno;
    ::unlink(tmp_.c_str());
    errno = e;
    fail(path_, "rename");
  }
  const std::string dir = std::filesystem::path(path_).parent_path().string();
  const int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  committed_ = true;  // renamed: the file is in place, whatever the folder sync says
  if (dfd < 0) fail(dir, "open");
  if (::fsync(dfd) != 0) {
    ::close(dfd);
    fail(dir, "fsync");
  }
  ::close(dfd);
}

}  // namespace fgmcal::files
