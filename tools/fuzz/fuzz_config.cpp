// Fuzzes the pipeline configuration: JSON text → validated configuration.
#include <exception>

#include "fgmcal/config/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto j = nlohmann::json::parse(data, data + size, nullptr, false);
  if (j.is_discarded()) return 0;
  try {
    const auto c = fgmcal::config::Config::from_json(j);
    (void)c.hash();
    (void)fgmcal::config::Config::from_json(c.to_json());  // what it writes, it reads
  } catch (const std::exception&) {
  }
  return 0;
}
