// Swarm magnetic data in the CSV that the VirES service writes (ICD §4):
// header `Spacecraft,Timestamp,Latitude,Longitude,Radius,F,B_NEC` (further
// columns allowed and ignored), ISO-8601 UTC times, geocentric latitude and
// longitude [deg], radius [m], F [nT] and B_NEC as `{N;E;C}` [nT].
#pragma once

#include <array>
#include <stdexcept>
#include <string>
#include <vector>

namespace fgmcal::auxdata {

struct SwarmRecord {
  std::string spacecraft;
  double mjd2000 = 0.0;                //!< [d] UTC
  double latitude_deg = 0.0;           //!< geocentric
  double longitude_deg = 0.0;
  double radius_m = 0.0;
  double f_nT = 0.0;                   //!< NaN when absent
  std::array<double, 3> b_nec_nT{};    //!< NaN when absent
};

class SwarmFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Reads a VirES CSV file; bad rows are errors naming file and line.
std::vector<SwarmRecord> read_vires_csv(const std::string& path);
/// Writes records in the same layout (times to the millisecond).
void write_vires_csv(const std::string& path, const std::vector<SwarmRecord>& records);

}  // namespace fgmcal::auxdata
