// `fgmcal calibrate-scalar` and `fgmcal estimate-euler` run as a user runs
// them on the simulator's output: the JSON keys of the issues, and the two
// commands agreeing with each other through --scalar.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <algorithm>
#include <nlohmann/json.hpp>

#include "../support/process.hpp"
#include "../support/sim.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/spline/euler_spline.hpp"
#include "fgmcal/store/store.hpp"

using nlohmann::json;
using namespace fgmcal;

namespace {
std::pair<int, std::string> run(const std::string& cmd) {
  const auto r = fgmcal::test::run_command(cmd, false);
  return {r.status, r.out};
}
}  // namespace

TEST(CliScalarEuler, JsonOutputsOnASimulatedPass) {
  json sc;
  sc["swarm"] = {{"enabled", false}};
  const auto dir = fgmcal::test::run_sim("cli-se", 2, 0.2, 77, sc);
  const std::string bin = std::string(FGMCAL_BIN_DIR) + "/fgmcal";
  const std::string tm = (dir / "telemetry").string(), pf = (dir / "preflight.json").string();
  const auto [s1, o1] = run(bin + " calibrate-scalar --telemetry " + tm + " --preflight " + pf + " --json");
  ASSERT_EQ(s1, 0);
  const json cs = json::parse(o1);
  ASSERT_EQ(cs["days"].size(), 2u);
  for (const char* k : {"date", "n_used", "n_rejected", "n_unpaired", "converged", "usable", "iterations", "rms_nT",
                        "offsets_nT", "sensitivities", "nonorthogonality_deg", "sigma"}) {
    EXPECT_TRUE(cs["days"][0].contains(k)) << k;
  }
  for (const char* k : {"mean", "slope_per_day", "std_about_trend"}) EXPECT_TRUE(cs["stability"]["offsets_nT"].contains(k)) << k;
  std::ofstream(dir / "scalar.json") << o1;

  // The spline beside the daily fits: the same day records at 12:00 UTC, the curve with its covariance.
  const auto [s4, o4] = run(bin + " calibrate-scalar --telemetry " + tm + " --preflight " + pf +
                            " --spline-knots-days 1 --json --quiet --db " + (dir / "spline.db").string());
  ASSERT_EQ(s4, 0) << o4;
  const json sp = json::parse(o4);
  ASSERT_EQ(sp["days"].size(), 2u);
  ASSERT_TRUE(sp.contains("spline"));
  const json& spl = sp["spline"];
  EXPECT_TRUE(spl["usable"].get<bool>()) << spl.value("reason", "");
  EXPECT_EQ(spl["intervals"].get<int>(), 2);
  EXPECT_EQ(spl["coefficients"].size(), 5u);  // intervals + 3
  EXPECT_EQ(spl["knots_utc"].size(), 3u);
  EXPECT_EQ(spl["covariance_blocks"].size(), 5u + 4u + 3u + 2u);  // coefficients at most three apart
  ASSERT_EQ(spl["days"].size(), 2u);
  for (std::size_t d = 0; d < 2; ++d) {
    std::vector<std::string> kd, ks;
    for (const auto& [k, v] : sp["days"][d].items()) kd.push_back(k);
    for (const auto& [k, v] : spl["days"][d].items()) ks.push_back(k);
    EXPECT_EQ(kd, ks) << "day " << d;
    // The two estimates of the same day agree within their σ (5σ of the daily fit's).
    for (const char* g : {"offsets_nT", "sensitivities", "nonorthogonality_deg"}) {
      for (int i = 0; i < 3; ++i) {
        const double a = sp["days"][d][g][i].get<double>(), b = spl["days"][d][g][i].get<double>();
        EXPECT_LT(std::abs(a - b), 5.0 * sp["days"][d]["sigma"][g][i].get<double>()) << g << i;
      }
    }
  }

  const auto [s2, o2] = run(bin + " estimate-euler --telemetry " + tm + " --preflight " + pf + " --indices " +
                            (dir / "indices").string() + " --scalar " + (dir / "scalar.json").string() +
                            " --select night --external dst --json");
  ASSERT_EQ(s2, 0) << o2;
  const json e = json::parse(o2);
  ASSERT_EQ(e["segments"].size(), 2u);
  for (const char* k : {"start_utc", "end_utc", "n_used", "n_rejected", "euler_deg", "sigma_arcsec", "ascending_node_mlt_h"}) {
    EXPECT_TRUE(e["segments"][0].contains(k)) << k;
  }
  for (const char* k : {"mean_euler_deg", "scatter_arcsec", "residuals", "periodogram", "selection"}) EXPECT_TRUE(e.contains(k)) << k;
  for (const char* c : {"N", "E", "C", "F"}) {
    for (const char* k : {"n", "mean", "std", "rms"}) EXPECT_TRUE(e["residuals"]["model"][c].contains(k)) << c << k;
  }
  EXPECT_TRUE(e["residuals"]["vfm"]["N"]["n"].get<int>() > 0);
  EXPECT_TRUE(e["selection"].contains("mlt"));
  // The angles as splines beside the segments: the curve, and its value at the middle of each segment.
  const auto [s5, o5] = run(bin + " estimate-euler --telemetry " + tm + " --preflight " + pf + " --indices " +
                            (dir / "indices").string() + " --scalar " + (dir / "scalar.json").string() +
                            " --select night --external dst --spline-knots-days 2 --json --quiet --db " +
                            (dir / "spline.db").string());
  ASSERT_EQ(s5, 0) << o5;
  const json es = json::parse(o5);
  ASSERT_EQ(es["segments"].size(), 2u);
  ASSERT_TRUE(es.contains("spline"));
  const json& spe = es["spline"];
  ASSERT_TRUE(spe["usable"].get<bool>()) << spe.value("reason", "");
  EXPECT_EQ(spe["parameter_names"].size(), 9u);  // α, β, γ and the six external terms
  EXPECT_EQ(spe["coefficients"].size(), 4u);     // one interval over the two days
  ASSERT_EQ(spe["segments"].size(), 2u);
  for (std::size_t g = 0; g < 2; ++g) {
    const json& a = e["segments"][g];
    const json& b = spe["segments"][g];
    EXPECT_EQ(a["start_utc"], b["start_utc"]);
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(b["sigma_correlated_arcsec"][k].get<double>(), b["sigma_arcsec"][k].get<double>());
      // The same data two ways: within 5 of the segment's correlated σ, with a floor of 0.05″ for segments whose σ is tiny.
      EXPECT_LT(std::abs(a["euler_deg"][k].get<double>() - b["euler_deg"][k].get<double>()) * 3600.0,
                5.0 * a["sigma_correlated_arcsec"][k].get<double>() + 0.05) << g << " " << k;
    }
  }
  {
    // With --db the curves go into the history beside the daily records, as the pipeline stores them.
    store::Store db((dir / "spline.db").string(), store::Store::Mode::read_only);
    const auto sc = db.curves(store::Curve::scalar, true), ec = db.curves(store::Curve::euler, true);
    ASSERT_EQ(sc.size(), 1u);
    ASSERT_EQ(ec.size(), 1u);
    EXPECT_TRUE(sc[0].usable);
    EXPECT_TRUE(ec[0].usable);
    EXPECT_EQ(sc[0].curve["coefficients"], spl["coefficients"]);
    EXPECT_EQ(ec[0].curve["coefficients"], spe["coefficients"]);
    EXPECT_EQ(sc[0].window_to, ec[0].window_to);
    ASSERT_EQ(db.scalar_spline_days().size(), 2u);
    EXPECT_EQ(db.scalar_spline_days()[1].record, spl["days"][1]);
    ASSERT_EQ(db.euler_spline_segments().size(), 2u);
    EXPECT_EQ(db.euler_spline_segments()[0].record, spe["segments"][0]);
    // The curves read back evaluate as written.
    const auto back = spline::read_euler_spline_json(ec[0].curve);
    const double mid = time::TaiTime::parse_iso_utc(spe["segments"][0]["start_utc"].get<std::string>()).seconds_since_1958() +
                       43200.0;
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(back.at(mid).euler_deg[k], spe["segments"][0]["euler_deg"][k].get<double>(), 1e-9) << k;  // JSON keeps 17 digits
  }
  // Without --scalar it runs the calibration itself and must give the same angles.
  const auto [s3, o3] = run(bin + " estimate-euler --telemetry " + tm + " --preflight " + pf + " --indices " +
                            (dir / "indices").string() + " --select night --external dst --json");
  ASSERT_EQ(s3, 0);
  const json e2 = json::parse(o3);
  for (int k = 0; k < 3; ++k) {
    // The JSON round trip of the scalar parameters (17 digits) changes nothing visible.
    EXPECT_NEAR(e2["segments"][0]["euler_deg"][k].get<double>(), e["segments"][0]["euler_deg"][k].get<double>(), 1e-9);
  }
  std::filesystem::remove_all(dir);
}

