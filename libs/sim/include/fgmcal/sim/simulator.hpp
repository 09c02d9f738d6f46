// The mission simulator: a whole MSS-1A mission in the formats of the ICD,
// with the truth beside it.
//
// Output folder layout:
//   telemetry/MSS1A_TM_YYYYMMDD.bin  one file per UTC day, all six APIDs
//   indices/                         Kp (GFZ three-hourly), Dst (WDC, per month), OMNI2 (per year)
//   preflight.json                   the pre-flight file (ICD §6)
//   swarm/SW_SIM_<sc>_YYYYMMDD.csv   VirES CSV of a Swarm-like polar satellite
//   scenario.json                    the scenario in force (defaults + overrides)
//   truth.json                       parameters per day, angles, couplings, faults, …
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "fgmcal/sim/scenario.hpp"

namespace fgmcal::sim {

struct SimulationRequest {
  std::string start_date;  ///< YYYY-MM-DD (UTC)
  int days = 1;
  std::string out_dir;
  std::uint64_t seed = 1;
  double rate_hz = 1.0;   ///< FGM rate; the other APIDs at min(rate, 1 Hz)
  Scenario scenario;
  std::string model_dir;  ///< folder holding the scenario's model files
};

struct SimulationSummary {
  int days = 0;
  std::uint64_t packets = 0;
  std::uint64_t bytes = 0;
  std::uint64_t faults = 0;
  std::uint64_t swarm_records = 0;
};

/// Runs the simulation; `progress(day_done, days)` after each day. Throws on
/// bad requests (dates, rates, models outside their validity) with a message.
SimulationSummary simulate(const SimulationRequest& request, const std::function<void(int, int)>& progress = {});

}  // namespace fgmcal::sim
