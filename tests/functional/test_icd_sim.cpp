// The pipeline on a pass made by the independent simulator written from the ICD alone
// (../shared/tools/icd_sim.py, Debian's python3-numpy and python3-erfa), with a scenario of
// our own (tests/fixtures/icd_sim/edges.json): four days at 0.2 Hz with the sensitivities
// drifting, a disturbed half day (the simulator's Kp storm on the second day) and, cut out
// here, every CDSM packet of the third day (no scalar fit there: Flags_B bit 2). Its
// residuals carry what the project's own simulator does not make (its Sq, its external
// field), so what is measured here is measured on data the project was not tuned to.
//
// Three runs of the pipeline: daily fits; the curves wherever they hold a day
// (calibration.apply = curve); and the default, the applicability rule. Per day: the rms
// calibration error of B_FGM against the same raw samples calibrated with the true
// parameters at their time, and B_error's calibration part against it.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "../support/csv.hpp"
#include "../support/inprocess.hpp"
#include "../support/process.hpp"
#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/pipeline/euler.hpp"
#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/pipeline/products.hpp"
#include "fgmcal/pipeline/scalar.hpp"
#include "fgmcal/products/writer.hpp"

using namespace fgmcal;
using namespace std::chrono_literals;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kDeg = M_PI / 180.0;

// The pass of the scenario, made by icd_sim.py, with every CDSM packet of day `cut_day` removed.
fs::path make_pass(const std::string& name, int cut_day) {
  const fs::path dir = fs::temp_directory_path() / ("fgmcal-test-icd-sim-" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  json sc = test::read_json(fs::path(FGMCAL_SOURCE_DIR) / "tests/fixtures/icd_sim/edges.json");
  sc["truth_model"] = std::string(FGMCAL_SHARED_DATA_DIR) + "/models/IGRF14.shc";
  std::ofstream(dir / "scenario.json") << sc.dump(1);
  const auto r = test::run_command("/usr/bin/python3 " + std::string(FGMCAL_SHARED_DATA_DIR) + "/../tools/icd_sim.py " +
                                       (dir / "scenario.json").string() + " " + (dir / "pass").string(),
                                   false);
  EXPECT_EQ(r.status, 0) << r.out;
  // Cut the CDSM packets (APID 0x111) of the day out of the stream (CCSDS: 6-octet primary
  // header with the length, then the coarse time, ICD §3).
  const fs::path bin = dir / "pass/telemetry/pass.bin";
  std::ifstream in(bin, std::ios::binary);
  const std::string all((std::istreambuf_iterator<char>(in)), {});
  in.close();
  const auto y = sc["start"][0].get<int>(), m = sc["start"][1].get<int>(), d = sc["start"][2].get<int>();
  char date[16];
  std::snprintf(date, sizeof date, "%04d-%02d-%02d", y, m, d);
  const double t0 = time::TaiTime::parse_iso_utc(date).seconds_since_1958() + cut_day * 86400.0;
  std::string kept;
  std::size_t cut = 0;
  for (std::size_t i = 0; i + 10 <= all.size();) {
    const auto u = [&](std::size_t k) { return static_cast<unsigned>(static_cast<unsigned char>(all[i + k])); };
    const std::size_t len = 6 + ((u(4) << 8) | u(5)) + 1;
    const unsigned apid = ((u(0) << 8) | u(1)) & 0x7FFu;
    const double coarse = static_cast<double>((u(6) << 24) | (u(7) << 16) | (u(8) << 8) | u(9));
    if (apid == 0x111 && coarse >= t0 && coarse < t0 + 86400.0) {
      ++cut;
    } else {
      kept.append(all, i, len);
    }
    i += len;
  }
  EXPECT_GT(cut, 17000u);  // a day at 0.2 Hz: 17 280
  std::ofstream(bin, std::ios::binary | std::ios::trunc) << kept;
  return dir;
}

struct PipelineRun {
  std::map<std::string, std::string> products;  // date → CSV
  std::map<std::string, json> calibration;      // date → calibration JSON
};

PipelineRun run_pipeline(const fs::path& dir, const std::string& model, const std::string& apply) {
  const fs::path pass = dir / "pass";
  const fs::path work = dir / ("work-" + model + "-" + apply);
  config::Config c = test::local_config(pass, work, test::Sockets::inproc);
  c.paths.models = std::string(FGMCAL_SHARED_DATA_DIR) + "/models";
  c.euler.models = {"IGRF14.shc"};  // the pass's internal field (icd_sim.py's docstring)
  c.euler.model_nmax = 13;
  c.ingest.idle_complete_s = 0.5;
  c.products.format = "csv";
  c.calibration.model = model;
  c.calibration.apply = apply;
  c.validate();
  test::InProcessPipeline services(pass, c);
  auto settled = [&] {
    return test::days_complete_with_products(services.db, 4) && services.writer.plan(services.db, "", "", true).empty();
  };
  EXPECT_TRUE(services.step_until(settled)) << model << "/" << apply << ": products up to date before the time-out";
  PipelineRun r;
  for (const auto& p : services.db.products()) {
    // ICD §7: each file with its .sha256 sidecar in sha256sum's format.
    std::size_t sidecars = 0;
    for (const auto& f : p.files) {
      if (f.at("kind") != "sha256") continue;
      const fs::path side = f.at("path").get<std::string>();
      const auto check = test::run_command("cd '" + side.parent_path().string() + "' && sha256sum -c '" +
                                           side.filename().string() + "'");
      EXPECT_EQ(check.status, 0) << check.out;
      ++sidecars;
    }
    EXPECT_EQ(sidecars, 3u) << p.date;  // the product, the calibration CDF and its JSON
    r.products[p.date] = p.path;
    std::string cal = p.path;
    cal.replace(cal.rfind("FGM_LR_1B"), 9, "FGM_CAL_1B");
    cal.replace(cal.size() - 3, 3, "json");
    r.calibration[p.date] = test::read_json(cal);
  }
  return r;
}

struct DayFigures {
  double rms_nT = 0.0;         // calibration error of B_FGM, rms over rows and components
  double sigma_nT = 0.0;       // B_error's calibration part, rms over rows and components
  std::size_t rows = 0, bit2 = 0, bit3 = 0;
};

}  // namespace

