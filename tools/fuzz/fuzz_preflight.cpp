// Fuzzes the pre-flight file reader (ICD §6) through a file.
#include <exception>

#include "fgmcal/auxdata/preflight.hpp"
#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)fgmcal::auxdata::Preflight::read(fgmcal::fuzz::as_file(data, size, ".json"));
  } catch (const std::exception&) {
  }
  return 0;
}
