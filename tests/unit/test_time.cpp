// Time scales: CUC, TAI, UTC with leap seconds, TT, MJD2000, decimal years.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fgmcal/core/time.hpp"

using namespace fgmcal::time;

TEST(Time, CucRoundTripIsExact) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::uint32_t> coarse(0, 0xFFFFFFFFu);
  std::uniform_int_distribution<int> fine(0, 65535);
  for (int i = 0; i < 10000; ++i) {
    const Cuc c{coarse(rng), static_cast<std::uint16_t>(fine(rng))};
    EXPECT_EQ(TaiTime::from_cuc(c).to_cuc(), c);
  }
}

TEST(Time, KnownInstantJ2000) {
  // 2000-01-01T12:00:00 UTC: 15340 days after 1958-01-01, TAI − UTC = 32 s.
  const TaiTime t = TaiTime::parse_iso_utc("2000-01-01T12:00:00Z");
  EXPECT_EQ(t.whole_seconds(), 15340LL * 86400 + 43200 + 32);
  EXPECT_EQ(t.fraction(), 0.0);
  EXPECT_DOUBLE_EQ(t.tai_minus_utc(), 32.0);
  const JulianDate tt = t.tt_jd();
  // TT = UTC + 32 s + 32.184 s; two-part JD keeps ~1e-11 d (1 µs) easily.
  EXPECT_NEAR((tt.jd1 - 2451545.0) + tt.jd2, 64.184 / 86400.0, 1e-12);
  EXPECT_DOUBLE_EQ(t.mjd2000_utc(), 0.5);
}

TEST(Time, LeapSecondEndOf2016) {
  const TaiTime in_leap = TaiTime::parse_iso_utc("2016-12-31T23:59:60.5");
  const TaiTime after = TaiTime::parse_iso_utc("2017-01-01T00:00:00.5");
  const TaiTime before = TaiTime::parse_iso_utc("2016-12-31T23:59:59.5");
  EXPECT_DOUBLE_EQ(after.seconds_after(in_leap), 1.0);
  EXPECT_DOUBLE_EQ(in_leap.seconds_after(before), 1.0);
  EXPECT_DOUBLE_EQ(before.tai_minus_utc(), 36.0);
  EXPECT_DOUBLE_EQ(in_leap.tai_minus_utc(), 36.0);
  EXPECT_DOUBLE_EQ(after.tai_minus_utc(), 37.0);
  EXPECT_EQ(in_leap.iso_utc(3), "2016-12-31T23:59:60.500Z");
  EXPECT_EQ(before.plus_seconds(1.0).iso_utc(1), "2016-12-31T23:59:60.5Z");
  EXPECT_EQ(in_leap.plus_seconds(1.0).iso_utc(1), "2017-01-01T00:00:00.5Z");
  const UtcCalendar c = in_leap.utc_calendar();
  EXPECT_EQ(c.hour, 23);
  EXPECT_EQ(c.minute, 59);
  EXPECT_DOUBLE_EQ(c.second, 60.5);
  // ERFA's quasi-JD round trip through the stretched day.
  EXPECT_EQ(TaiTime::from_utc_jd(in_leap.utc_jd()).iso_utc(6), "2016-12-31T23:59:60.500000Z");
}

TEST(Time, RejectsInvalidUtc) {
  EXPECT_THROW(TaiTime::parse_iso_utc("2023-13-01"), std::invalid_argument);
  EXPECT_THROW(TaiTime::parse_iso_utc("2023-02-30"), std::invalid_argument);
  EXPECT_THROW(TaiTime::parse_iso_utc("2023-01-01T25:00"), std::invalid_argument);
  EXPECT_THROW(TaiTime::parse_iso_utc("2017-12-31T23:59:60"), std::invalid_argument);  // no leap second then
  EXPECT_THROW(TaiTime::parse_iso_utc("20230101"), std::invalid_argument);
  EXPECT_THROW(TaiTime::parse_iso_utc("2023-01-01T10:00:0x"), std::invalid_argument);
}

