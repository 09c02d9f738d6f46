// `fgmcal invert` on 30 simulated days (1 Hz FGM, 10 s Swarm, both decimated
// to 30 s by the inversion): recovery of the Euler angles, of the Gauss
// coefficients, misfits at the injected noise, and products that read back.
//
// Truth: CHAOS-7.18 core frozen at 2023-11-16 (the model has no secular
// variation), degrees ≤ 19, plus the simulator's magnetospheric field with its
// Dst-driven part (eq. 9, Q1 = 0.27) and the dayside ionospheric fields that
// the night-side selection is meant to avoid.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/geomag/io.hpp"
#include "../support/process.hpp"
#include "../support/files.hpp"
#include "../support/sim.hpp"

namespace fs = std::filesystem;
using namespace fgmcal;
using nlohmann::json;

namespace {

class InvertSim : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // Swarm's node placed so that one half of its orbit is on the night side during the month.
    dir_ = test::run_sim("invert30", 30, 1.0, 11,
                         {{"swarm", {{"raan_deg", 56.0}}}, {"field", {{"static_nmax", 19}, {"core_epoch", "2023-11-16"}}}},
                         "2023-11-01");
    json cfg = test::read_json(fs::path(FGMCAL_SOURCE_DIR) / "config/invert/24a.json");
    cfg["name"] = "sim-30d";
    cfg["period"] = {{"start", "2023-11-01"}, {"end", "2023-12-01"}};
    cfg["output"] = "inversion";
    std::ofstream(dir_ / "invert.json") << cfg.dump(1);
    const auto r = test::run_command(test::fgmcal_bin() + " invert --json --config " + (dir_ / "invert.json").string() +
                                         " --root " + dir_.string() + " --db " + (dir_ / "fgmcal.db").string(),
                                     false);
    status_ = r.status;
    if (r.status == 0) out_ = json::parse(r.out);
    truth_ = test::read_json(dir_ / "truth.json");
  }
  static fs::path dir_;
  static int status_;
  static json out_, truth_;
};
fs::path InvertSim::dir_;
int InvertSim::status_ = -1;
json InvertSim::out_, InvertSim::truth_;

}  // namespace

TEST_F(InvertSim, ConvergesWithAllOutputs) {
  ASSERT_EQ(status_, 0);
  EXPECT_TRUE(out_["converged"].get<bool>());
  EXPECT_LE(out_["iterations"].get<int>(), 20);
  for (const char* k : {"euler_deg", "sigma_arcsec", "n_data", "misfit", "shc_file", "spectrum", "degree_correlation"})
    EXPECT_TRUE(out_.contains(k)) << k;
  for (const char* sat : {"Swarm", "MSS-1"})
    for (const char* c : {"B_r", "B_theta", "B_phi"}) EXPECT_GT(out_["misfit"][sat][c]["n"].get<int>(), 3000) << sat << " " << c;
  EXPECT_GT(out_["misfit"]["Swarm"]["F_polar"]["n"].get<int>(), 2000);
  ASSERT_EQ(out_["spectrum"].size(), 19u);
  EXPECT_TRUE(out_["spectrum"][12].contains("R_n_IGRF13"));
  EXPECT_TRUE(out_["spectrum"][12].contains("R_n_CHAOS7"));
  // The report on disk is the one printed.
  EXPECT_EQ(test::read_json(dir_ / "inversion/result.json"), out_);
  // Tables for the figures: a row per degree, a row per histogram bin and component.
  auto count_lines = [](const fs::path& p) {
    std::ifstream in(p);
    std::size_t k = 0;
    for (std::string l; std::getline(in, l);) ++k;
    return k;
  };
  EXPECT_EQ(count_lines(dir_ / "inversion/spectrum.csv"), 20u);
  EXPECT_EQ(count_lines(dir_ / "inversion/histograms.csv"), 1u + 7u * 80u);  // ±10 nT in 0.25 nT bins
  // One residual row per observation.
  std::ifstream res(dir_ / "inversion/residuals.csv");
  std::size_t lines = 0;
  for (std::string l; std::getline(res, l);) ++lines;
  const auto& n = out_["n_data"];
  EXPECT_EQ(lines, 1 + n["mss1_vector"].get<std::size_t>() + n["swarm_vector"].get<std::size_t>() + n["swarm_scalar"].get<std::size_t>());
}

