// Time scales: TAI as the exact base, UTC through ERFA's leap-second table.
#include "fgmcal/core/time.hpp"

#include <erfa.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <chrono>
#include <ctime>
#include <stdexcept>

namespace fgmcal::time {
namespace {

constexpr std::int64_t kSecondsPerDay = 86400;

// MJD (JD − 2400000.5) of 1958-01-01.
constexpr double kMjd1958 = 36204.0;

std::int64_t floor_div(std::int64_t a, std::int64_t b) {
  std::int64_t q = a / b;
  if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
  return q;
}

struct Date {
  int year, month, day;
};

// Calendar date of a day index counted from 1958-01-01 (day 0).
Date date_of_day(std::int64_t day_index) {
  int iy = 0, im = 0, id = 0;
  double fd = 0.0;
  if (eraJd2cal(2400000.5, kMjd1958 + static_cast<double>(day_index) + 0.5, &iy, &im, &id, &fd) != 0) {
    throw std::out_of_range("date outside ERFA's calendar range");
  }
  return {iy, im, id};
}

std::int64_t day_index_of(int year, int month, int day) {
  double djm0 = 0.0, djm = 0.0;
  if (eraCal2jd(year, month, day, &djm0, &djm) != 0) {
    throw std::invalid_argument("invalid calendar date " + std::to_string(year) + "-" +
                                std::to_string(month) + "-" + std::to_string(day));
  }
  return static_cast<std::int64_t>(std::llround(djm - kMjd1958));
}

// TAI − UTC [s] during the UTC day with this index (constant within a day after 1972).
double delta_at(std::int64_t day_index) {
  const Date d = date_of_day(day_index);
  double dat = 0.0;
  // Status +1 ("dubious year": beyond the table's assured range) is accepted:
  // the last leap second in force is the best knowledge ERFA has.
  if (eraDat(d.year, d.month, d.day, 0.5, &dat) < 0) {
    throw std::out_of_range("no leap-second data for " + std::to_string(d.year));
  }
  return dat;
}

// UTC day index and second of that day (which may reach 60.x in a leap second).
struct UtcDaySecond {
  std::int64_t day;
  double second_of_day;
  double day_length;  // 86400 or 86401 (86399 for a negative leap second)
};

UtcDaySecond split_utc(std::int64_t whole, double frac) {
  // First guess with the ΔAT of the guessed day, refined once.
  std::int64_t day = floor_div(whole - 37, kSecondsPerDay);
  for (int i = 0; i < 2; ++i) {
    const double dat = delta_at(day);
    day = floor_div(whole - static_cast<std::int64_t>(std::llround(dat)), kSecondsPerDay);
  }
  for (int guard = 0; guard < 3; ++guard) {
    const double dat = delta_at(day);
    const double length = 86400.0 + (delta_at(day + 1) - dat);
    const double sod = static_cast<double>(whole - day * kSecondsPerDay) - dat + frac;
    if (sod < 0.0) {
      --day;
    } else if (sod >= length) {
      ++day;
    } else {
      return {day, sod, length};
    }
  }
  throw std::logic_error("UTC day search did not settle");
}

}  // namespace

TaiTime TaiTime::from_seconds(std::int64_t whole, double fraction) {
  if (!std::isfinite(fraction)) throw std::invalid_argument("non-finite time fraction");
  const double f = std::floor(fraction);
  TaiTime t;
  t.whole_ = whole + static_cast<std::int64_t>(f);
  t.frac_ = fraction - f;
  if (t.frac_ >= 1.0) {  // rounding of fraction − floor(fraction)
    t.whole_ += 1;
    t.frac_ = 0.0;
  }
  return t;
}

Cuc TaiTime::to_cuc() const {
  std::int64_t whole = whole_;
  auto ticks = static_cast<std::int64_t>(std::llround(frac_ * 65536.0));
  if (ticks == 65536) {
    ticks = 0;
    ++whole;
  }
  if (whole < 0 || whole > 0xFFFFFFFFLL) throw std::out_of_range("time outside the CUC range");
  return {static_cast<std::uint32_t>(whole), static_cast<std::uint16_t>(ticks)};
}

TaiTime TaiTime::from_utc(const UtcCalendar& utc) {
  const std::int64_t day = day_index_of(utc.year, utc.month, utc.day);
  const double dat = delta_at(day);
  const double length = 86400.0 + (delta_at(day + 1) - dat);
  const double sod = utc.hour * 3600.0 + utc.minute * 60.0 + utc.second;
  if (utc.hour < 0 || utc.hour > 23 || utc.minute < 0 || utc.minute > 59 || utc.second < 0.0 ||
      sod >= length || utc.second >= 61.0) {
    throw std::invalid_argument("invalid UTC time of day (leap second only where one occurred)");
  }
  const double whole_sod = std::floor(utc.second);
  const auto whole = day * kSecondsPerDay + utc.hour * 3600 + utc.minute * 60 +
                     static_cast<std::int64_t>(whole_sod) + static_cast<std::int64_t>(std::llround(dat));
  return from_seconds(whole, utc.second - whole_sod);
}

TaiTime TaiTime::from_utc_jd(JulianDate utc) {
  double t1 = 0.0, t2 = 0.0;
  if (eraUtctai(utc.jd1, utc.jd2, &t1, &t2) < 0) throw std::invalid_argument("UTC Julian date outside ERFA's range");
  // Whole days first (exact), then the day fractions (about 10 ps rounding).
  const double d1 = std::floor(t1 - kJd1958);
  const double sec = ((t1 - kJd1958 - d1) + t2) * 86400.0;
  const double whole = std::floor(sec);
  return from_seconds(static_cast<std::int64_t>(d1) * kSecondsPerDay + static_cast<std::int64_t>(whole), sec - whole);
}

TaiTime TaiTime::from_mjd2000_utc(double mjd2000) {
  if (!std::isfinite(mjd2000)) throw std::invalid_argument("non-finite MJD2000");
  const double day_floor = std::floor(mjd2000);
  const std::int64_t day = static_cast<std::int64_t>(day_floor) +
                           static_cast<std::int64_t>(kJd2000Midnight - kJd1958);
  const double dat = delta_at(day);
  const double length = 86400.0 + (delta_at(day + 1) - dat);
  const double sod = (mjd2000 - day_floor) * length;
  const double whole_sod = std::floor(sod);
  return from_seconds(day * kSecondsPerDay + static_cast<std::int64_t>(whole_sod) +
                          static_cast<std::int64_t>(std::llround(dat)),
                      sod - whole_sod);
}

JulianDate TaiTime::tai_jd() const {
  const std::int64_t day = floor_div(whole_, kSecondsPerDay);
  const double sod = static_cast<double>(whole_ - day * kSecondsPerDay) + frac_;
  return {kJd1958 + static_cast<double>(day), sod / 86400.0};
}

JulianDate TaiTime::tt_jd() const {
  JulianDate tai = tai_jd();
  JulianDate tt;
  eraTaitt(tai.jd1, tai.jd2, &tt.jd1, &tt.jd2);
  return tt;
}

JulianDate TaiTime::utc_jd() const {
  const UtcDaySecond s = split_utc(whole_, frac_);
  // ERFA's quasi-JD: day fraction of a (possibly stretched) UTC day.
  return {kJd1958 + static_cast<double>(s.day), s.second_of_day / s.day_length};
}

JulianDate TaiTime::ut1_jd(double dut1_s) const {
  const JulianDate utc = utc_jd();
  JulianDate ut1;
  if (eraUtcut1(utc.jd1, utc.jd2, dut1_s, &ut1.jd1, &ut1.jd2) < 0) {
    throw std::out_of_range("UT1 conversion failed");
  }
  return ut1;
}

double TaiTime::tai_minus_utc() const { return delta_at(split_utc(whole_, frac_).day); }

UtcCalendar TaiTime::utc_calendar() const {
  const UtcDaySecond s = split_utc(whole_, frac_);
  const Date d = date_of_day(s.day);
  UtcCalendar c{d.year, d.month, d.day, 0, 0, 0.0};
  double sod = s.second_of_day;
  if (sod >= 86400.0) {  // only inside a leap second (day_length 86401)
    c.hour = 23;
    c.minute = 59;
    c.second = sod - 86340.0;  // 60.x inside the leap second
    return c;
  }
  const auto whole = static_cast<std::int64_t>(std::floor(sod));
  c.hour = static_cast<int>(whole / 3600);
  c.minute = static_cast<int>((whole % 3600) / 60);
  c.second = static_cast<double>(whole % 60) + (sod - static_cast<double>(whole));
  return c;
}

double TaiTime::mjd2000_utc() const {
  const UtcDaySecond s = split_utc(whole_, frac_);
  return static_cast<double>(s.day - static_cast<std::int64_t>(kJd2000Midnight - kJd1958)) +
         s.second_of_day / s.day_length;
}

std::string TaiTime::iso_utc(int decimals) const {
  if (decimals < 0 || decimals > 9) throw std::invalid_argument("iso_utc: decimals 0..9");
  // Round in TAI first so that carries propagate through minutes, days and leap seconds.
  const double scale = std::pow(10.0, decimals);
  const double rounded_frac = std::round(frac_ * scale) / scale;
  const TaiTime r = from_seconds(whole_, rounded_frac);
  const UtcCalendar c = r.utc_calendar();
  const double whole_s = std::floor(c.second + 0.5 / scale);
  const long long units = std::llround((c.second - whole_s) * scale);
  char buf[64];
  if (decimals == 0) {
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02dZ", c.year, c.month, c.day, c.hour, c.minute,
                  static_cast<int>(whole_s));
  } else {
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%0*lldZ", c.year, c.month, c.day, c.hour,
                  c.minute, static_cast<int>(whole_s), decimals, units < 0 ? 0LL : units);
  }
  return buf;
}

