// `fgmcal field` and `fgmcal spectrum` run as a user runs them.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include "../support/csv.hpp"
#include "../support/process.hpp"

using fgmcal::test::shared_data;

namespace {
using fgmcal::test::RunResult;
RunResult run(const std::string& args) { return fgmcal::test::run_command(fgmcal::test::fgmcal_bin() + " " + args); }

std::string write(const std::string& name, const std::string& content) {
  const auto dir = std::filesystem::temp_directory_path() / "fgmcal-test-cli";
  std::filesystem::create_directories(dir);
  std::ofstream(dir / name) << content;
  return (dir / name).string();
}
}  // namespace

TEST(CliField, GeocentricPointsAgainstPyIgrf) {
  // Two rows of the pyIGRF IGRF-14 table: 1990, colat 55, lon 30, r 6600; 2020, colat 15, lon 90, r 6700.
  const auto pts = write("igrf.csv", "decimal_year,lat_deg,lon_deg,r_km\n1990,35,30,6600\n2020,75,90,6700\n");
  const RunResult r = run("field --model " + shared_data("models/IGRF14.shc") + " --points " + pts);
  ASSERT_EQ(r.status, 0) << r.out;
  const auto lines = fgmcal::test::split(r.out, '\n');
  ASSERT_GE(lines.size(), 3u);
  EXPECT_EQ(lines[0], "decimal_year,lat_deg,lon_deg,r_km,B_N,B_E,B_C");
  const auto f1 = fgmcal::test::split(lines[1], ',');
  EXPECT_NEAR(std::stod(f1[4]), 25224.81, 0.011);
  EXPECT_NEAR(std::stod(f1[5]), 1058.25, 0.011);
  EXPECT_NEAR(std::stod(f1[6]), 30965.61, 0.011);
  const auto f2 = fgmcal::test::split(lines[2], ',');
  EXPECT_NEAR(std::stod(f2[6]), 50833.13, 0.011);
}

TEST(CliField, GeodeticPointsAgainstWmm) {
  // WMM2025 table: 2025.0, h = 100 km, lat 80, lon 0: X 6216.0, Y 92.4, Z 52598.8 (0.1 nT rounding).
  const auto pts = write("wmm.csv", "time_utc,lat_deg,lon_deg,height_km\n2025-01-01T00:00:00Z,80,0,100\n");
  const RunResult r = run("field --geodetic --model " + shared_data("models/WMM2025.COF") + " --points " + pts);
  ASSERT_EQ(r.status, 0) << r.out;
  const auto f = fgmcal::test::split(fgmcal::test::split(r.out, '\n')[1], ',');
  EXPECT_NEAR(std::stod(f[4]), 6216.0, 0.1);
  EXPECT_NEAR(std::stod(f[5]), 92.4, 0.1);
  EXPECT_NEAR(std::stod(f[6]), 52598.8, 0.1);
}

TEST(CliField, SumsModelsAndTruncates) {
  const auto pts = write("sum.csv", "mjd2000,lat_deg,lon_deg,r_km\n8706.21734,5.15028198,160.9760841,6794.862399\n");
  const std::string models = shared_data("models/CHAOS-7.18_core.shc") + "," + shared_data("models/CHAOS-7_static.shc");
  const RunResult sum = run("field --model " + models + " --nmax 110 --points " + pts);
  const RunResult core = run("field --model " + shared_data("models/CHAOS-7.18_core.shc") + " --points " + pts);
  const RunResult stat = run("field --model " + shared_data("models/CHAOS-7_static.shc") + " --nmax 110 --points " + pts);
  ASSERT_EQ(sum.status, 0) << sum.out;
  ASSERT_EQ(core.status, 0) << core.out;
  ASSERT_EQ(stat.status, 0) << stat.out;
  auto row = [](const RunResult& r) { return fgmcal::test::split(fgmcal::test::split(r.out, '\n')[1], ','); };
  // ChaosMagPy table row 1, core only: B_θ = −28469.937108 → B_N = 28469.937108 (0.02 nT).
  EXPECT_NEAR(std::stod(row(core)[4]), 28469.937108, 0.02);
  for (int k = 4; k < 7; ++k) {
    // Printed with 6 decimals: the sum agrees with the parts to 2e-6 nT.
    EXPECT_NEAR(std::stod(row(sum)[k]), std::stod(row(core)[k]) + std::stod(row(stat)[k]), 2e-6);
  }
  EXPECT_GT(std::abs(std::stod(row(stat)[4])), 0.01);  // the lithospheric part is really there
}

TEST(CliField, BadInputNamesTheLine) {
  const auto pts = write("bad.csv", "mjd2000,lat_deg,lon_deg,r_km\n8000,10,20,6800\n8000,abc,20,6800\n");
  const RunResult r = run("field --model " + shared_data("models/IGRF14.shc") + " --points " + pts);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.out.find("bad.csv:3"), std::string::npos) << r.out;
  const auto hdr = write("hdr.csv", "when,lat_deg,lon_deg,r_km\n");
  const RunResult h = run("field --model " + shared_data("models/IGRF14.shc") + " --points " + hdr);
  EXPECT_NE(h.status, 0);
  EXPECT_NE(h.out.find("hdr.csv:1"), std::string::npos) << h.out;
}

TEST(CliSpectrum, DipoleTermOfIgrf) {
  const RunResult r = run("spectrum --model " + shared_data("models/IGRF14.shc") + " --time 2020-01-01");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto lines = fgmcal::test::split(r.out, '\n');
  EXPECT_EQ(lines[0], "n,R_n");
  ASSERT_EQ(lines.size(), 14u);
  // IGRF-14's DGRF-2020: g10 = −29403.41, g11 = −1451.37, h11 = 4653.35 → R_1 = 2·Σ² at r = a.
  const double r1 = 2.0 * (29403.41 * 29403.41 + 1451.37 * 1451.37 + 4653.35 * 4653.35);
  EXPECT_NEAR(std::stod(fgmcal::test::split(lines[1], ',')[1]) / r1, 1.0, 1e-6);
}
