// The daily scalar calibration on simulated missions: accuracy against the
// truth, honest uncertainties over seeds, robustness, the optional terms,
// and the stability analysis over a long series.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "../support/sim.hpp"
#include "fgmcal/calib/daily.hpp"

using namespace fgmcal;
using nlohmann::json;

namespace {

struct Day {
  dataset::Dataset data;
  auxdata::Preflight pre;
  json truth;
};

Day simulate_day(const std::string& name, std::uint64_t seed, json scenario = json::object(), int days = 1,
                 double rate = 1.0) {
  scenario["swarm"] = {{"enabled", false}};
  if (!scenario.contains("faults")) scenario["faults"] = test::no_faults();
  const auto dir = test::run_sim(name, days, rate, seed, scenario);
  Day d;
  d.data = dataset::load({(dir / "telemetry").string()});
  d.pre = auxdata::Preflight::read((dir / "preflight.json").string());
  d.truth = test::read_json(dir / "truth.json");
  std::filesystem::remove_all(dir);
  return d;
}

std::array<double, 3> truth3(const json& day, const char* key) { return day.at(key).get<std::array<double, 3>>(); }

}  // namespace

TEST(ScalarOnSimulation, OneDayAtOneHzMeetsTheTolerances) {
  const Day d = simulate_day("scalar-1", 21);
  const auto days = calib::calibrate_days(d.data, d.pre, {});
  ASSERT_EQ(days.size(), 1u);
  const auto& f = days[0].fit;
  ASSERT_TRUE(f.usable) << f.reason;
  const json& t = d.truth.at("per_day")[0];
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(f.parameters.offsets_nT[i], truth3(t, "offsets_nT")[i], 0.03) << i;
    EXPECT_NEAR(f.parameters.sensitivities[i], truth3(t, "sensitivities")[i], 3e-6) << i;
    EXPECT_NEAR(f.parameters.nonorthogonality_deg[i], truth3(t, "nonorthogonality_deg")[i], 0.001) << i;
  }
  // Injected noise in |B|: FGM 0.1 nT along B, CDSM 0.05 nT → 0.1118 nT; within 10 %.
  EXPECT_NEAR(f.rms_nT, 0.1118, 0.0112);
  EXPECT_EQ(days[0].pairing.unpaired, 0u);
}

TEST(ScalarOnSimulation, ReportedSigmaMatchesTheScatterOverTwentySeeds) {
  // Normalised errors (estimate − truth)/σ over 20 seeds: their rms must be
  // near 1. With 20 × 9 values the rms of a unit normal is 1 ± 0.05; the
  // issue's bounds are 0.7–1.4 per parameter group (60 values each).
  std::array<double, 3> sum2{};
  int n = 0;
  for (std::uint64_t seed = 100; seed < 120; ++seed) {
    json sc;
    sc["orbit"] = {{"raan_deg", static_cast<double>(seed) * 17.0}};
    const Day d = simulate_day("scalar-seed", seed, sc);
    const auto days = calib::calibrate_days(d.data, d.pre, {});
    ASSERT_TRUE(days.at(0).fit.usable);
    const auto& f = days[0].fit;
    const json& t = d.truth.at("per_day")[0];
    for (int i = 0; i < 3; ++i) {
      const double zb = (f.parameters.offsets_nT[i] - truth3(t, "offsets_nT")[i]) / f.sigma.offsets_nT[i];
      const double zs = (f.parameters.sensitivities[i] - truth3(t, "sensitivities")[i]) / f.sigma.sensitivities[i];
      const double zu = (f.parameters.nonorthogonality_deg[i] - truth3(t, "nonorthogonality_deg")[i]) /
                        f.sigma.nonorthogonality_deg[i];
      sum2[0] += zb * zb;
      sum2[1] += zs * zs;
      sum2[2] += zu * zu;
    }
    ++n;
  }
  for (int g = 0; g < 3; ++g) {
    const double ratio = std::sqrt(sum2[g] / (3.0 * n));
    std::printf("actual scatter / reported sigma, group %d: %.3f\n", g, ratio);
    EXPECT_GT(ratio, 0.7);
    EXPECT_LT(ratio, 1.4);
  }
}

