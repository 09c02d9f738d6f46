// The calibrated product across midnight (issue: calibration as smooth
// functions of time). On a simulated mission whose instrument drifts smoothly
// (S by 1–2·10⁻⁵ a day, b by a few tenths of a nT a day, at each sample's
// time), the four services run in one process, once with daily fits and once
// with calibration.model = spline. The jump of the calibration at midnight is
// measured without the field or the noise: for the last sample of a day and
// the first of the next, Δ = B_FGM of the product − the same raw sample
// calibrated with the true parameters at its time; the jump is |Δ_after −
// Δ_before| (the field and the noise cancel in Δ, and the truth is smooth).
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/pipeline/euler.hpp"
#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/pipeline/products.hpp"
#include "fgmcal/pipeline/scalar.hpp"
#include "fgmcal/products/writer.hpp"
#include "fgmcal/sim/scenario.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using namespace fgmcal;

namespace {

struct Row {
  double t = 0.0;  // TAI s
  Eigen::Vector3d b_fgm;
};

// The first and last rows of a product CSV (ICD §7 columns).
std::pair<Row, Row> ends_of(const std::string& path) {
  std::ifstream in(path);
  std::string line, first, last;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line.rfind("Timestamp", 0) == 0) continue;
    if (first.empty()) first = line;
    last = line;
  }
  auto parse = [](const std::string& l) {
    std::stringstream ss(l);
    std::vector<std::string> f;
    for (std::string c; std::getline(ss, c, ',');) f.push_back(c);
    Row r;
    r.t = time::TaiTime::parse_iso_utc(f.at(0)).seconds_since_1958();
    r.b_fgm = {std::stod(f.at(6)), std::stod(f.at(7)), std::stod(f.at(8))};
    return r;
  };
  return {parse(first), parse(last)};
}

// The pipeline on the simulation `dir` with the calibration model given; the product CSV per date.
std::map<std::string, std::string> run_pipeline(const fs::path& dir, const std::string& model) {
  const fs::path work = dir / ("work-" + model);
  config::Config c = test::local_config(dir, work, test::Sockets::inproc);
  c.ingest.idle_complete_s = 0.5;
  c.products.format = "csv";
  c.calibration.model = model;
  c.calibration.knot_spacing_days = 1.0;
  c.validate();
  test::spool_telemetry(dir, c);
  zmq::context_t ctx;
  pipeline::Ingest ingest(c, &ctx);
  pipeline::Scalar scalar(c, &ctx);
  pipeline::Euler euler(c, &ctx);
  pipeline::Products products(c, &ctx);
  store::Store db(c.paths.database);
  products::Writer writer(c);
  const auto deadline = std::chrono::steady_clock::now() + 600s;
  auto settled = [&] {
    const auto days = db.ingest_days();
    if (days.size() != 3 || !days.back().complete || db.products().size() != 3) return false;
    if (model == "spline" && (db.scalar_curves().empty() || db.scalar_curves().back().window_to != "2023-11-23")) return false;
    return writer.plan(db, "", "", true).empty();  // every product up to date with what the store holds
  };
  while (std::chrono::steady_clock::now() < deadline && !settled()) {
    ingest.step(5ms);
    scalar.step(5ms);
    euler.step(5ms);
    products.step(5ms);
  }
  EXPECT_TRUE(settled()) << model << ": products up to date before the time-out";
  std::map<std::string, std::string> out;
  for (const auto& p : db.products()) out[p.date] = p.path;
  return out;
}

}  // namespace

