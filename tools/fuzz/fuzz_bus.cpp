// Fuzzes bus-message decoding: the input is cut into frames (each prefixed by
// one length octet), decoded, and the payload read as each topic's struct.
#include <exception>
#include <vector>
#include <zmq.hpp>

#include "fgmcal/bus/bus.hpp"

namespace {
template <class T>
void try_as(const fgmcal::bus::Message& m) {
  try {
    (void)m.as<T>();
  } catch (const std::exception&) {
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<zmq::message_t> frames;
  std::size_t at = 0;
  while (at < size && frames.size() < 6) {
    const std::size_t n = std::min<std::size_t>(data[at], size - at - 1);
    frames.emplace_back(data + at + 1, n);
    at += 1 + n;
  }
  std::string why;
  const auto m = fgmcal::bus::decode(frames, &why);
  if (!m) return 0;
  using namespace fgmcal::bus;
  try_as<DayComplete>(*m);
  try_as<LateData>(*m);
  try_as<IndicesUpdated>(*m);
  try_as<ScalarDone>(*m);
  try_as<EulerDone>(*m);
  try_as<ProductDone>(*m);
  try_as<Heartbeat>(*m);
  return 0;
}