TEST(ScalarOnSimulation, OnePercentGrossCdsmOutliers) {
  Day d = simulate_day("scalar-outliers", 22);
  std::mt19937 rng(1);
  for (std::size_t i = 0; i < d.data.cdsm.size(); i += 100) d.data.cdsm[i].f_nT += (rng() % 2 ? 50.0 : -50.0);
  const auto days = calib::calibrate_days(d.data, d.pre, {});
  const auto& f = days.at(0).fit;
  ASSERT_TRUE(f.usable) << f.reason;
  const json& t = d.truth.at("per_day")[0];
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(f.parameters.offsets_nT[i], truth3(t, "offsets_nT")[i], 0.03) << i;
    EXPECT_NEAR(f.parameters.sensitivities[i], truth3(t, "sensitivities")[i], 3e-6) << i;
    EXPECT_NEAR(f.parameters.nonorthogonality_deg[i], truth3(t, "nonorthogonality_deg")[i], 0.001) << i;
  }
  EXPECT_GE(f.n_rejected_outliers, 860u);  // 864 corrupted CDSM values
  EXPECT_LE(f.n_rejected_outliers, 900u);  // FGM samples between two CDSM values share an outlier at 1 Hz: none here
  EXPECT_NEAR(f.rms_nT, 0.1118, 0.0112);
}

TEST(ScalarOnSimulation, AllOptionsOnADisturbedDay) {
  json sc;
  sc["fgm"] = {{"time_shift_s", 0.035},
               {"hk_coupling_nT", {{0.3, -0.1, 1.2, -0.4, 0.2}, {0.1, 0.5, 0.8, -1.5, 2.0}, {-0.2, 0.15, 0.6, -0.9, 1.1}}}};
  sc["preflight"] = {{"file_error_ks_sensor_per_degC", {3e-6, -2e-6, 4e-6}},
                     {"file_error_ko_sensor_nT_per_degC", {0.03, -0.02, 0.04}}};
  const Day d = simulate_day("scalar-options", 23, sc);
  calib::DailyOptions o;
  o.scalar.time_shift = o.scalar.hk_coupling = o.scalar.temperature_terms = true;
  const auto days = calib::calibrate_days(d.data, d.pre, o);
  const auto& f = days.at(0).fit;
  ASSERT_TRUE(f.usable) << f.reason;
  const json& t = d.truth.at("per_day")[0];
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(f.parameters.offsets_nT[i], truth3(t, "offsets_nT")[i], 0.1) << i;
    EXPECT_NEAR(f.parameters.sensitivities[i], truth3(t, "sensitivities")[i], 5e-6) << i;
    EXPECT_NEAR(f.parameters.nonorthogonality_deg[i], truth3(t, "nonorthogonality_deg")[i], 0.001) << i;
    for (int k = 0; k < 5; ++k) {
      EXPECT_NEAR(f.parameters.hk_coupling_nT[i][k], d.truth["hk_coupling_nT"][i][k].get<double>(), 0.02) << i << "," << k;
    }
  }
  EXPECT_NEAR(f.parameters.time_shift_s, 0.035, 0.002);
  EXPECT_NEAR(f.rms_nT, 0.1118, 0.0112);
  // The same day without the options: the unmodelled terms leave nT-level residuals.
  const auto plain = calib::calibrate_days(d.data, d.pre, {});
  std::printf("rms without the options: %.2f nT, with: %.4f nT\n", plain.at(0).fit.rms_nT, f.rms_nT);
  EXPECT_GT(plain.at(0).fit.rms_nT, 1.0);
}

TEST(ScalarOnSimulation, LongSeriesTrendAndTemperatureCorrelation) {
  // 201 days at a reduced rate (one sample per 20 s, 4320 pairs a day).
  const int n_days = 201;
  const Day d = simulate_day("scalar-201", 31, json::object(), n_days, 0.05);
  calib::DailyOptions o;
  o.scalar.min_pairs = 2000;
  const auto days = calib::calibrate_days(d.data, d.pre, o);
  ASSERT_EQ(days.size(), static_cast<std::size_t>(n_days));
  std::vector<double> day, truth_s, ts;
  for (int k = 0; k < n_days; ++k) {
    ASSERT_TRUE(days[k].fit.usable) << days[k].date << ": " << days[k].fit.reason;
    day.push_back(k);
    truth_s.push_back(d.truth["per_day"][k]["sensitivities"][0].get<double>());
    ts.push_back(days[k].fit.mean_t_sensor_degC);
  }
  const json st = calib::stability_json(days, o.scalar);
  ASSERT_EQ(st["n_days"].get<int>(), n_days);
  const calib::Trend truth = calib::trend(day, truth_s, ts);
  const double slope = st["sensitivities"]["slope_per_day"][0].get<double>();
  std::printf("S1 slope: estimated %.4g /day, truth %.4g /day; correlation with T_sensor %.3f (truth %.3f)\n", slope,
              truth.slope_per_day, st["sensitivities"]["correlation_t_sensor"][0].get<double>(), truth.corr_t_sensor);
  EXPECT_NEAR(slope, truth.slope_per_day, 0.1 * std::abs(truth.slope_per_day));
  // The injected temperature-correlated drift shows as a correlation of S with the daily mean temperature.
  EXPECT_NEAR(st["sensitivities"]["correlation_t_sensor"][0].get<double>(), truth.corr_t_sensor, 0.15);
}
