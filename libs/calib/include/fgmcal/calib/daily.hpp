// Daily scalar calibration over a dataset, the day record (the JSON the CLI
// prints and the pipeline stores: written by day_json and read back by
// parameters_by_day, nowhere else) and the stability over the days.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "fgmcal/core/progress.hpp"
#include "fgmcal/calib/pairing.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/calib/stability.hpp"

namespace fgmcal::calib {

struct DailyOptions {
  ScalarOptions scalar;
  PairingOptions pairing;
  progress::Callback progress;  ///< calibrate_days: after each day (called from one thread at a time)
  int threads = 1;              ///< calibrate_days: days in parallel on this many threads (0: every core); same results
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

/// Version of the day record's layout (records written before versioning read as 1: same keys).
inline constexpr int kDayRecordVersion = 2;
nlohmann::json day_json(const DayResult& r, const ScalarOptions& o);

/// What the rest of the system reads of a stored day record.
struct DayRecord {
  std::string date;
  bool usable = false;
  std::string reason;  ///< why not usable
  ScalarParameters parameters, sigma;
  double rms_nT = 0.0, mean_t_sensor_degC = 0.0, mean_t_electronics_degC = 0.0;
};
/// Reads a day record (any version up to kDayRecordVersion); throws naming the day and the key.
DayRecord read_day_record(const nlohmann::json& record);

/// Scalar calibration in force per UTC day (MJD2000 of the day → parameters).
using ParametersByDay = std::map<long, ScalarParameters>;
/// The parameters of the usable days of daily results.
ParametersByDay parameters_by_day(const std::vector<DayResult>& days);
/// The same from day records: an array of them, or `fgmcal calibrate-scalar --json`
/// output (its "days"). Throws naming the day and the key of a malformed record.
ParametersByDay parameters_by_day(const nlohmann::json& records);
/// Trend of every parameter over the usable days.
nlohmann::json stability_json(const std::vector<DayResult>& days, const ScalarOptions& o);

}  // namespace fgmcal::calib
