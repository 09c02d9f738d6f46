// The calibrated product across midnight (issue: calibration as smooth
// functions of time). On a simulated mission whose instrument drifts smoothly
// (S by 1–2·10⁻⁵ a day, b by a few tenths of a nT a day, at each sample's
// time), the four services run in one process, once with daily fits and once
// with calibration.model = spline. The jump of the calibration at midnight is
// measured without the field or the noise: for the last sample of a day and
// the first of the next, Δ = B_FGM of the product − the same raw sample
// calibrated with the true parameters at its time; the jump is |Δ_after −
// Δ_before| (the field and the noise cancel in Δ, and the truth is smooth).
// The jump of the Euler angles applied is measured the same way on B_NEC:
// Δ = B_NEC of the product − R(q_NEC_CRF)·R(q)ᵀ·R(ε_true)ᵀ·B_FGM of the product,
// with q the star-tracker sample at the row's time: only the rotation's error
// is left in Δ.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "../support/inprocess.hpp"
#include "../support/process.hpp"
#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/pipeline/euler.hpp"
#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/pipeline/products.hpp"
#include "fgmcal/pipeline/scalar.hpp"
#include "fgmcal/products/writer.hpp"
#include "fgmcal/sim/scenario.hpp"
#include "fgmcal/spline/euler_spline.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using namespace fgmcal;

namespace {

struct Row {
  double t = 0.0;  // TAI s
  Eigen::Vector3d b_fgm, b_nec;
  Eigen::Vector4d q_nec_crf;
};

Row parse_row(const std::string& l) {
    std::stringstream ss(l);
    std::vector<std::string> f;
    for (std::string c; std::getline(ss, c, ',');) f.push_back(c);
    Row r;
    r.t = time::TaiTime::parse_iso_utc(f.at(0)).seconds_since_1958();
    // ICD §7.1's columns (products::kCsvHeader): B_FGM 7–9, B_NEC 10–12, q1..q4 19–22 (q4 scalar).
    r.b_fgm = {std::stod(f.at(7)), std::stod(f.at(8)), std::stod(f.at(9))};
    r.b_nec = {std::stod(f.at(10)), std::stod(f.at(11)), std::stod(f.at(12))};
    r.q_nec_crf = {std::stod(f.at(22)), std::stod(f.at(19)), std::stod(f.at(20)), std::stod(f.at(21))};  // scalar first here
    return r;
}

// Every row of a product CSV (ICD §7 columns).
std::vector<Row> rows_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<Row> rows;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#' || line.rfind("Timestamp", 0) == 0) continue;
    rows.push_back(parse_row(line));
  }
  return rows;
}

// The first and last rows of a product CSV.
std::pair<Row, Row> ends_of(const std::string& path) {
  const auto rows = rows_of(path);
  return {rows.front(), rows.back()};
}

