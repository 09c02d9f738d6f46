// Earth orientation parameters (ICD §1): UT1 − UTC and polar motion.
//
// Read from the IERS "finals2000A" fixed-column files (finals2000A.all,
// finals2000A.data, finals.daily); values are linearly interpolated between
// the daily rows. Without a table every value is zero, as ICD §1 prescribes.
#pragma once

#include <string>
#include <vector>

namespace fgmcal::time {

struct EopValue {
  double dut1_s = 0.0;   //!< [s] UT1 − UTC
  double xp_rad = 0.0;   //!< [rad] polar motion x
  double yp_rad = 0.0;   //!< [rad] polar motion y
};

class EopTable {
 public:
  EopTable() = default;  ///< Empty table: every value zero.
  /// Reads an IERS finals2000A file. Throws std::runtime_error naming the file and line.
  static EopTable read_finals2000a(const std::string& path);

  struct Row {
    double mjd;  //!< [d] MJD (UTC) of 00:00 of the row's day
    EopValue value;
  };
  static EopTable from_rows(std::vector<Row> rows);

  /// Value at a UTC MJD (JD − 2400000.5). Outside the table: the nearest end
  /// row (IERS predictions should be in the file if the future is needed).
  [[nodiscard]] EopValue at_mjd_utc(double mjd) const;
  [[nodiscard]] bool empty() const { return rows_.empty(); }
  [[nodiscard]] std::size_t size() const { return rows_.size(); }

 private:
  std::vector<Row> rows_;
};

}  // namespace fgmcal::time
