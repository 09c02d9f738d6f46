// Daily scalar calibration over a dataset, its JSON records (the form the
// CLI prints and the pipeline stores) and the stability over the days.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "fgmcal/calib/pairing.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/calib/stability.hpp"

namespace fgmcal::calib {

struct DailyOptions {
  ScalarOptions scalar;
  PairingOptions pairing;
};

struct DayResult {
  std::string date;         ///< YYYY-MM-DD (UTC)
  double day_mjd2000 = 0.0; ///< 00:00 UTC of the day
  PairingStats pairing;
  ScalarResult fit;
};

/// One fit per UTC day holding FGM data, in [from, to) when given (MJD2000 days).
std::vector<DayResult> calibrate_days(const dataset::Dataset& d, const auxdata::Preflight& pre, const DailyOptions& o,
                                      std::optional<double> from_mjd2000 = {}, std::optional<double> to_mjd2000 = {});
/// One day, for the pipeline service.
DayResult calibrate_day(const dataset::Dataset& d, const auxdata::Preflight& pre, const DailyOptions& o,
                        double day_mjd2000);

nlohmann::json day_json(const DayResult& r, const ScalarOptions& o);
/// Trend of every parameter over the usable days.
nlohmann::json stability_json(const std::vector<DayResult>& days, const ScalarOptions& o);

}  // namespace fgmcal::calib
