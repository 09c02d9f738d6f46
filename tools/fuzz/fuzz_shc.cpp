// Fuzzes the SHC reader (ICD §5) through a file, as the program reads models.
#include <exception>

#include "fgmcal/geomag/io.hpp"
#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const auto m = fgmcal::geomag::read_shc(fgmcal::fuzz::as_file(data, size, ".shc"));
    const double t = m.tdep.breaks().empty() ? 0.0 : m.mjd2000(m.tdep.breaks().front());
    (void)m.coefficients(t, true);
  } catch (const std::exception&) {
    // a clear error is the expected outcome for bad input
  }
  return 0;
}
