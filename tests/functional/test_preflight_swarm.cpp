// The pre-flight file (ICD §6) and the Swarm VirES CSV (ICD §4).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../support/csv.hpp"
#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/auxdata/swarm.hpp"
#include "fgmcal/core/time.hpp"

using namespace fgmcal::auxdata;
using fgmcal::test::shared_data;

namespace {
std::string write(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::temp_directory_path() / ("fgmcal-test-" + name);
  std::ofstream(p) << text;
  return p.string();
}

nlohmann::json icd_example() {
  // The example of ICD §6 with all three axes filled in.
  nlohmann::json axis = {{"sensitivity", 1.0},        {"offset_nT", 0.0},
                         {"ks_sensor_per_degC", 0.0}, {"ks_electronics_per_degC", 0.0},
                         {"ko_sensor_nT_per_degC", 0.0}, {"ko_electronics_nT_per_degC", 0.0}};
  return {{"format", "fgm-preflight-calibration/1"},
          {"instrument", "MSS-1A FGM"},
          {"reference_temperature_sensor_degC", 20.0},
          {"reference_temperature_electronics_degC", 20.0},
          {"axes", {axis, axis, axis}},
          {"vfm_euler_deg", {0.0, 0.0, 0.0}}};
}
std::string error_of(const nlohmann::json& j) {
  try {
    Preflight::read(write("pf.json", j.dump()));
  } catch (const PreflightError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Preflight, StrictKeys) {
  EXPECT_EQ(error_of(icd_example()), "");
  auto extra = icd_example();
  extra["comment"] = "x";
  EXPECT_NE(error_of(extra).find("unknown key 'comment'"), std::string::npos);
  auto missing = icd_example();
  missing["axes"][1].erase("ko_sensor_nT_per_degC");
  EXPECT_NE(error_of(missing).find("axes[1]: missing key 'ko_sensor_nT_per_degC'"), std::string::npos) << error_of(missing);
  auto fmt = icd_example();
  fmt["format"] = "fgm-preflight-calibration/2";
  EXPECT_NE(error_of(fmt).find("'format'"), std::string::npos);
  auto two_axes = icd_example();
  two_axes["axes"].erase(2);
  EXPECT_NE(error_of(two_axes).find("'axes'"), std::string::npos);
  EXPECT_NE(error_of(nlohmann::json::array()).find("expected a JSON object"), std::string::npos);
}

TEST(Preflight, ApplicationFollowsIcdSection6) {
  Preflight p;
  p.axes[0] = {1.001, 5.0, 2e-5, 1e-5, 0.04, -0.02};
  const double ts = 25.0, te = 18.0;  // Ts − Ts0 = 5, Te − Te0 = −2
  const double s = 1.001 + 2e-5 * 5 + 1e-5 * -2, o = 5.0 + 0.04 * 5 + -0.02 * -2;
  const auto f = p.apply({1000.0, 0.0, 0.0}, ts, te);
  EXPECT_DOUBLE_EQ(f[0], (1000.0 - o) / s);
  const auto back = p.unapply(f, ts, te);
  EXPECT_NEAR(back[0], 1000.0, 1e-10);
  // Writing and reading give the same document.
  const std::string path = write("pf-roundtrip.json", "");
  p.write(path);
  EXPECT_EQ(Preflight::read(path).to_json(), p.to_json());
}

TEST(Swarm, RealViresSample) {
  const auto r = read_vires_csv(shared_data("swarm/SW_MAGA_LR_1B_20160101_0028-0059_vires.csv"));
  ASSERT_EQ(r.size(), 192u);
  EXPECT_EQ(r[0].spacecraft, "A");
  EXPECT_DOUBLE_EQ(r[0].latitude_deg, 0.1976098);
  EXPECT_DOUBLE_EQ(r[0].radius_m, 6828390.61);
  EXPECT_DOUBLE_EQ(r[0].b_nec_nT[2], 7001.0706);
  EXPECT_NEAR(r[1].mjd2000 - r[0].mjd2000, 10.0 / 86400.0, 1e-9);
  EXPECT_NEAR(r[0].mjd2000, 5844.0 + (28 * 60) / 86400.0, 1e-9);  // 2016-01-01T00:28:00Z
  // |B_NEC| and F agree to the instrument's level (tens of pT) in a real L1b file.
  const auto& x = r[0];
  EXPECT_NEAR(std::hypot(x.b_nec_nT[0], x.b_nec_nT[1], x.b_nec_nT[2]), x.f_nT, 1.0);
}

TEST(Swarm, BadRowsNameTheLine) {
  const std::string p = write("swarm-bad.csv",
                              "Spacecraft,Timestamp,Latitude,Longitude,Radius,F,B_NEC,Extra\n"
                              "A,2016-01-01T00:28:00Z,0.1,-102.6,6828390.6,24630.6,{1;2;3},x\n"
                              "A,2016-01-01T00:28:10Z,0.8,-102.6,6828288.8,24808.1,{1;2},x\n");
  try {
    read_vires_csv(p);
    FAIL() << "no error";
  } catch (const SwarmFileError& e) {
    EXPECT_NE(std::string(e.what()).find("swarm-bad.csv:3:"), std::string::npos) << e.what();
  }
}
