// Time scales of the ground segment (ICD §1).
//
// On-board time is TAI, carried as a CCSDS Unsegmented Time Code (CUC):
// whole seconds since 1958-01-01T00:00:00 TAI plus 2^-16 s units. The class
// TaiTime holds an instant exactly as whole TAI seconds since that epoch plus
// a fraction; every other scale (UTC with its leap seconds, TT, UT1) and every
// representation used in outputs (MJD2000 in UTC days, ISO-8601 UTC, decimal
// years) is derived from it through ERFA, so that leap seconds come from one
// table only.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace fgmcal::time {

/// Two-part Julian date, as ERFA takes and returns them (jd = jd1 + jd2).
struct JulianDate {
  double jd1 = 0.0;
  double jd2 = 0.0;
};

/// CCSDS CUC with 4 octets coarse and 2 octets fine time (ICD §1, §3).
struct Cuc {
  std::uint32_t coarse = 0;  //!< [s] TAI seconds since 1958-01-01T00:00:00 TAI
  std::uint16_t fine = 0;    //!< [2^-16 s]
  friend bool operator==(const Cuc&, const Cuc&) = default;
};

/// Broken-down UTC calendar time; second may be 60 inside a leap second.
struct UtcCalendar {
  int year = 2000, month = 1, day = 1, hour = 0, minute = 0;
  double second = 0.0;
};

/// An instant on TAI: whole seconds since 1958-01-01T00:00:00 TAI + fraction in [0, 1).
class TaiTime {
 public:
  constexpr TaiTime() = default;
  /// From TAI seconds since 1958-01-01 (any real value; normalised).
  static TaiTime from_seconds(std::int64_t whole, double fraction = 0.0);
  static TaiTime from_cuc(Cuc cuc) {  // exact: fine / 2^16 is in [0, 1)
    TaiTime t;
    t.whole_ = static_cast<std::int64_t>(cuc.coarse);
    t.frac_ = cuc.fine / 65536.0;
    return t;
  }
  /// From a UTC calendar time (second 60 allowed on a leap-second day).
  static TaiTime from_utc(const UtcCalendar& utc);
  /// From an ERFA two-part UTC quasi-Julian date.
  static TaiTime from_utc_jd(JulianDate utc);
  /// From MJD2000 in UTC days (days since 2000-01-01T00:00:00 UTC).
  static TaiTime from_mjd2000_utc(double mjd2000);
  /// Parses ISO-8601 UTC: YYYY-MM-DD, YYYY-MM-DDThh:mm[:ss[.fff]][Z]. Throws std::invalid_argument.
  static TaiTime parse_iso_utc(std::string_view text);

  [[nodiscard]] std::int64_t whole_seconds() const { return whole_; }
  [[nodiscard]] double fraction() const { return frac_; }
  /// Seconds since 1958-01-01 TAI as one double (about 0.5 µs resolution today).
  [[nodiscard]] double seconds_since_1958() const { return static_cast<double>(whole_) + frac_; }
  /// CUC with the fine time rounded to the nearest 2^-16 s. Throws std::out_of_range before 1958 or after 2094.
  [[nodiscard]] Cuc to_cuc() const;

  /// TAI, TT and UTC as ERFA two-part Julian dates.
  [[nodiscard]] JulianDate tai_jd() const;
  [[nodiscard]] JulianDate tt_jd() const;
  [[nodiscard]] JulianDate utc_jd() const;
  /// UT1 from UTC with dut1 = UT1 − UTC [s] (ICD §1: zero when no EOP file is configured).
  [[nodiscard]] JulianDate ut1_jd(double dut1_s) const;
  /// TAI − UTC [s] at this instant (leap seconds, ERFA's table).
  [[nodiscard]] double tai_minus_utc() const;

  [[nodiscard]] UtcCalendar utc_calendar() const;
  /// MJD2000 in UTC days, as used by CHAOS (days of 86400 s; inside a leap
  /// second the day fraction is ERFA's stretched UTC day).
  [[nodiscard]] double mjd2000_utc() const;
  /// ISO-8601 UTC with `decimals` digits of the second, e.g. 2016-12-31T23:59:60.500Z.
  [[nodiscard]] std::string iso_utc(int decimals = 3) const;

  /// Difference in SI seconds (this − other).
  [[nodiscard]] double seconds_after(const TaiTime& other) const;
  [[nodiscard]] TaiTime plus_seconds(double dt) const;

  friend bool operator==(const TaiTime&, const TaiTime&) = default;
  friend auto operator<=>(const TaiTime&, const TaiTime&) = default;

 private:
  std::int64_t whole_ = 0;
  double frac_ = 0.0;
};

/// JD of 1958-01-01T00:00:00 (the CCSDS epoch) and of 2000-01-01T00:00:00.
inline constexpr double kJd1958 = 2436204.5;
inline constexpr double kJd2000Midnight = 2451544.5;
inline constexpr double kTtMinusTai = 32.184;  //!< [s]

// ---- Decimal years ------------------------------------------------------
// Two conventions are in use and each is named where it is used:
//  * calendar-year: year + (time since 1 Jan 00:00 UTC) / (length of that
//    calendar year: 365 or 366 days) — IGRF, WMM, eoxmagmod;
//  * 365.25-day: 2000 + MJD2000 / 365.25 — ChaosMagPy's default for CHAOS.
double decimal_year_calendar_from_mjd2000(double mjd2000);
double mjd2000_from_decimal_year_calendar(double decimal_year);
double decimal_year_365_25_from_mjd2000(double mjd2000);
double mjd2000_from_decimal_year_365_25(double decimal_year);

/// Calendar date (and time of day, in days of 86400 s) of an MJD2000.
UtcCalendar calendar_from_mjd2000(double mjd2000);
/// MJD2000 of 00:00 UTC on a calendar date (proleptic Gregorian).
double mjd2000_from_date(int year, int month, int day);
/// Days in a calendar year (365 or 366).
int days_in_year(int year);

/// The system clock now, as ISO-8601 UTC with milliseconds (for "computed at"
/// stamps and message headers; never for deciding what to compute).
std::string now_utc();

/// MJD2000 (UTC) of TAI tags in [t_from, t_to] (s since 1958): the first tag's plus the
/// elapsed seconds / 86 400 when no leap second falls in the period (the common case: no
/// calendar work per sample; it differs from the exact conversion by rounding only, below
/// 1e-11 day), the exact conversion otherwise.
class Mjd2000Of {
 public:
  Mjd2000Of(double t_from, double t_to);
  [[nodiscard]] double operator()(double t) const;

 private:
  double t_from_ = 0.0, m_from_ = 0.0;
  bool plain_ = false;
};

}  // namespace fgmcal::time
