// Fuzzes the VirES Swarm CSV reader through a file.
#include <exception>

#include "fgmcal/auxdata/swarm.hpp"
#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)fgmcal::auxdata::read_vires_csv(fgmcal::fuzz::as_file(data, size, ".csv"));
  } catch (const std::exception&) {
  }
  return 0;
}
