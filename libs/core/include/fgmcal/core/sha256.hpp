// SHA-256 (OpenSSL): of octets streamed in, or of a file.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

namespace fgmcal::sha256 {

class Hasher {
 public:
  Hasher();
  ~Hasher();
  Hasher(const Hasher&) = delete;
  Hasher& operator=(const Hasher&) = delete;
  void update(const void* data, std::size_t size);
  /// The digest in lower-case hex (64 characters); the hasher is spent.
  std::string hex();

 private:
  struct State;
  std::unique_ptr<State> s_;
};

std::string of(const void* data, std::size_t size);
inline std::string of(const std::string& s) { return of(s.data(), s.size()); }
/// Of a whole file; throws naming the file if it cannot be read.
std::string of_file(const std::string& path);

}  // namespace fgmcal::sha256
