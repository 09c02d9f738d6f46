// Stability of a daily parameter series (Table 1 and Figure 1 of the source
// paper): mean, linear trend with its σ, scatter about the trend, and the
// correlation with the daily mean sensor and electronics temperatures.
#pragma once

#include <span>
#include <vector>

namespace fgmcal::calib {

struct Trend {
  std::size_t n = 0;
  double mean = 0.0;
  double slope_per_day = 0.0;
  double slope_sigma = 0.0;      ///< from the scatter about the trend
  double std_about_trend = 0.0;  ///< residual standard deviation (n − 2 degrees of freedom)
  double corr_t_sensor = 0.0;    ///< Pearson correlation of the values with the daily mean temperatures
  double corr_t_electronics = 0.0;
};

/// Pearson's correlation of two series of one length (0 with fewer than 3 points).
double pearson(const std::vector<double>& a, const std::vector<double>& b);

/// `day` in days (any origin); NaN values are skipped.
Trend trend(std::span<const double> day, std::span<const double> values, std::span<const double> t_sensor = {},
            std::span<const double> t_electronics = {});

}  // namespace fgmcal::calib