TEST_F(InvertSim, StoredForOperators) {
  ASSERT_EQ(status_, 0);
  const auto r = test::run_command(test::fgmcal_bin() + " history --db " + (dir_ / "fgmcal.db").string() +
                                       " inversions --format json",
                                   false);
  ASSERT_EQ(r.status, 0) << r.out;
  const json h = json::parse(r.out);
  ASSERT_EQ(h.size(), 1u);
  EXPECT_EQ(h[0]["name"], "sim-30d");
  EXPECT_EQ(h[0]["period_start"], "2023-11-01");
  // What the data used cover (inclusive): within the 30 simulated days and the configured
  // period, most of it (the selection leaves out disturbed times).
  const std::string first = out_["data_period"]["first"], last = out_["data_period"]["last"];
  EXPECT_GE(first, "2023-11-01");
  EXPECT_LE(first, "2023-11-05");
  EXPECT_GE(last, "2023-11-25");
  EXPECT_LE(last, "2023-11-30");
  // The table for people names the days the data cover.
  const auto t = test::run_command(test::fgmcal_bin() + " history --db " + (dir_ / "fgmcal.db").string() + " inversions", false);
  EXPECT_NE(t.out.find(last), std::string::npos) << t.out;
  std::istringstream lines(t.out);
  for (std::string l; std::getline(lines, l);) EXPECT_LE(l.size(), 100u) << l;
  EXPECT_EQ(h[0]["euler_deg"], out_["euler_deg"]);
  EXPECT_EQ(h[0]["sigma_arcsec"], out_["sigma_arcsec"]);
  EXPECT_EQ(h[0]["shc_file"], out_["shc_file"]);
}

TEST_F(InvertSim, EulerAnglesWithinFiveArcsecondsOfTruth) {
  ASSERT_EQ(status_, 0);
  for (int k = 0; k < 3; ++k) {
    const double err = (out_["euler_deg"][k].get<double>() - truth_["euler_deg"][k].get<double>()) * 3600.0;
    EXPECT_LT(std::abs(err), 5.0) << "angle " << k;  // the issue's figure
    // The truth is representable by the model: the errors are random, a few of the reported σ at most.
    EXPECT_LT(std::abs(err), 4.0 * out_["sigma_arcsec"][k].get<double>() + 0.05) << "angle " << k;
  }
}

TEST_F(InvertSim, GaussCoefficientsOfDegrees1To13WithinOneNanotesla) {
  ASSERT_EQ(status_, 0);
  const geomag::ShModel m = geomag::read_shc(out_["shc_file"].get<std::string>());
  ASSERT_EQ(m.nmax, 19);
  const auto est = m.coefficients(0.0, true);
  const geomag::FieldModel chaos =
      geomag::FieldModel::load({std::string(FGMCAL_SOURCE_DIR) + "/config/models/CHAOS-7.18_core.shc"});
  const double epoch = fgmcal::time::TaiTime::parse_iso_utc("2023-11-16").mjd2000_utc();
  geomag::EvalOptions eo;
  eo.nmax = 19;
  const auto truth = chaos.coefficients(geomag::Source::internal, epoch, eo);
  for (int n = 1; n <= 13; ++n) {
    double ss = 0;
    for (int mm = -n; mm <= n; ++mm) {
      const int k = geomag::coefficient_index(n, mm);
      ss += (est[k] - truth[k]) * (est[k] - truth[k]);
    }
    const double rms = std::sqrt(ss / (2 * n + 1));
    EXPECT_LT(rms, 1.0) << "degree " << n;  // the issue's figure
  }
  // Degree correlation with CHAOS-7 at the epoch: essentially 1 where the data resolve the field.
  for (int n = 1; n <= 13; ++n) EXPECT_GT(out_["degree_correlation"]["CHAOS7"][n - 1].get<double>(), 0.9999) << n;
}

TEST_F(InvertSim, MisfitsAtTheInjectedNoise) {
  ASSERT_EQ(status_, 0);
  const double swarm = truth_["noise"]["swarm_nT"].get<double>();  // 0.3 nT per component and for F
  // Swarm: only the noise is left, up to the ionospheric field that leaks into the
  // night-side window at high latitude (local and magnetic time differ there): it
  // shows as tails, so the robust scale is held closely and the rms loosely.
  for (const char* c : {"Swarm B_N", "Swarm B_E", "Swarm B_C", "Swarm F"}) {
    EXPECT_GT(out_["robust_sigma_nT"][c].get<double>(), 0.9 * swarm) << c;
    EXPECT_LT(out_["robust_sigma_nT"][c].get<double>(), 1.2 * swarm) << c;
  }
  for (const char* c : {"B_r", "B_phi", "F_polar"}) EXPECT_LT(out_["misfit"]["Swarm"][c]["rms"].get<double>(), 1.3 * swarm) << c;
  // MSS-1: FGM noise (0.1 nT) with the star tracker's 3″ per axis, which at |B| ≈ 25–45 μT
  // is 0.35–0.65 nT across the field: between the FGM noise and their quadrature sum.
  const double fgm = truth_["noise"]["fgm_nT"].get<double>();
  const double att = truth_["noise"]["asc_arcsec"].get<double>() / 206264.8 * 45000.0;
  for (const char* c : {"MSS-1 B_N", "MSS-1 B_E", "MSS-1 B_C"}) {
    EXPECT_GT(out_["robust_sigma_nT"][c].get<double>(), fgm) << c;
    EXPECT_LT(out_["robust_sigma_nT"][c].get<double>(), std::hypot(fgm, att)) << c;
  }
  // No bias: means within 0.05 nT (10 000 values of ≤ 0.5 nT scatter: σ of the mean 0.005 nT,
  // the rest is the ionospheric leakage).
  for (const char* sat : {"Swarm", "MSS-1"})
    for (const char* c : {"B_r", "B_phi"}) EXPECT_LT(std::abs(out_["misfit"][sat][c]["mean"].get<double>()), 0.05) << sat << c;
  // The misfit per degree of freedom of the weighted problem is about 1.
  EXPECT_NEAR(out_["misfit_scale"].get<double>(), 1.0, 0.1);
}