// No usable data: a message with the reason and a non-zero exit, never an estimate printed as numbers.
TEST(CliScalarEuler, NoUsableDataExitsNonZeroWithTheReason) {
  json sc;
  sc["swarm"] = {{"enabled", false}};
  const auto dir = fgmcal::test::run_sim("cli-se-empty", 1, 0.05, 5, sc);
  const std::string bin = std::string(FGMCAL_BIN_DIR) + "/fgmcal";
  const std::string pf = (dir / "preflight.json").string(), ix = (dir / "indices").string();
  const auto empty = dir / "empty";
  std::filesystem::create_directories(empty);
  std::ofstream(empty / "none.bin").put('\0');  // one octet of junk: no packet at all
  const auto s = fgmcal::test::run_command(bin + " calibrate-scalar --telemetry " + empty.string() + " --preflight " + pf);
  EXPECT_EQ(s.status, 2) << s.out;
  EXPECT_NE(s.out.find("no usable day"), std::string::npos) << s.out;
  const auto e = fgmcal::test::run_command(bin + " estimate-euler --telemetry " + empty.string() + " --preflight " + pf +
                                           " --indices " + ix);
  EXPECT_EQ(e.status, 2) << e.out;
  EXPECT_NE(e.out.find("no usable segment"), std::string::npos) << e.out;
  EXPECT_EQ(e.out.find("0.0000000"), std::string::npos) << e.out;
  std::filesystem::remove_all(dir);
}

