// Parameter series from the pipeline database, their trends and periodograms:
// one implementation behind `fgmcal trend`, `fgmcal periodogram`, the report's
// tables and figures, and the dashboard, so that all of them show the same numbers.
#pragma once

#include <string>
#include <vector>

#include "fgmcal/calib/stability.hpp"
#include "fgmcal/euler/euler.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::report {

/// Names of the series: S1..S3, b1..b3, u1..u3 (scalar, one point a usable day) and
/// alpha, beta, gamma (Euler, one point a usable segment at its middle).
const std::vector<std::string>& parameter_names();
/// Unit of a series' values ("nT", "deg" or "" for the sensitivities).
std::string unit_of(const std::string& param);

struct Series {
  std::string param;
  std::vector<double> day;                    ///< [MJD2000 UTC] the day's start, or a segment's middle
  std::vector<double> value;                  ///< in unit_of(param)
  std::vector<double> sigma;                  ///< the estimate's σ, same unit (Euler: with the along-track correlation)
  std::vector<double> t_sensor, t_electronics;  ///< [°C] daily means (scalar series only)
};

/// The usable points of one series in [from, to) (UTC dates, empty: open); throws
/// std::invalid_argument for an unknown name. `model`: the scalar parameters of
/// the daily fits ("daily") or of the B-spline curve at 12:00 UTC of each day
/// ("spline", calibration.model = spline); the Euler angles are per segment either way.
Series parameter_series(store::Store& s, const std::string& param, const std::string& from = "",
                        const std::string& to = "", const std::string& model = "daily");

/// The linear trend of a series (with the temperature correlations of a scalar one).
calib::Trend trend_of(const Series& s);

/// The Lomb–Scargle periodogram of an Euler series: periods from 2.5 mean spacings
/// (at least 2 days) to the span; needs 6 points (throws std::runtime_error otherwise).
euler::Periodogram periodogram_of(const Series& s);

}  // namespace fgmcal::report
