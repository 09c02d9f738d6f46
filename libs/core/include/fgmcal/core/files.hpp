// Durable file writes: every write, fsync and rename result is checked, and a
// failure is an exception naming the file and the system's reason.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace fgmcal::files {

/// Appends `size` octets to `path` (created with mode 0644 if missing) and
/// fsyncs the file before returning; partial writes and EINTR are retried.
void append_durable(const std::string& path, const void* data, std::size_t size);

/// Cuts `path` back to `size` octets (an append that was not committed) and fsyncs it.
void truncate_durable(const std::string& path, std::uint64_t size);

/// Writes `content` to `path` whole or not at all: a temporary file beside it
/// is written, fsync'd, renamed over `path`, and the folder fsync'd.
void write_atomic(const std::string& path, std::string_view content);

/// A file written whole or not at all, streamed: octets go to `path.part`
/// through a buffer; commit() flushes, fsyncs, renames it over `path` and
/// fsyncs the folder. Destroyed uncommitted, the temporary file is removed.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  void write(const void* data, std::size_t size);
  void commit();
  [[nodiscard]] std::uint64_t size() const { return written_; }

 private:
  void flush();
  std::string path_, tmp_;
  int fd_ = -1;
  std::string buffer_;
  std::uint64_t written_ = 0;
  bool committed_ = false;
};

}  // namespace fgmcal::files