double TaiTime::seconds_after(const TaiTime& other) const {
  return static_cast<double>(whole_ - other.whole_) + (frac_ - other.frac_);
}

TaiTime TaiTime::plus_seconds(double dt) const {
  const double w = std::floor(dt);
  return from_seconds(whole_ + static_cast<std::int64_t>(w), frac_ + (dt - w));
}

TaiTime TaiTime::parse_iso_utc(std::string_view text) {
  const std::string original(text);
  auto fail = [&](const char* why) {
    return std::invalid_argument("invalid ISO-8601 UTC time '" + original + "': " + why);
  };
  if (!text.empty() && (text.back() == 'Z' || text.back() == 'z')) text.remove_suffix(1);
  auto take_int = [&](std::size_t pos, std::size_t len, int& out) {
    if (text.size() < pos + len) return false;
    const char* b = text.data() + pos;
    for (std::size_t i = 0; i < len; ++i) {
      if (b[i] < '0' || b[i] > '9') return false;
    }
    return std::from_chars(b, b + len, out).ec == std::errc{};
  };
  UtcCalendar c;
  if (!take_int(0, 4, c.year) || text.size() < 10 || text[4] != '-' || !take_int(5, 2, c.month) ||
      text[7] != '-' || !take_int(8, 2, c.day)) {
    throw fail("expected YYYY-MM-DD");
  }
  if (text.size() > 10) {
    if ((text[10] != 'T' && text[10] != ' ') || !take_int(11, 2, c.hour) || text.size() < 16 ||
        text[13] != ':' || !take_int(14, 2, c.minute)) {
      throw fail("expected THH:MM after the date");
    }
    if (text.size() > 16) {
      if (text[16] != ':' || text.size() < 19) throw fail("expected :SS");
      const char* b = text.data() + 17;
      const char* e = text.data() + text.size();
      for (const char* p = b; p < e; ++p) {
        if ((*p < '0' || *p > '9') && *p != '.') throw fail("bad seconds");
      }
      if (std::from_chars(b, e, c.second).ptr != e) throw fail("bad seconds");
    }
  }
  if (c.month < 1 || c.month > 12) throw fail("month out of range");
  try {
    return from_utc(c);
  } catch (const std::invalid_argument& e) {
    throw fail(e.what());
  }
}

