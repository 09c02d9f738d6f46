// Geomagnetic indices in their providers' native formats (ICD §4):
//  * Kp: GFZ three-hourly (`Kp_ap_since_1932.txt`: YYYY MM DD hh.h hh._m days
//    days_m Kp ap D) and daily-row (`Kp_ap_Ap_SN_F107_since_1932.txt`) files,
//    told apart by their data lines; −1 is missing.
//  * Dst: Kyoto WDC fixed-width 120-column lines; 9999 is missing, values may
//    touch; the value of hour h is the mean over [h, h+1) UT.
//  * IMF By (GSM): OMNI2 hourly rows, word 16; 999.9 is missing.
// Formats are recognised by content, never by file name. Where files
// overlap, the later version wins: the WDC version digit, then the newer
// file (modification time, then load order).
//
// Time keys are MJD2000 (UTC days). Missing values are NaN.
#pragma once

#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

namespace fgmcal::auxdata {

enum class IndexFormat { gfz_kp_3hourly, gfz_kp_daily, wdc_dst, omni2, unknown };
const char* format_name(IndexFormat f);

class IndexFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// What reading one file gave.
struct IndexLoadReport {
  std::string path;
  IndexFormat format = IndexFormat::unknown;
  std::size_t values = 0;             ///< values stored (missing ones included)
  std::vector<std::string> problems;  ///< "file:line: what" for the first kMaxListed bad lines (skipped)
  std::size_t problems_not_listed = 0;  ///< bad lines beyond those (skipped, counted)
  static constexpr std::size_t kMaxListed = 100;  ///< a file of bad lines costs no more than its size
  [[nodiscard]] std::size_t problem_count() const {
    return problems.size() - (problems_not_listed > 0 ? 1 : 0) + problems_not_listed;
  }
  void problem(std::string what) {
    if (problems.size() < kMaxListed) {
      problems.push_back(std::move(what));
    } else if (++problems_not_listed == 1) {
      problems.emplace_back("... further bad lines are counted, not listed");
    }
  }
};

inline constexpr double kMissing = std::numeric_limits<double>::quiet_NaN();

class GeomagneticIndices {
 public:
  /// Reads one file, recognising its format. Bad lines are skipped and
  /// reported; a file in no known format throws IndexFileError.
  IndexLoadReport add_file(const std::string& path);
  /// Every regular file of a folder (sorted by name); files in no known
  /// format are reported in the result and skipped.
  std::vector<IndexLoadReport> add_folder(const std::string& dir);

  /// Set values directly (simulator, tests). `version` orders overlapping values.
  void set_kp(double interval_start_mjd2000, double kp, int version = 0);
  void set_dst(double hour_start_mjd2000, double dst_nT, int version = 0);
  void set_imf_by(double hour_start_mjd2000, double by_nT, int version = 0);

  /// Kp of the three-hour interval holding t.
  [[nodiscard]] double kp(double mjd2000) const;
  /// Dst of the hour holding t (the hourly mean).
  [[nodiscard]] double dst_hourly(double mjd2000) const;
  /// Dst at t, linear between hour centres (the hourly means' times of validity).
  [[nodiscard]] double dst(double mjd2000) const;
  /// dDst/dt [nT/h] at t: difference of the hourly values of the hour holding t and the one before.
  [[nodiscard]] double ddst_dt(double mjd2000) const;
  /// IMF By (GSM) of the hour holding t.
  [[nodiscard]] double imf_by(double mjd2000) const;

  [[nodiscard]] std::size_t kp_count() const { return kp_.size(); }
  [[nodiscard]] std::size_t dst_count() const { return dst_.size(); }
  [[nodiscard]] std::size_t by_count() const { return by_.size(); }

  /// Index keys: three-hour or one-hour intervals since MJD2000 0.
  static std::int64_t kp_key(double mjd2000);
  static std::int64_t hour_key(double mjd2000);

  // Writers in the providers' formats (the simulator's outputs).
  /// GFZ three-hourly Kp/ap lines for the whole days [first_day, first_day + days).
  void write_kp_gfz_3hourly(const std::string& path, double first_day_mjd2000, int days) const;
  /// Kyoto WDC Dst lines for one month (version digit `version`, "RR" real-time flag when requested).
  void write_dst_wdc(const std::string& path, int year, int month, int version = 0, bool realtime = false) const;
  /// OMNI2 hourly rows for the hours [first_hour, first_hour + hours) with By (and Kp, Dst) filled.
  void write_omni2(const std::string& path, double first_hour_mjd2000, int hours) const;

 private:
  struct Entry {
    double value;
    int version;
    double file_time;
    std::uint64_t order;
  };
  using Table = std::unordered_map<std::int64_t, Entry>;
  void put(Table& t, std::int64_t key, double value, int version, double file_time);
  static double get(const Table& t, std::int64_t key);

  IndexLoadReport read_gfz(const std::string& path, const std::vector<std::string>& lines, double file_time);
  IndexLoadReport read_wdc(const std::string& path, const std::vector<std::string>& lines, double file_time);
  IndexLoadReport read_omni2(const std::string& path, const std::vector<std::string>& lines, double file_time);

  Table kp_, dst_, by_;
  std::uint64_t order_ = 0;
};

/// Kp → ap (the standard conversion table); Kp in thirds (0, 0.333, …, 9).
int ap_from_kp(double kp);

}  // namespace fgmcal::auxdata
