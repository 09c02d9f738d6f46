// UTC dates of the pipeline's units (days), internal to fgmcal::pipeline.
#pragma once

#include <string>

#include "fgmcal/core/time.hpp"
#include "fgmcal/dataset/dataset.hpp"

namespace fgmcal::pipeline::dates {

/// The UTC date (YYYY-MM-DD) of a TAI instant [s since 1958].
inline std::string of_tai(double t) { return dataset::utc_date(t); }
/// 00:00 UTC of a date, as TAI seconds since 1958.
inline double tai(const std::string& date) { return time::TaiTime::parse_iso_utc(date).seconds_since_1958(); }
/// The next UTC date.
inline std::string next(const std::string& date) { return of_tai(tai(date) + 86400.0 + 1.0); }
/// The date of an MJD2000 (UTC) day.
inline std::string of_mjd2000(double d) { return of_tai(time::TaiTime::from_mjd2000_utc(d).seconds_since_1958() + 1.0); }

/// The UTC date of TAI instants that mostly fall on one day (a stream of packets): the
/// calendar conversion once per day, not once per packet.
class DateOf {
 public:
  const std::string& operator()(double t) {
    if (!(t >= lo_ && t < hi_)) {
      date_ = of_tai(t);
      lo_ = tai(date_);
      hi_ = tai(next(date_));  // the next 00:00 UTC: a day with a leap second lasts 86 401 s
    }
    return date_;
  }

 private:
  std::string date_;
  double lo_ = 1.0, hi_ = 0.0;  // empty
};

}  // namespace fgmcal::pipeline::dates
