// SHA-256 through OpenSSL's EVP interface (which uses the CPU's SHA
// instructions where there are any; see sha256.hpp).
#include "fgmcal/core/sha256.hpp"

#include <openssl/evp.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace fgmcal::sha256 {

struct Hasher::State {
  EVP_MD_CTX* ctx = nullptr;
  ~State() { EVP_MD_CTX_free(ctx); }
};

Hasher::Hasher() : s_(std::make_unique<State>()) {
  s_->ctx = EVP_MD_CTX_new();
  if (!s_->ctx || EVP_DigestInit_ex(s_->ctx, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("SHA-256: OpenSSL digest could not be initialised");
}
Hasher::~Hasher() = default;

void Hasher::update(const void* data, std::size_t size) {
  if (EVP_DigestUpdate(s_->ctx, data, size) != 1) throw std::runtime_error("SHA-256: digest update failed");
}

std::string Hasher::hex() {
  unsigned char d[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_DigestFinal_ex(s_->ctx, d, &n) != 1) throw std::runtime_error("SHA-256: digest failed");
  static const char* kHex = "0123456789abcdef";
  std::string out(2 * n, '0');
  for (unsigned int i = 0; i < n; ++i) {
    out[2 * i] = kHex[d[i] >> 4];
    out[2 * i + 1] = kHex[d[i] & 15];
  }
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
