// Fuzzes the streaming packet reader: the first octet chooses the chunk size,
// the rest is fed as a stream (two sources, so source changes are covered too).
#include <algorithm>
#include <span>

#include "fgmcal/telemetry/reader.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::size_t chunk = 1 + data[0] * 7u;
  std::uint64_t delivered = 0;
  fgmcal::telemetry::PacketReader r({}, [&](const fgmcal::telemetry::Packet&) { ++delivered; });
  const std::uint8_t* p = data + 1;
  const std::size_t n = size - 1;
  for (std::size_t at = 0; at < n; at += chunk) r.feed(std::span(p + at, std::min(chunk, n - at)), at < n / 2 ? "a" : "b");
  r.release_decoded();
  r.flush();
  // What was delivered is counted as valid, exactly.
  std::uint64_t valid = 0;
  for (const auto& a : r.stats().apids) valid += a.valid;
  if (valid != delivered) __builtin_trap();
  return 0;
}
