// SHA-256 through libsodium (see sha256.hpp).
#include "fgmcal/core/sha256.hpp"

#include <sodium.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace fgmcal::sha256 {

struct Hasher::State {
  crypto_hash_sha256_state st;
};

Hasher::Hasher() : s_(std::make_unique<State>()) {
  if (sodium_init() < 0) throw std::runtime_error("libsodium could not be initialised");
  crypto_hash_sha256_init(&s_->st);
}
Hasher::~Hasher() = default;

void Hasher::update(const void* data, std::size_t size) {
  crypto_hash_sha256_update(&s_->st, static_cast<const unsigned char*>(data), size);
}

std::string Hasher::hex() {
  unsigned char d[crypto_hash_sha256_BYTES];
  crypto_hash_sha256_final(&s_->st, d);
  char out[2 * crypto_hash_sha256_BYTES + 1];
  sodium_bin2hex(out, sizeof out, d, sizeof d);
  return out;
}

std::string of(const void* data, std::size_t size) {
  Hasher h;
  h.update(data, size);
  return h.hex();
}

std::string of_file(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  Hasher h;
  std::string buf(1 << 20, '\0');
  std::size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) h.update(buf.data(), n);
  const bool bad = std::ferror(f) != 0;
  std::fclose(f);
  if (bad) throw std::runtime_error(path + ": read error");
  return h.hex();
}

}  // namespace fgmcal::sha256