// Tables for people fit 100 columns; --format csv gives scripts one row per day or segment.
TEST(CliScalarEuler, TablesFitAHundredColumnsAndCsvHasARowPerUnit) {
  json sc;
  sc["swarm"] = {{"enabled", false}};
  const auto dir = fgmcal::test::run_sim("cli-se-tables", 2, 0.2, 78, sc);
  const std::string bin = std::string(FGMCAL_BIN_DIR) + "/fgmcal";
  const std::string args = " --telemetry " + (dir / "telemetry").string() + " --preflight " + (dir / "preflight.json").string();
  const std::string ix = " --indices " + (dir / "indices").string();
  for (const std::string& cmd : {bin + " calibrate-scalar" + args, bin + " estimate-euler" + args + ix}) {
    const auto t = fgmcal::test::run_command(cmd, false);
    ASSERT_EQ(t.status, 0) << t.out;
    std::istringstream in(t.out);
    for (std::string line; std::getline(in, line);) EXPECT_LE(line.size(), 100u) << line;
    const auto c = fgmcal::test::run_command(cmd + " --format csv", false);
    ASSERT_EQ(c.status, 0) << c.out;
    std::istringstream rows(c.out);
    std::string header, line;
    std::getline(rows, header);
    std::size_t n = 0, fields = std::count(header.begin(), header.end(), ',');
    while (std::getline(rows, line)) {
      EXPECT_EQ(static_cast<std::size_t>(std::count(line.begin(), line.end(), ',')), fields) << line;
      ++n;
    }
    EXPECT_EQ(n, 2u) << c.out;  // two days, two one-day segments
  }
  std::filesystem::remove_all(dir);
}