// The pipeline on the simulation `dir` with the calibration model given; the product CSV per date.
void run_pipeline(const fs::path& dir, const std::string& model, const std::string& apply,
                  std::map<std::string, std::string>& out) {
  const fs::path work = dir / ("work-" + model + "-" + apply);
  config::Config c = test::local_config(dir, work, test::Sockets::inproc);
  c.ingest.idle_complete_s = 0.5;
  c.products.format = "csv";
  c.calibration.model = model;
  c.calibration.knot_spacing_days = 1.0;
  c.calibration.apply = apply;
  c.validate();
  test::InProcessPipeline services(dir, c);
  store::Store& db = services.db;
  products::Writer& writer = services.writer;
  auto settled = [&] {
    if (!test::days_complete_with_products(db, 3)) return false;
    if (model == "spline") {
      const auto sc = db.curves(store::Curve::scalar), ec = db.curves(store::Curve::euler);
      if (sc.empty() || sc.back().window_to != "2023-11-23") return false;
      const std::string end = store::euler_curve_window_end(db.euler_segments());
      if (end.empty() || ec.empty() || ec.back().window_to != end) return false;
    }
    return writer.plan(db, "", "", true).empty();  // every product up to date with what the store holds
  };
  EXPECT_TRUE(services.step_until(settled)) << model << ": products up to date before the time-out";
  for (const auto& p : db.products()) out[p.date] = p.path;
  if (model == "spline") {
    // The Euler curve's history: the latest fit over the window ending with the newest usable
    // segment, its records at the middle of the window's segments, the samples it was fitted from.
    const auto ec = db.curves(store::Curve::euler, true);
    EXPECT_TRUE(ec.back().usable) << ec.back().curve.dump();
    EXPECT_FALSE(ec.back().curve.contains("segments"));  // stored once, as the segment records
    const auto recs = db.euler_spline_segments();
    EXPECT_FALSE(recs.empty());
    for (const auto& r : recs) {
      EXPECT_EQ(r.revision, ec.back().revision) << r.start_utc;
      EXPECT_TRUE(r.record.value("usable", false)) << r.start_utc;
    }
    // The operators' view of the angles' curve: its value at each segment's middle.
    const auto t = test::run_command(std::string(FGMCAL_BIN_DIR) + "/fgmcal trend --db " + c.paths.database +
                                         " --param alpha --json --model spline",
                                     false);
    // (two points: it says there are too few for a trend, and exits non-zero)
    const auto tj = nlohmann::json::parse(t.out, nullptr, false);
    ASSERT_FALSE(tj.is_discarded()) << t.out;
    EXPECT_EQ(tj["n"].get<std::size_t>(), recs.size()) << t.out;
    for (const auto& g : db.euler_segments()) {
      long tag = -1;
      double tau = 0.0;
      const auto bins = spline::read_bins(c.euler_bins_file(g.start_utc), tag, tau);
      EXPECT_EQ(tag, g.source_revision) << g.start_utc;
      if (g.record.value("usable", false)) {
        EXPECT_EQ(tau, g.record.at("correlation_time_samples").get<double>()) << g.start_utc;
      }
      std::size_t items = 0;
      for (const auto& b : bins) items += b.items;
      EXPECT_EQ(items, g.record.at("n_used").get<std::size_t>()) << g.start_utc;  // the selected samples
    }
  }
  // The writer that planned all along keeps what it read of the history between plans; a fresh
  // one reads it all. They agree, also when the history changes under them.
  const auto same_plans = [&](const std::string& what) {
    products::Writer fresh(c);
    const auto a = writer.plan(db, "", "", true), b = fresh.plan(db, "", "", true);
    EXPECT_EQ(a.size(), b.size()) << model << ", " << what;
    for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
      EXPECT_EQ(a[i].date, b[i].date) << what;
      EXPECT_EQ(a[i].fingerprint, b[i].fingerprint) << what << " " << a[i].date;
      EXPECT_EQ(a[i].inputs, b[i].inputs) << what << " " << a[i].date;
    }
    return a.size();
  };
  EXPECT_EQ(same_plans("settled"), 0u);
  const store::EulerRecord seg = db.euler_segments().front();
  db.put_euler(seg);  // a new revision of the same record: the same inputs
  EXPECT_EQ(same_plans("a segment stored again"), 0u);
  store::EulerRecord moved = seg;
  moved.record["euler_deg"][0] = moved.record["euler_deg"][0].get<double>() + 1e-4;
  db.put_euler(moved);
  EXPECT_GE(same_plans("a segment's angles changed"), 1u);
  db.put_euler(seg);  // back: the inputs of the products on disk
  EXPECT_EQ(same_plans("the segment restored"), 0u);
  if (model == "spline") {
    // A curve refitted to the same coefficients names the same inputs.
    auto last = db.curves(store::Curve::scalar, true).back();
    db.put_curve(store::Curve::scalar, last, {});
    EXPECT_EQ(same_plans("a curve stored again"), 0u);
  }
  const auto p = db.products().back();
  fs::rename(p.path, p.path + ".away");  // a product gone from disk is due again
  EXPECT_EQ(same_plans("a product gone"), 1u);
  {
    // A writer that lets inputs settle holds the due day back until they have been the same for
    // its settle time (the day's inputs are those of its recorded version: no new version).
    products::Writer settling(c);
    settling.set_settle(0.3);
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_TRUE(settling.plan(db).empty());
    ASSERT_TRUE(settling.next_settled());
    EXPECT_GE(*settling.next_settled() - t0, 290ms);
    std::this_thread::sleep_until(*settling.next_settled() + 10ms);
    const auto due = settling.plan(db);
    ASSERT_EQ(due.size(), 1u);
    EXPECT_EQ(due[0].date, p.date);
    EXPECT_EQ(due[0].calibration_version, p.calibration_version);
    EXPECT_FALSE(settling.next_settled());
  }
  {
    // Pages of a plan (the products service's, a few days at a time): each starts after the last
    // day of the one before, so a day that keeps failing does not hold back the days after it.
    const auto q = db.products().front();
    fs::rename(q.path, q.path + ".away");
    const auto first = writer.plan(db, "", "", true, 1);
    ASSERT_EQ(first.size(), 1u);
    EXPECT_EQ(first[0].date, q.date);
    const auto second = writer.plan(db, first[0].date + "~", "", true, 1);
    ASSERT_EQ(second.size(), 1u);
    EXPECT_EQ(second[0].date, p.date);
    EXPECT_TRUE(writer.plan(db, second[0].date + "~", "", true, 1).empty());
    fs::rename(q.path + ".away", q.path);
  }
  fs::rename(p.path + ".away", p.path);
  EXPECT_EQ(same_plans("the product back"), 0u);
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

  // The rotation's error in B_NEC at a row (the star-tracker sample at its time: no interpolation).
  const auto euler_true = rotation::dcm_from_euler323_deg({F.euler_deg[0], F.euler_deg[1], F.euler_deg[2]});
  auto rotation_error = [&](const Row& r) {
    const std::size_t i = dataset::lower_index(data.asc, r.t - 1e-3);
    const auto& a = data.asc.at(i);
    EXPECT_NEAR(a.t, r.t, 1e-3) << "a star-tracker sample at the row's time";
    const rotation::Quaternion q{a.q[0], a.q[1], a.q[2], a.q[3]};
    const rotation::Quaternion qn{r.q_nec_crf[0], r.q_nec_crf[1], r.q_nec_crf[2], r.q_nec_crf[3]};
    const Eigen::Vector3d ref =
        rotation::dcm_from_quaternion(qn) * (rotation::dcm_from_quaternion(q).transpose() * (euler_true.transpose() * r.b_fgm));
    return Eigen::Vector3d(r.b_nec - ref);
  };

  // Knots a day apart on three days: curves that follow the drift within each day, but each is
  // less precise by its own σ than the day's fit (36 coefficients from three days). The rule of
  // calibration.apply = best then applies the daily fits; `curve` applies the curves regardless
  // (the continuity measured here).
  std::map<std::string, double> worst, worst_euler, rms;
  for (const auto& [model, apply] : {std::pair{"daily", "best"}, std::pair{"spline", "curve"}, std::pair{"spline", "best"}}) {
    std::map<std::string, std::string> files;
    const std::string label = std::string(model) + "/" + apply;
    run_pipeline(dir, model, apply, files);
    ASSERT_EQ(files.size(), 3u) << model;
    for (const auto& [a, b] : {std::pair{"2023-11-20", "2023-11-21"}, std::pair{"2023-11-21", "2023-11-22"}}) {
      const Row before = ends_of(files.at(a)).second, after = ends_of(files.at(b)).first;
      ASSERT_LT(after.t - before.t, 2.5) << "adjacent samples across midnight";
      const Eigen::Vector3d jump = (after.b_fgm - truth_at(after.t)) - (before.b_fgm - truth_at(before.t));
      std::printf("%s: calibration jump at %s/%s midnight %.4f nT (%+.4f %+.4f %+.4f)\n", label.c_str(), a, b,
                  jump.norm(), jump[0], jump[1], jump[2]);
      worst[label] = std::max(worst[label], jump.norm());
      const Eigen::Vector3d ej = rotation_error(after) - rotation_error(before);
      std::printf("%s: Euler-angle jump in B_NEC at %s/%s midnight %.4f nT (%+.4f %+.4f %+.4f)\n", label.c_str(), a, b,
                  ej.norm(), ej[0], ej[1], ej[2]);
      worst_euler[label] = std::max(worst_euler[label], ej.norm());
    }
    // The calibration error over every row, against the true parameters at the row's time.
    double sum = 0.0;
    std::size_t n = 0;
    for (const auto& [date, path] : files)
      for (const Row& r : rows_of(path)) {
        sum += (r.b_fgm - truth_at(r.t)).squaredNorm();
        ++n;
      }
    rms[label] = std::sqrt(sum / static_cast<double>(n));
    std::printf("%s: rms calibration error of B_FGM %.4f nT over %zu rows\n", label.c_str(), rms[label], n);
    if (std::string(model) == "spline") {
      for (const auto& [date, path] : files) {
        std::string cal = path;
        cal.replace(cal.rfind("FGM_LR_1B"), 9, "FGM_CAL_1B");
        cal.replace(cal.size() - 3, 3, "json");
        const nlohmann::json j = test::read_json(cal);
        std::printf("%s %s: scalar rule %s\n", label.c_str(), date.c_str(), j["scalar"]["rule"].dump().c_str());
      }
    }
    if (label == "spline/curve") {
      // The products name the curves they apply.
      for (const auto& [date, path] : files) {
        std::string cal = path;  // the calibration product beside it (ICD §7 names)
        cal.replace(cal.rfind("FGM_LR_1B"), 9, "FGM_CAL_1B");
        cal.replace(cal.size() - 3, 3, "json");
        const nlohmann::json j = test::read_json(cal);
        EXPECT_EQ(j["scalar"]["model"], "spline") << date;
        EXPECT_EQ(j["euler"]["model"], "spline") << date;
      }
    }
  }
  // The figures: at most 0.01 nT with the spline, at least 0.1 nT with daily fits (drift of S
  // 2·10⁻⁵ a day at 40–50 µT: about 1 nT from one day's mean to the next).
  EXPECT_LE(worst["spline/curve"], 0.01);
  EXPECT_GE(worst["daily/best"], 0.1);
  // What the products apply by default is never worse than the daily fits. Here the curves follow the
  // drift within each day, which the daily fits cannot: each curve fits its days' pairs better than
  // the days' own fits by far more than noise can (Δχ² < 0), and the rule applies them although
  // their stated σ is larger than the daily fits' (0.039 against 0.465 nT rms on the 2-core machine):
  // the default gets what the curves give, within a tenth.
  EXPECT_LE(rms["spline/best"], rms["daily/best"] + 1e-4);
  EXPECT_LE(rms["spline/best"], 1.1 * rms["spline/curve"]);
  // The Euler curve is continuous too: what is left is the curve's error vector (≈ 1 arcsec, 0.2 nT)
  // turning with the NEC frame and the field over the 2 s between the rows (0.13°: ≈ 0.001 nT) and
  // the CSV's rounding (10⁻⁴ nT). The segments step by their estimation error, about 1 arcsec
  // (0.2 nT), which has no lower bound, so their figure is only printed.
  EXPECT_LE(worst_euler["spline/curve"], 0.01);
  fs::remove_all(dir);
}