TEST(Time, IsoRoundTripAndRounding) {
  const TaiTime t = TaiTime::parse_iso_utc("2023-11-20T13:45:09.123456");
  EXPECT_EQ(t.iso_utc(6), "2023-11-20T13:45:09.123456Z");
  EXPECT_EQ(t.iso_utc(0), "2023-11-20T13:45:09Z");
  EXPECT_EQ(TaiTime::parse_iso_utc("2023-11-20T23:59:59.9996").iso_utc(3), "2023-11-21T00:00:00.000Z");
  EXPECT_EQ(TaiTime::parse_iso_utc("2024-02-29").iso_utc(0), "2024-02-29T00:00:00Z");
}

TEST(Time, Mjd2000RoundTrip) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> d(-3000.0, 12000.0);
  for (int i = 0; i < 2000; ++i) {
    const double m = d(rng);
    // 1e-9 d = 86 µs would be far too loose; the two-part path keeps ~1e-11 d.
    EXPECT_NEAR(TaiTime::from_mjd2000_utc(m).mjd2000_utc(), m, 1e-10);
  }
}

// MJD2000 of many tags from one conversion plus elapsed seconds, against the exact conversion
// of each tag: over a two-day period without a leap second, and across the one at the end of
// 2016 (where the offset changes and the exact path must be taken).
TEST(Time, Mjd2000OfAPeriodEqualsTheExactConversion) {
  for (const char* start : {"2023-11-20T00:00:00", "2016-12-31T00:00:00"}) {
    const double t0 = TaiTime::parse_iso_utc(start).seconds_since_1958();
    const double t1 = t0 + 2 * 86400.0;
    const Mjd2000Of mjd(t0, t1);
    double worst = 0.0;
    for (double t = t0; t < t1; t += 0.37) {  // sub-second tags
      const double w = std::floor(t);
      worst = std::max(worst, std::abs(mjd(t) - TaiTime::from_seconds(static_cast<std::int64_t>(w), t - w).mjd2000_utc()));
    }
    // Rounding only: 1e-11 d is 0.9 µs, far below the 1 ms a tag's time shift is estimated to
    // and the hour over which the indices change; a missed leap second would be 1 s = 1.2e-5 d.
    EXPECT_LT(worst, 1e-11) << start;
  }
  // An open period falls back to the exact conversion.
  const Mjd2000Of open(-INFINITY, INFINITY);
  EXPECT_DOUBLE_EQ(open(TaiTime::parse_iso_utc("2017-01-01T00:00:00").seconds_since_1958()), 6210.0);
}

TEST(Time, DecimalYearConventions) {
  // 2024 is a leap year: mid-year (calendar) is 183 days after 2024-01-01 (MJD2000 8766).
  EXPECT_DOUBLE_EQ(mjd2000_from_date(2024, 1, 1), 8766.0);
  EXPECT_DOUBLE_EQ(mjd2000_from_decimal_year_calendar(2024.5), 8766.0 + 183.0);
  EXPECT_DOUBLE_EQ(decimal_year_calendar_from_mjd2000(8766.0 + 183.0), 2024.5);
  EXPECT_DOUBLE_EQ(decimal_year_365_25_from_mjd2000(8766.0), 2024.0);
  EXPECT_DOUBLE_EQ(mjd2000_from_decimal_year_365_25(2024.5), 8766.0 + 182.625);
  EXPECT_EQ(days_in_year(1900), 365);
  EXPECT_EQ(days_in_year(2000), 366);
}

TEST(Time, TtAndUt1) {
  const TaiTime t = TaiTime::parse_iso_utc("2024-03-01T00:00:00");
  const JulianDate tt = t.tt_jd();
  EXPECT_NEAR((tt.jd1 - 2460370.5) + tt.jd2, 69.184 / 86400.0, 1e-12);
  const JulianDate ut1 = t.ut1_jd(-0.25);
  EXPECT_NEAR((ut1.jd1 - 2460370.5) + ut1.jd2, -0.25 / 86400.0, 1e-12);
}