// A day too short for the scalar fit and a day disturbed from end to end: in text the reason
// (with the criterion that removed most), in JSON null estimates beside the reason, exit 2.
TEST(CliScalarEuler, TooFewPairsAndAnAllDisturbedDaySayWhy) {
  json sc;
  sc["swarm"] = {{"enabled", false}};
  sc["indices"] = {{"quiet_dst_nT", -60.0}, {"storm_interval_days", 1000.0}};  // |Dst| > 10 nT all day
  // One sample every 25 s: 3456 pairs in the day, fewer than the 3600 a day's fit needs.
  const auto dir = fgmcal::test::run_sim("cli-se-unusable", 1, 0.04, 31, sc);
  const std::string bin = std::string(FGMCAL_BIN_DIR) + "/fgmcal";
  std::string args = " --telemetry " + (dir / "telemetry").string() + " --preflight " + (dir / "preflight.json").string();
  const std::string window;
  const auto t = fgmcal::test::run_command(bin + " calibrate-scalar" + args + window, false);
  EXPECT_EQ(t.status, 2) << t.out;
  EXPECT_NE(t.out.find("not usable: too few pairs"), std::string::npos) << t.out;
  const auto j = fgmcal::test::run_command(bin + " calibrate-scalar" + args + window + " --format json", false);
  EXPECT_EQ(j.status, 2);
  const json days = json::parse(j.out)["days"];
  ASSERT_EQ(days.size(), 1u);
  EXPECT_NE(days[0]["reason"].get<std::string>().find("too few pairs"), std::string::npos);
  for (const char* k : {"offsets_nT", "sensitivities", "nonorthogonality_deg", "sigma", "rms_nT"})
    EXPECT_TRUE(days[0][k].is_null()) << k;

  // Without a scalar calibration there is no geometry for the angles: the reason says so.
  const auto g = fgmcal::test::run_command(
      bin + " estimate-euler" + args + " --indices " + (dir / "indices").string() + " --format json", false);
  EXPECT_EQ(g.status, 2) << g.out;
  const std::string why = json::parse(g.out)["segments"].at(0)["reason"];
  EXPECT_NE(why.find("none had geometry (no scalar calibration 3456"), std::string::npos) << why;

  // At 1 Hz the day calibrates; the quiet-time selection then leaves no sample for the angles.
  const auto full = fgmcal::test::run_sim("cli-se-disturbed", 1, 1.0, 32, sc);
  args = " --telemetry " + (full / "telemetry").string() + " --preflight " + (full / "preflight.json").string();
  const std::string ix = " --indices " + (full / "indices").string() + " --select night";
  const auto e = fgmcal::test::run_command(bin + " estimate-euler" + args + ix, false);
  EXPECT_EQ(e.status, 2) << e.out;
  EXPECT_NE(e.out.find("not usable: too few selected samples"), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("removed by the dst criterion"), std::string::npos) << e.out;
  EXPECT_EQ(e.out.find("0.0000000"), std::string::npos) << e.out;
  const auto ej = fgmcal::test::run_command(bin + " estimate-euler" + args + ix + " --format json", false);
  EXPECT_EQ(ej.status, 2);
  const json ejs = json::parse(ej.out);
  ASSERT_EQ(ejs["segments"].size(), 1u);
  for (const char* k : {"euler_deg", "sigma_arcsec", "rms_fgm_nT"}) EXPECT_TRUE(ejs["segments"][0][k].is_null()) << k;
  EXPECT_TRUE(ejs["mean_euler_deg"].is_null());
  const auto ec = fgmcal::test::run_command(bin + " estimate-euler" + args + ix + " --format csv", false);
  EXPECT_NE(ec.out.find(",false,\"too few selected samples"), std::string::npos) << ec.out;
  std::filesystem::remove_all(dir);
  std::filesystem::remove_all(full);
}

// Days and segments on several threads give the very same output as on one.
TEST(CliScalarEuler, ThreadsChangeNothingButTheTime) {
  json sc;
  sc["swarm"] = {{"enabled", false}};
  const auto dir = fgmcal::test::run_sim("cli-se-threads", 3, 0.2, 91, sc);
  const std::string bin = std::string(FGMCAL_BIN_DIR) + "/fgmcal";
  const std::string args = " --quiet --telemetry " + (dir / "telemetry").string() + " --preflight " + (dir / "preflight.json").string();
  const std::string ix = " --indices " + (dir / "indices").string() + " --select night --external dst --format json";
  for (const std::string& cmd : {bin + " calibrate-scalar --format json" + args, bin + " estimate-euler" + args + ix}) {
    const auto one = fgmcal::test::run_command(cmd + " --threads 1", false);
    const auto two = fgmcal::test::run_command(cmd + " --threads 2", false);
    const auto three = fgmcal::test::run_command(cmd + " --threads 3", false);
    ASSERT_EQ(one.status, 0) << one.out;
    EXPECT_EQ(two.out, one.out) << cmd;
    EXPECT_EQ(three.out, one.out) << cmd;
    EXPECT_EQ(json::parse(one.out).contains("days") ? json::parse(one.out)["days"].size() : json::parse(one.out)["segments"].size(),
              3u);
  }
  std::filesystem::remove_all(dir);
}
