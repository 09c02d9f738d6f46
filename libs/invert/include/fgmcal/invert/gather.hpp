// Data gathering of the joint inversion: MSS-1 telemetry streamed one UTC day
// at a time (daily scalar calibration, geometry with decimation, the paper's
// selection, the latitude cut) and Swarm VirES CSV (period, decimation per
// spacecraft, selection, vector and polar scalar data), with every stage and
// criterion counted.
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include "fgmcal/euler/euler.hpp"
#include "fgmcal/invert/config.hpp"
#include "fgmcal/invert/inversion.hpp"

namespace fgmcal::invert {

struct Mss1Counts {
  euler::GeometryStats geometry;
  std::map<std::string, std::size_t> rejected;  ///< by selection criterion
  std::size_t latitude_cut = 0, used = 0, scalar_days = 0, scalar_days_usable = 0, late_packets = 0;
  std::size_t packets_rejected_by_reader = 0;
};

struct SwarmCounts {
  std::size_t records_read = 0, in_period = 0, decimated = 0;
  std::map<std::string, std::size_t> rejected;  ///< by selection criterion
  std::size_t vector_used = 0, scalar_used = 0, no_value = 0;
};

/// The observations of a run and how they were selected.
struct GatheredData {
  std::vector<Observation> obs;
  std::vector<std::array<double, 3>> start_euler_rad;  ///< closed-form angles per set
  std::vector<double> start_internal;                  ///< start_model at the epoch, to the internal degree
  std::vector<double> set_start_mjd2000;               ///< start of each set
  double from_mjd2000 = 0.0, to_mjd2000 = 0.0, epoch_mjd2000 = 0.0;
  Mss1Counts mss1;
  SwarmCounts swarm;
  std::vector<std::string> warnings;
};

GatheredData gather(const InversionConfig& c);

}  // namespace fgmcal::invert