TEST_F(InvertSim, ExternalAndDstTermsRecovered) {
  ASSERT_EQ(status_, 0);
  const auto q = truth_["external_field"]["q1_nT"], d = truth_["external_field"]["dst_coefficients"];
  for (int k = 0; k < 3; ++k) {
    // Degree-1 external field and its Dst-driven part: within 0.05 nT and 0.005 nT/nT (about 5 σ:
    // the remaining errors are the ionospheric leakage, not the noise).
    EXPECT_NEAR(out_["external_nT"][k]["value_nT"].get<double>(), q[k].get<double>(), 0.05) << k;
    EXPECT_NEAR(out_["dst_coefficients"][k]["value"].get<double>(), d[k].get<double>(), 0.005) << k;
  }
}

TEST_F(InvertSim, ShcReadsBackIdentically) {
  ASSERT_EQ(status_, 0);
  const std::string path = out_["shc_file"].get<std::string>();
  const geomag::ShModel m = geomag::read_shc(path);
  EXPECT_EQ(m.nmin, 1);
  EXPECT_TRUE(m.is_static());
  // Written again from what was read, the file is the same text, comment lines apart:
  // the reader returns exactly the doubles the inversion wrote.
  const std::string again = (dir_ / "again.shc").string();
  geomag::write_shc(again, m.coefficients(0.0, true), 1, m.nmax, out_["epoch"]["decimal_year"].get<double>(), "again");
  auto body = [](const std::string& p) {
    std::ifstream in(p);
    std::string all, l;
    while (std::getline(in, l))
      if (l.empty() || l[0] != '#') all += l + "\n";
    return all;
  };
  EXPECT_EQ(body(path), body(again));
  // ChaosMagPy's load_shcfile takes the one line of exactly five numbers as the header
  // (nmin nmax N order step) and every other non-comment line as data: N epochs, then
  // rows of n, m and N values. The file must parse that way.
  {
    std::ifstream in(path);
    std::size_t headers = 0, values = 0;
    for (std::string l; std::getline(in, l);) {
      if (l.find_first_not_of(" \t") == std::string::npos || l[l.find_first_not_of(" \t")] == '#') continue;
      std::istringstream ls(l);
      std::size_t k = 0;
      for (double v; ls >> v;) ++k;
      if (k == 5) ++headers;
      else values += k;
    }
    EXPECT_EQ(headers, 1u);
    EXPECT_EQ(values, 1u + 3u * static_cast<std::size_t>(geomag::coefficient_count(m.nmax)));
  }
  // Same values as the parameter table.
  std::ifstream pc(dir_ / "inversion/parameters.csv");
  std::string line;
  std::getline(pc, line);
  std::getline(pc, line);
  EXPECT_EQ(line.rfind("g_1^0,", 0), 0u) << line;
  EXPECT_NEAR(std::stod(line.substr(6)), m.coefficients(0.0, true)[0], 1e-5);
}

