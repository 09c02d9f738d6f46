// Columns kept in a file instead of memory and read back a page at a time into a
// page of the reading thread: the storage of the spline fits' windows of many
// days (spline::PairColumns, spline::EulerColumns), so that a service holds about
// one page per thread instead of the window.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace fgmcal::paged {

/// Rows of a page.
constexpr std::size_t kPage = 8192;

/// A file read (and written) at offsets; closed when destroyed. Errors are exceptions
/// naming the file (or, for an unnamed file, its folder) and the system's reason.
class File {
 public:
  File() = default;
  ~File();
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  File(File&& o) noexcept;
  File& operator=(File&& o) noexcept;

  /// A new file in `dir` with no name (O_TMPFILE; where that is not supported, created and
  /// unlinked at once): it goes when it is closed, and with O_TMPFILE even after a crash.
  static File unnamed(const std::string& dir);
  /// An existing file, for reading.
  static File open(const std::string& path);

  [[nodiscard]] bool is_open() const { return fd_ >= 0; }
  [[nodiscard]] const std::string& name() const { return name_; }
  [[nodiscard]] int fd() const { return fd_; }
  void write_at(const void* data, std::size_t bytes, std::uint64_t offset) const;
  void read_at(void* data, std::size_t bytes, std::uint64_t offset) const;
  /// Rows [lo, lo + count) of a column of T starting at `column` into v.
  template <class T>
  void read_rows(std::vector<T>& v, std::uint64_t column, std::size_t lo, std::size_t count) const {
    v.resize(count);
    read_at(v.data(), count * sizeof(T), column + lo * sizeof(T));
  }

 private:
  File(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}
  int fd_ = -1;
  std::string name_;
};

/// Rows held in parts, `ends[k]` one past the last row of part k: the first row of part k,
/// and the part holding row i with the row's index in it.
inline std::size_t part_begin(const std::vector<std::size_t>& ends, std::size_t k) { return k == 0 ? 0 : ends[k - 1]; }
inline std::pair<std::size_t, std::size_t> locate(const std::vector<std::size_t>& ends, std::size_t i) {
  if (ends.size() <= 1) return {0, i};
  const auto k = static_cast<std::size_t>(std::upper_bound(ends.begin(), ends.end(), i) - ends.begin());
  return {k, i - part_begin(ends, k)};
}

/// A number no other call returns: the key of a source of pages.
std::uint64_t new_source_id();

/// A thread's page of columns: rows [lo, hi) of the source keyed `id`.
template <class Columns>
struct Page {
  std::uint64_t id = 0;
  std::size_t lo = 0, hi = 0;
  Columns c;

  /// Holds the page of row k of source `source` (n rows), reading it with load(lo, hi, c) when
  /// it is not held; returns k's row in c.
  template <class Load>
  std::size_t hold(std::uint64_t source, std::size_t k, std::size_t n, Load&& load) {
    if (id != source || k < lo || k >= hi) {
      id = 0;  // until the page is whole (load may throw)
      const std::size_t a = k / kPage * kPage, b = std::min(a + kPage, n);
      load(a, b, c);
      lo = a;
      hi = b;
      id = source;
    }
    return k - lo;
  }
};

}  // namespace fgmcal::paged