TEST(IcdSimPass, WhatTheProductsApplyIsNeverWorseThanTheDailyFitsAndItsSigmaSaysSo) {
  const fs::path dir = make_pass("edges", 2);
  const json truth = test::read_json(dir / "pass/truth.json");
  const json sc = test::read_json(dir / "scenario.json");
  const auto pre = auxdata::Preflight::read((dir / "pass/preflight.json").string());
  const auto data = dataset::load({(dir / "pass/telemetry").string()});
  char start[16];
  std::snprintf(start, sizeof start, "%04d-%02d-%02d", sc["start"][0].get<int>(), sc["start"][1].get<int>(),
                sc["start"][2].get<int>());
  const double t_start = time::TaiTime::parse_iso_utc(start).seconds_since_1958();
  const auto S0 = truth["sensitivities"].get<std::array<double, 3>>();
  const auto drift = sc["sensitivity_drift_per_day"].get<std::array<double, 3>>();

  // The true parameters at t (icd_sim: S(t) = S·(1 + drift·days since the start); b, u constant).
  auto true_at = [&](double t) {
    calib::ScalarParameters p;
    for (int k = 0; k < 3; ++k) {
      p.offsets_nT[k] = truth["offsets_nT"][k].get<double>();
      p.sensitivities[k] = S0[k] * (1.0 + drift[k] * (t - t_start) / 86400.0);
      p.nonorthogonality_deg[k] = truth["nonorth_deg"][k].get<double>();
    }
    return p;
  };
  auto figures = [&](const std::string& csv) {
    DayFigures f;
    std::ifstream in(csv);
    double se = 0.0, ss = 0.0;
    for (std::string line; std::getline(in, line);) {
      if (line.empty() || line[0] == '#' || line.rfind("Timestamp", 0) == 0) continue;
      const auto c = test::split(line, ',');
      const double t = time::TaiTime::parse_iso_utc(c.at(0)).seconds_since_1958();
      const std::size_t i = dataset::lower_index(data.fgm, t - 1e-3);
      const auto& s = data.fgm.at(i);
      EXPECT_NEAR(s.t, t, 1e-3);
      const Eigen::Vector3d b_true =
          calib::calibrated_field(true_at(s.t), pre.apply(s.f_raw_nT, s.t_sensor_degC, s.t_electronics_degC),
                                  s.t_sensor_degC - pre.reference_temperature_sensor_degC, nullptr);
      // ICD §7.1's columns (products::kCsvHeader): B_FGM 7–9, B_error 13–15, Flags_B 25.
      const auto flags = std::stoul(c.at(25));
      for (int k = 0; k < 3; ++k) {
        se += std::pow(std::stod(c.at(7 + k)) - b_true[k], 2);
        ss += std::pow(std::stod(c.at(13 + k)), 2);
      }
      f.bit2 += (flags & 4u) ? 1 : 0;
      f.bit3 += (flags & 8u) ? 1 : 0;
      ++f.rows;
    }
    f.rms_nT = std::sqrt(se / (3.0 * f.rows));
    f.sigma_nT = std::sqrt(ss / (3.0 * f.rows));  // with the noise; its calibration part below
    return f;
  };

  std::map<std::string, PipelineRun> runs;
  for (const auto& [model, apply] : {std::pair{"daily", "best"}, std::pair{"spline", "curve"}, std::pair{"spline", "best"}})
    runs[std::string(model) + "/" + apply] = run_pipeline(dir, model, apply);

  std::printf("%-12s %-14s %10s %10s %8s %6s %6s  %s\n", "day", "run", "rms [nT]", "sigma [nT]", "err/sig", "bit2", "bit3",
              "scalar rule");
  std::map<std::string, std::vector<double>> z;  // error / σ of the calibration part, per run, per day
  for (const auto& [date, csv] : runs["daily/best"].products) {
    std::map<std::string, DayFigures> f;
    for (auto& [label, run] : runs) {
      ASSERT_TRUE(run.products.count(date)) << label << " " << date;
      f[label] = figures(run.products.at(date));
      const double noise = run.calibration.at(date)["product"]["dF_robust_sigma_nT"].get<double>();
      const double cal_sigma = std::sqrt(std::max(0.0, f[label].sigma_nT * f[label].sigma_nT - noise * noise));
      z[label].push_back(f[label].rms_nT / cal_sigma);
      std::printf("%-12s %-14s %10.4f %10.4f %8.2f %6zu %6zu  %s\n", date.c_str(), label.c_str(), f[label].rms_nT, cal_sigma,
                  z[label].back(), f[label].bit2, f[label].bit3,
                  run.calibration.at(date)["scalar"]["rule"].value("why", "").c_str());
    }
    // Never worse than the daily fits: at most their error plus their stated calibration σ (the two
    // are estimates of one truth from much the same data; the σ is the daily fit's own).
    const double daily_sigma = z["daily/best"].back() > 0.0 ? f["daily/best"].rms_nT / z["daily/best"].back() : 0.0;
    EXPECT_LE(f["spline/best"].rms_nT, f["daily/best"].rms_nT + daily_sigma) << date;
    // Flags_B bits 2 and 3 (ICD §7.2), under both calibration models: on every row of the day
    // without CDSM data (no scalar fit, hence no Euler segment of its own), on no other day's.
    const bool cut = date == time::TaiTime::from_seconds(static_cast<std::int64_t>(t_start) + 2 * 86400, 0.0).iso_utc(0).substr(0, 10);
    for (const auto& [label, run] : runs) {
      EXPECT_EQ(f[label].bit2, cut ? f[label].rows : 0u) << label << " " << date;
      EXPECT_EQ(f[label].bit3, cut ? f[label].rows : 0u) << label << " " << date;
    }
  }
  // The Euler angles applied (the segments' part of each day: the segment's own or the curve at
  // its middle, as the calibration product reports them) against the truth.
  std::map<std::string, std::vector<double>> ea, ez;  // arcsec; error / σ
  for (const auto& [label, run] : runs)
    for (const auto& [date, cal] : run.calibration)
      for (const auto& g : cal["euler_segments"]) {
        if (g["rows_applied"].get<std::size_t>() == 0) continue;
        for (int k = 0; k < 3; ++k) {
          const double e = (g["euler_deg"][k].get<double>() - truth["euler_deg"][k].get<double>()) * 3600.0;
          ea[label].push_back(e);
          ez[label].push_back(e / g["sigma_arcsec"][k].get<double>());
        }
      }
  auto rms_of = [](const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += x * x;
    return v.empty() ? NAN : std::sqrt(s / static_cast<double>(v.size()));
  };
  for (const auto& [label, v] : ea)
    std::printf("%s: Euler angles applied, rms error %.3f arcsec, rms of error/sigma %.2f (%zu values)\n", label.c_str(),
                rms_of(v), rms_of(ez[label]), v.size());
  // Never worse than the segments, within their σ (the rms of the daily run's σ).
  {
    double s = 0.0;
    std::size_t n = 0;
    for (const auto& [date, cal] : runs["daily/best"].calibration)
      for (const auto& g : cal["euler_segments"])
        for (int k = 0; k < 3; ++k, ++n) s += std::pow(g["sigma_arcsec"][k].get<double>(), 2);
    EXPECT_LE(rms_of(ea["spline/best"]), rms_of(ea["daily/best"]) + std::sqrt(s / static_cast<double>(n)));
    EXPECT_LT(rms_of(ez["spline/best"]), 3.0);
  }

  // The stated σ against the errors, over the days (four values a run: a loose band, the
  // many-seed statistics being the project's simulator's).
  for (const auto& [label, v] : z) {
    double s = 0.0;
    for (double x : v) s += x * x;
    const double rms = std::sqrt(s / static_cast<double>(v.size()));
    std::printf("%s: rms of error/sigma of B_FGM's calibration over the days %.2f\n", label.c_str(), rms);
    EXPECT_LT(rms, 3.0) << label;
  }
  if (!HasFailure()) fs::remove_all(dir);  // kept for a look when something failed
}
