// IERS finals2000A reader and interpolation.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "fgmcal/core/eop.hpp"
#include "fgmcal/core/frames.hpp"

using fgmcal::time::EopTable;

namespace {
// One row in the fixed columns of finals2000A: MJD 8-15, x 19-27, y 38-46, UT1−UTC 59-68.
std::string row(int yy, int mm, int dd, double mjd, double x, double y, double dut1) {
  char b[128];
  std::snprintf(b, sizeof b, "%2d%2d%2d %8.2f I %9.6f%9.6f %9.6f%9.6f  I%10.7f", yy, mm, dd, mjd, x, 0.000091, y, 0.000091, dut1);
  return b;
}
std::string write(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::temp_directory_path() / name;
  std::ofstream(p) << text;
  return p.string();
}
}  // namespace

TEST(Eop, ReadsAndInterpolatesAcrossALeapSecond) {
  const std::string path = write("finals-test.data", row(16, 12, 30, 57752.0, 0.0800, 0.2500, -0.3900) + "\n" +
                                                         row(16, 12, 31, 57753.0, 0.0810, 0.2520, -0.4000) + "\n" +
                                                         row(17, 1, 1, 57754.0, 0.0820, 0.2540, 0.5900) + "\n" +
                                                         "17 1 2 57755.00                                   \n");
  const EopTable t = EopTable::read_finals2000a(path);
  ASSERT_EQ(t.size(), 3u);  // the row without values (beyond the predictions) is not used
  const double arcsec = fgmcal::frames::kDegToRad / 3600.0;
  const auto a = t.at_mjd_utc(57752.5);
  EXPECT_NEAR(a.dut1_s, -0.395, 1e-12);
  EXPECT_NEAR(a.xp_rad, 0.0805 * arcsec, 1e-15);
  EXPECT_NEAR(a.yp_rad, 0.2510 * arcsec, 1e-15);
  // Over the leap second at the end of 2016-12-31 UT1 − UTC jumps by +1 s; within the
  // day it follows the continuous −0.010 s/day trend.
  EXPECT_NEAR(t.at_mjd_utc(57753.5).dut1_s, -0.405, 1e-12);
  EXPECT_NEAR(t.at_mjd_utc(57754.0).dut1_s, 0.59, 1e-12);
  // Outside the table: the end values.
  EXPECT_NEAR(t.at_mjd_utc(58000.0).dut1_s, 0.59, 1e-12);
  EXPECT_EQ(EopTable().at_mjd_utc(57000.0).dut1_s, 0.0);  // no table: zero (ICD §1)
}

TEST(Eop, MalformedRowNamesTheLine) {
  const std::string path = write("finals-bad.data", row(16, 12, 30, 57752.0, 0.08, 0.25, -0.39) + "\n" +
                                                        "16123x 5775x.00 I  0.080000 0.000091  0.250000 0.000091  I-0.3900000\n");
  try {
    EopTable::read_finals2000a(path);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("finals-bad.data:2:"), std::string::npos) << e.what();
  }
}
