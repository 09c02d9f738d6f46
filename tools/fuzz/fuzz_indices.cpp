// Fuzzes the index readers (GFZ Kp in both layouts, WDC Dst, OMNI2: the format
// is recognised by content) through a file, then queries what was stored.
#include <exception>

#include "fgmcal/auxdata/indices.hpp"
#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  fgmcal::auxdata::GeomagneticIndices idx;
  try {
    (void)idx.add_file(fgmcal::fuzz::as_file(data, size, ".idx"));
  } catch (const std::exception&) {
  }
  for (double t : {-1e6, 0.0, 8766.0, 9000.5}) {
    (void)idx.kp(t);
    (void)idx.dst(t);
    (void)idx.ddst_dt(t);
    (void)idx.imf_by(t);
  }
  return 0;
}
