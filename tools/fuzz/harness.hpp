// Shared by the libFuzzer harnesses: the input as a temporary file, for the
// readers that take a path. Each harness defines LLVMFuzzerTestOneInput; built
// with -fsanitize=fuzzer it is a fuzzer, built with replay_main.cpp it replays
// files (the seed corpus and the regressions) in the ordinary test suite.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace fgmcal::fuzz {

/// Writes the input to a file private to this process and returns its path.
inline std::string as_file(const std::uint8_t* data, std::size_t size, const char* suffix) {
  const std::string path = "/tmp/fgmcal-fuzz-" + std::to_string(::getpid()) + suffix;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return path;
  if (size > 0) std::fwrite(data, 1, size, f);
  std::fclose(f);
  return path;
}

}  // namespace fgmcal::fuzz