double mjd2000_from_date(int year, int month, int day) {
  double djm0 = 0.0, djm = 0.0;
  if (eraCal2jd(year, month, day, &djm0, &djm) != 0) {
    throw std::invalid_argument("invalid calendar date");
  }
  return (djm0 + djm) - kJd2000Midnight;
}

UtcCalendar calendar_from_mjd2000(double mjd2000) {
  int iy = 0, im = 0, id = 0;
  double fd = 0.0;
  if (eraJd2cal(kJd2000Midnight, mjd2000, &iy, &im, &id, &fd) != 0) {
    throw std::out_of_range("MJD2000 outside ERFA's calendar range");
  }
  const double sod = fd * 86400.0;
  const int h = std::min(23, static_cast<int>(sod / 3600.0));
  const int m = std::min(59, static_cast<int>((sod - h * 3600.0) / 60.0));
  return {iy, im, id, h, m, sod - h * 3600.0 - m * 60.0};
}

int days_in_year(int year) {
  const bool leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
  return leap ? 366 : 365;
}

double decimal_year_calendar_from_mjd2000(double mjd2000) {
  int iy = 0, im = 0, id = 0;
  double fd = 0.0;
  if (eraJd2cal(kJd2000Midnight, mjd2000, &iy, &im, &id, &fd) != 0) {
    throw std::out_of_range("MJD2000 outside ERFA's calendar range");
  }
  const double start = mjd2000_from_date(iy, 1, 1);
  return iy + (mjd2000 - start) / days_in_year(iy);
}

double mjd2000_from_decimal_year_calendar(double decimal_year) {
  if (!std::isfinite(decimal_year)) throw std::invalid_argument("non-finite decimal year");
  const double y = std::floor(decimal_year);
  const int year = static_cast<int>(y);
  return mjd2000_from_date(year, 1, 1) + (decimal_year - y) * days_in_year(year);
}

double decimal_year_365_25_from_mjd2000(double mjd2000) { return 2000.0 + mjd2000 / 365.25; }

double mjd2000_from_decimal_year_365_25(double decimal_year) { return (decimal_year - 2000.0) * 365.25; }

std::string now_utc() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[96];
  std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  return b;
}

Mjd2000Of::Mjd2000Of(double t_from, double t_to) : t_from_(t_from) {
  // An open period (±∞, or beyond any instant the calendar holds): the exact conversion.
  if (!(std::abs(t_from) < 1e12 && std::abs(t_to) < 1e12)) return;
  m_from_ = (*this)(t_from);  // exact: plain_ is still false
  plain_ = TaiTime::from_seconds(static_cast<std::int64_t>(std::floor(t_from))).tai_minus_utc() ==
           TaiTime::from_seconds(static_cast<std::int64_t>(std::ceil(t_to))).tai_minus_utc();
}

double Mjd2000Of::operator()(double t) const {
  if (plain_) return m_from_ + (t - t_from_) / 86400.0;
  const double w = std::floor(t);
  return TaiTime::from_seconds(static_cast<std::int64_t>(w), t - w).mjd2000_utc();
}

}  // namespace fgmcal::time