TEST(MidnightJump, SplineCalibrationIsContinuousDailyFitsStep) {
  nlohmann::json sc;
  sc["swarm"] = {{"enabled", false}};
  sc["faults"] = test::no_faults();
  sc["fgm"] = {{"smooth_drift", true},
               {"sensitivity_drift_per_day", {2.0e-5, 1.5e-5, -1.0e-5}},
               {"offset_drift_nT_per_day", {0.3, -0.2, 0.25}},
               {"sensitivity_per_degC_daily_mean", {0.0, 0.0, 0.0}}};
  const fs::path dir = test::run_sim("midnight-jump", 3, 0.5, 31, sc);
  const nlohmann::json truth = test::read_json(dir / "truth.json");
  const sim::FgmParams F = sim::Scenario::from_json(truth["scenario"]).fgm;
  const auto pre = auxdata::Preflight::read((dir / "preflight.json").string());
  const auto data = dataset::load({(dir / "telemetry").string()});
  const double t_start = dataset::day_start_tai(time::TaiTime::parse_iso_utc("2023-11-20").mjd2000_utc());

  // The raw sample at t calibrated with the true parameters at its time (the simulator's smooth drift).
  auto truth_at = [&](double t) {
    const std::size_t i = dataset::lower_index(data.fgm, t - 1e-3);
    const auto& f = data.fgm.at(i);
    EXPECT_NEAR(f.t, t, 1e-3);
    const double dd = (f.t - t_start) / 86400.0;
    calib::ScalarParameters p;
    const double u1 = F.nonorthogonality_deg[0] * frames::kDegToRad, u2 = F.nonorthogonality_deg[1] * frames::kDegToRad,
                 u3 = F.nonorthogonality_deg[2] * frames::kDegToRad;
    Eigen::Matrix3d P;
    P << 1, 0, 0, -std::sin(u1), std::cos(u1), 0, std::sin(u2), std::sin(u3),
        std::sqrt(1 - std::sin(u2) * std::sin(u2) - std::sin(u3) * std::sin(u3));
    Eigen::Vector3d S;
    for (int k = 0; k < 3; ++k) S[k] = F.sensitivity[k] * (1.0 + F.sensitivity_drift_per_day[k] * dd);
    const Eigen::Vector3d sc_field(F.spacecraft_field_nT[0], F.spacecraft_field_nT[1], F.spacecraft_field_nT[2]);
    const Eigen::Vector3d b_eff = Eigen::Vector3d(F.offset_nT[0], F.offset_nT[1], F.offset_nT[2]) +
                                  dd * Eigen::Vector3d(F.offset_drift_nT_per_day[0], F.offset_drift_nT_per_day[1],
                                                       F.offset_drift_nT_per_day[2]) +
                                  S.asDiagonal() * P * sc_field;
    for (int k = 0; k < 3; ++k) {
      p.sensitivities[k] = S[k];
      p.offsets_nT[k] = b_eff[k];
      p.nonorthogonality_deg[k] = F.nonorthogonality_deg[k];
    }
    return calib::calibrated_field(p, pre.apply(f.f_raw_nT, f.t_sensor_degC, f.t_electronics_degC),
                                   f.t_sensor_degC - pre.reference_temperature_sensor_degC, nullptr);
  };

  std::map<std::string, double> worst;
  for (const std::string model : {"daily", "spline"}) {
    const auto files = run_pipeline(dir, model);
    ASSERT_EQ(files.size(), 3u) << model;
    for (const auto& [a, b] : {std::pair{"2023-11-20", "2023-11-21"}, std::pair{"2023-11-21", "2023-11-22"}}) {
      const Row before = ends_of(files.at(a)).second, after = ends_of(files.at(b)).first;
      ASSERT_LT(after.t - before.t, 2.5) << "adjacent samples across midnight";
      const Eigen::Vector3d jump = (after.b_fgm - truth_at(after.t)) - (before.b_fgm - truth_at(before.t));
      std::printf("%s: calibration jump at %s/%s midnight %.4f nT (%+.4f %+.4f %+.4f)\n", model.c_str(), a, b,
                  jump.norm(), jump[0], jump[1], jump[2]);
      worst[model] = std::max(worst[model], jump.norm());
    }
  }
  // The figures: at most 0.01 nT with the spline, at least 0.1 nT with daily fits (drift of S
  // 2·10⁻⁵ a day at 40–50 µT: about 1 nT from one day's mean to the next).
  EXPECT_LE(worst["spline"], 0.01);
  EXPECT_GE(worst["daily"], 0.1);
  fs::remove_all(dir);
}