// One set of angles per 10 days, and the field started from zero rather than IGRF-13.
TEST_F(InvertSim, OneSetOfAnglesPerSegmentFromAZeroField) {
  ASSERT_EQ(status_, 0);
  json cfg = test::read_json(dir_ / "invert.json");
  cfg["euler_segment_days"] = 10;
  cfg["start_field"] = "zero";
  cfg["output"] = "inversion-segments";
  std::ofstream(dir_ / "segments.json") << cfg.dump(1);
  const auto r = test::run_command(test::fgmcal_bin() + " invert --json --config " + (dir_ / "segments.json").string() +
                                       " --root " + dir_.string(),
                                   false);
  ASSERT_EQ(r.status, 0);
  const json j = json::parse(r.out);
  EXPECT_TRUE(j["converged"].get<bool>());
  ASSERT_EQ(j["euler_sets"].size(), 3u);
  EXPECT_EQ(j["n_data"]["parameters"].get<int>(), out_["n_data"]["parameters"].get<int>() + 6);
  EXPECT_EQ(j["euler_sets"][1]["start_utc"], "2023-11-11T00:00:00Z");
  for (const auto& set : j["euler_sets"]) {
    for (int k = 0; k < 3; ++k) {
      const double err = (set["euler_deg"][k].get<double>() - truth_["euler_deg"][k].get<double>()) * 3600.0;
      EXPECT_LT(std::abs(err), 5.0) << set["start_utc"] << " angle " << k;
      // A third of the MSS-1 data per set: σ about √3 times that of the single set.
      EXPECT_GT(set["sigma_arcsec"][k].get<double>(), 1.3 * out_["sigma_arcsec"][k].get<double>());
    }
  }
  // The same field as from the IGRF start (the angles per set barely change the data's field).
  for (int n = 0; n < 13; ++n)
    EXPECT_NEAR(j["spectrum"][n]["R_n"].get<double>() / out_["spectrum"][n]["R_n"].get<double>(), 1.0, 1e-4) << n + 1;
}

TEST_F(InvertSim, BadConfigurationIsAClearError) {
  const fs::path bad = dir_ / "bad.json";
  std::ofstream(bad) << R"({"telemetry": ["telemetry"], "preflight": "preflight.json", "indices": "indices",
    "swarm": ["swarm"], "period": {"start": "2023-11-01", "end": "2023-12-01"}, "output": "x",
    "selection": {"kp_max": 2, "night_only": true}})";
  const auto r = test::run_command(test::fgmcal_bin() + " invert --config " + bad.string() + " --root " + dir_.string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.out.find("selection.night_only"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("bad.json"), std::string::npos) << r.out;
}

// A fit stopped before convergence is reported as such: non-zero exit, the
// warning, converged false in the report, and no model file (not even an
// earlier run's) in its output folder.
TEST_F(InvertSim, UnconvergedFitWritesNoModel) {
  ASSERT_EQ(status_, 0);
  json cfg = test::read_json(dir_ / "invert.json");
  cfg["solver"]["max_iterations"] = 1;
  cfg["output"] = "inversion-unconverged";
  std::ofstream(dir_ / "unconverged.json") << cfg.dump(1);
  fs::create_directories(dir_ / "inversion-unconverged");
  fs::copy_file(dir_ / "inversion" / "model.shc", dir_ / "inversion-unconverged" / "model.shc",
                fs::copy_options::overwrite_existing);
  const auto r = test::run_command(test::fgmcal_bin() + " invert --config " + (dir_ / "unconverged.json").string() +
                                   " --root " + dir_.string());
  EXPECT_NE(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("NOT converged"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("did not converge"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir_ / "inversion-unconverged" / "model.shc"));
  const json j = test::read_json(dir_ / "inversion-unconverged" / "result.json");
  EXPECT_FALSE(j["converged"].get<bool>());
  EXPECT_TRUE(j["shc_file"].is_null());
  EXPECT_EQ(j["iterations"].get<int>(), 1);
}

// The report of a history with a stored inversion: the data distribution, the B_r residual
// histograms (Fig. 6), the spectra (Fig. 7) and the inversion's angles in its table.
TEST_F(InvertSim, ReportDrawsTheStoredInversion) {
  ASSERT_EQ(status_, 0);
  const fs::path out = dir_ / "report";
  const auto r = test::run_command(test::fgmcal_bin() + " report --no-pdf --db " + (dir_ / "fgmcal.db").string() + " --out " +
                                   out.string());
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(r.out.find("gnuplot:"), std::string::npos) << r.out;
  for (const char* stem : {"fig5_distribution_0", "fig6_br_residuals", "fig7_spectra"}) {
    for (const char* ext : {".png", ".svg"}) {
      ASSERT_TRUE(fs::exists(out / (std::string(stem) + ext))) << stem << ext;
      EXPECT_GT(fs::file_size(out / (std::string(stem) + ext)), 20000u) << stem << ext;
    }
  }
  const json t = test::read_json(out / "report.json");
  ASSERT_EQ(t["inversions"].size(), 1u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(t["inversions"][0]["euler_deg"][k].get<double>(), out_["euler_deg"][k].get<double>());
    EXPECT_EQ(t["inversions"][0]["sigma_arcsec"][k].get<double>(), out_["sigma_arcsec"][k].get<double>());
  }
  // The inversion is named by the days its data cover, as `history inversions` names it.
  const std::string html = test::read_file(out / "report.html");
  const std::string tag = "sim-30d " + out_["data_period"]["first"].get<std::string>() + " to " +
                          out_["data_period"]["last"].get<std::string>();
  EXPECT_NE(html.find(tag), std::string::npos) << tag;
}
