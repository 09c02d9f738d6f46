// Fuzzes the WMM .COF reader through a file.
#include <exception>

#include "fgmcal/geomag/io.hpp"
#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)fgmcal::geomag::read_cof(fgmcal::fuzz::as_file(data, size, ".COF"));
  } catch (const std::exception&) {
  }
  return 0;
}
