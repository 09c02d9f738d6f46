// Euler angles on simulated passes: the geometry chain against an
// independent construction, accuracy and σ with night selection and the
// external terms, and the local-time periodicity over a long mission.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <mutex>

#include "../support/models.hpp"
#include "../support/sim.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/sim/environment.hpp"
#include "fgmcal/spline/euler_spline.hpp"
#include "fgmcal/spline/scalar_spline.hpp"

using namespace fgmcal;
using nlohmann::json;

namespace {

struct Mission {
  dataset::Dataset data;
  auxdata::Preflight pre;
  auxdata::GeomagneticIndices idx;
  json truth;
};

Mission simulate(const std::string& name, int days, double rate, std::uint64_t seed, json sc = json::object()) {
  sc["swarm"] = {{"enabled", false}};
  sc["faults"] = test::no_faults();
  const auto dir = test::run_sim(name, days, rate, seed, sc);
  Mission m;
  m.data = dataset::load({(dir / "telemetry").string()});
  m.pre = auxdata::Preflight::read((dir / "preflight.json").string());
  m.idx.add_folder((dir / "indices").string());
  m.truth = test::read_json(dir / "truth.json");
  std::filesystem::remove_all(dir);
  return m;
}

geomag::FieldModel reference() { return test::chaos_reference(); }

}  // namespace

TEST(EulerOnSimulation, GeometryChainAgainstAnIndependentConstruction) {
  const Mission m = simulate("euler-geom", 1, 0.1, 7);
  const auto days = calib::calibrate_days(m.data, m.pre, {});
  const auto scalar = calib::parameters_by_day(days);
  const auto model = reference();
  euler::GeometryStats st;
  const double t0 = m.data.fgm.front().t;
  const auto s = euler::build_samples(m.data, scalar, m.pre, model, m.idx, t0, t0 + 86400, {}, st);
  ASSERT_EQ(s.size(), m.data.fgm.size());
  for (std::size_t i = 0; i < s.size(); i += 997) {
    const auto& x = s[i];
    // Independent: ERFA's full eraC2t06a (not the cached chain), the ICD quaternion
    // matrix typed in, the model at one point, NEC → ITRF by hand.
    const auto q = m.data.asc[dataset::lower_index(m.data.asc, x.t)].q;
    const double q0 = q[0], q1 = q[1], q2 = q[2], q3 = q[3];
    euler::Mat3 Rq;
    Rq << 1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2), 2 * (q1 * q2 - q0 * q3),
        1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 + q0 * q1), 2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1),
        1 - 2 * (q1 * q1 + q2 * q2);
    const auto w = static_cast<std::int64_t>(x.t);
    const euler::Mat3 C = frames::dcm_itrf_from_crf(time::TaiTime::from_seconds(w, x.t - w));
    const frames::Spherical sp = frames::spherical_from_cartesian(x.r_itrf_m);
    const auto b = model.at({x.mjd2000, sp.r / 1000.0, sp.theta, sp.phi}, {1, 60, false});
    const double st_ = std::sin(sp.theta), ct = std::cos(sp.theta), sph = std::sin(sp.phi), cph = std::cos(sp.phi);
    const euler::Vec3 r_hat(st_ * cph, st_ * sph, ct), th_hat(ct * cph, ct * sph, -st_), ph_hat(-sph, cph, 0);
    const euler::Vec3 b_itrf = b.r * r_hat + b.theta * th_hat + b.phi * ph_hat;
    const euler::Vec3 b_asc = Rq * C.transpose() * b_itrf;
    const euler::Vec3 ours = x.dcm_asc_itrf * x.b_model_itrf;
    // Cached C2T (< 1e-11 rad) and the batch model (< 1e-6 nT): 1e-5 nT of 50 µT.
    EXPECT_LT((ours - b_asc).norm(), 1e-5) << i;
    // With the true angles and the simulator's external field added, the
    // measurement matches on the night side (no dayside ionosphere there) to
    // the noise: attitude 3″ ≈ 0.6 nT per axis, FGM 0.1 nT; 5 nT is > 5σ.
    if (x.lt_h > 21.0 || x.lt_h < 3.0) {
      const auto e = m.truth["euler_deg"].get<std::array<double, 3>>();
      const double d = fgmcal::frames::kDegToRad;
      const euler::Mat3 R = rotation::dcm_from_euler323({e[0] * d, e[1] * d, e[2] * d});
      const auto field = sim::Scenario::from_json(m.truth["scenario"]).field;
      const euler::Vec3 ext = sim::external_field_itrf(field, m.idx.dst(x.mjd2000), x.r_itrf_m);
      EXPECT_LT((R * (b_asc + Rq * C.transpose() * ext) - x.b_fgm).norm(), 5.0) << i;
    }
  }
  // Decimated (the inversion's 30 s): rows computed one by one and the model synthesised at
  // the samples kept give the samples of the whole-day build at those times. Geometry bit for
  // bit; the model to 1e-6 nT (the batch model's bound above): at 0.1 Hz the whole day's
  // samples fall on or next to the along-track model's nodes (10 s apart), where its cubic
  // equals the synthesis to rounding (1e-8 nT seen), and the decimated ones are synthesised.
  euler::GeometryOptions dec;
  dec.min_spacing_s = 30.0;
  euler::GeometryStats sd;
  const auto k = euler::build_samples(m.data, scalar, m.pre, model, m.idx, t0, t0 + 86400, dec, sd);
  ASSERT_GT(k.size(), s.size() / 4);
  ASSERT_LT(k.size(), s.size() / 2);
  EXPECT_EQ(sd.decimated + sd.built, sd.fgm);
  std::size_t j = 0;
  for (const auto& x : k) {
    while (j < s.size() && s[j].t < x.t) ++j;
    ASSERT_LT(j, s.size());
    ASSERT_EQ(s[j].t, x.t);
    EXPECT_EQ(s[j].r_itrf_m, x.r_itrf_m);
    EXPECT_EQ(s[j].b_fgm, x.b_fgm);
    EXPECT_EQ(s[j].dcm_asc_itrf, x.dcm_asc_itrf);
    EXPECT_LT((s[j].b_model_itrf - x.b_model_itrf).norm(), 1e-6) << x.t;
  }
}

TEST(EulerOnSimulation, TwoDaysNightAndDstWithinTwoArcsec) {
  std::array<double, 3> sum2{};
  int n = 0;
  for (std::uint64_t seed : {41u, 42u, 43u}) {
    json sc;
    sc["orbit"] = {{"raan_deg", 60.0 * static_cast<double>(seed)}};
    const Mission m = simulate("euler-2d", 2, 1.0, seed, sc);
    const auto scalar = calib::parameters_by_day(calib::calibrate_days(m.data, m.pre, {}));
    euler::RunOptions o;
    o.segment_days = 2.0;
    o.euler.external_dst = true;
    const json j = euler::run(m.data, scalar, m.pre, reference(), m.idx, o);
    ASSERT_EQ(j["segments"].size(), 1u);
    const auto& s = j["segments"][0];
    ASSERT_TRUE(s["usable"].get<bool>());
    const auto truth = m.truth["euler_deg"].get<std::array<double, 3>>();
    for (int k = 0; k < 3; ++k) {
      const double err = (s["euler_deg"][k].get<double>() - truth[k]) * 3600.0;
      const double sig = s["sigma_arcsec"][k].get<double>();
      std::printf("seed %llu angle %d: error %.3f″, sigma %.3f″\n", static_cast<unsigned long long>(seed), k, err, sig);
      EXPECT_LT(std::abs(err), 2.0);
      sum2[k] += (err / sig) * (err / sig);
    }
    ++n;
    // Validation outputs are there and sane: F residual at the noise level.
    EXPECT_LT(j["residuals"]["model"]["F"]["rms"].get<double>(), 0.2);
    EXPECT_GT(j["residuals"]["vfm"]["N"]["n"].get<int>(), 1000);
  }
  // σ consistent with the error: 9 normalised errors, rms within a factor 2.5 of 1.
  const double ratio = std::sqrt((sum2[0] + sum2[1] + sum2[2]) / (3.0 * n));
  std::printf("rms of error/sigma: %.2f\n", ratio);
  EXPECT_LT(ratio, 2.5);
  EXPECT_GT(ratio, 0.25);
}

TEST(EulerOnSimulation, LocalTimePrecessionShowsInTheSeries) {
  // 120 days at one sample per 20 s, paper selection, 3-day segments: the
  // dayside fields leak into the angles as the orbit's local time precesses.
  const Mission m = simulate("euler-120", 120, 0.05, 9);
  calib::DailyOptions dopt;
  dopt.scalar.min_pairs = 2000;
  const auto days = calib::calibrate_days(m.data, m.pre, dopt);
  const auto scalar = calib::parameters_by_day(days);
  euler::RunOptions o;
  o.segment_days = 3.0;
  o.selection = euler::Selection::preset("paper");
  o.selection_name = "paper";
  o.euler.min_samples = 300;
  std::map<double, spline::EulerColumns> kept;  // each segment's selected samples, for part 2
  o.on_samples = [&](double start, const std::vector<euler::VectorSample>& v) {
    spline::EulerColumns c(o.euler.external_dst, o.euler.q1_induction);
    c.append_selected(v);
    static std::mutex mx;
    std::lock_guard<std::mutex> lock(mx);
    kept.emplace(start, std::move(c));
  };
  const json j = euler::run(m.data, scalar, m.pre, reference(), m.idx, o);
  const double period = m.truth["orbit"]["local_time_precession_period_days"].get<double>();
  std::printf("precession period %.2f d; periodogram: %s\n", period, j["periodogram"].dump().c_str());
  // β and γ carry the dayside bias; α's share is small against its noise (see the note in docs/euler.md).
  EXPECT_NEAR(j["periodogram"]["beta"]["period_days"].get<double>(), period, 3.0);
  EXPECT_NEAR(j["periodogram"]["gamma"]["period_days"].get<double>(), period, 3.0);
  EXPECT_LT(j["periodogram"]["gamma"]["false_alarm"].get<double>(), 0.01);

  // Part 2, the evidence behind calibration.model's default: on the same mission, the B-splines
  // (knots 10 days apart, the default) against the daily fits and the segments, each compared with
  // the truth: the instrument of each day at 12:00 UTC, the constant angles.
  const double t_begin = dataset::day_start_tai(days.front().day_mjd2000);
  const double t_end = dataset::day_start_tai(days.back().day_mjd2000 + 1.0);
  spline::ScalarSplineOptions so;
  so.scalar = dopt.scalar;
  const spline::PairColumns cols = spline::pair_columns(m.data, m.pre, days, dopt);
  const spline::ScalarSplineResult sc = spline::calibrate_scalar_spline(cols, t_begin, t_end, so);
  ASSERT_TRUE(sc.fit.usable) << sc.fit.reason;
  const auto sdays = spline::spline_days(sc, cols, days);
  std::map<std::string, json> truth_of;
  for (const auto& d : m.truth["per_day"]) truth_of[d["date"].get<std::string>()] = d;
  double ss_daily_S = 0, ss_spline_S = 0, ss_daily_b = 0, ss_spline_b = 0;
  int n_days = 0;
  for (std::size_t i = 0; i < days.size(); ++i) {
    if (!days[i].fit.usable || !sdays[i].fit.usable) continue;
    const json& t = truth_of.at(days[i].date);
    for (int k = 0; k < 3; ++k) {
      const double S = t["sensitivities"][k].get<double>(), b = t["offsets_nT"][k].get<double>();
      ss_daily_S += std::pow((days[i].fit.parameters.sensitivities[k] - S) * 1e6, 2);
      ss_spline_S += std::pow((sdays[i].fit.parameters.sensitivities[k] - S) * 1e6, 2);
      ss_daily_b += std::pow(days[i].fit.parameters.offsets_nT[k] - b, 2);
      ss_spline_b += std::pow(sdays[i].fit.parameters.offsets_nT[k] - b, 2);
    }
    ++n_days;
  }
  ASSERT_GT(n_days, 100);
  const double rd_S = std::sqrt(ss_daily_S / (3 * n_days)), rs_S = std::sqrt(ss_spline_S / (3 * n_days));
  const double rd_b = std::sqrt(ss_daily_b / (3 * n_days)), rs_b = std::sqrt(ss_spline_b / (3 * n_days));
  std::printf("scalar, rms error over %d days: S daily %.3f ppm, spline %.3f ppm; b daily %.4f nT, spline %.4f nT\n", n_days,
              rd_S, rs_S, rd_b, rs_b);

  spline::EulerColumns all(o.euler.external_dst, o.euler.q1_induction);
  for (auto& [start, c] : kept) all.append(c);
  spline::EulerSplineOptions eo;
  eo.euler = o.euler;
  const spline::EulerSplineResult ec = spline::estimate_euler_spline(all, t_begin, t_end, eo);
  ASSERT_TRUE(ec.fit.usable) << ec.fit.reason;
  const auto te = m.truth["euler_deg"].get<std::array<double, 3>>();
  double ss_seg = 0, ss_spl = 0;
  int n_seg = 0;
  for (const auto& g : j["segments"]) {
    if (!g["usable"].get<bool>()) continue;
    const double a = time::TaiTime::parse_iso_utc(g["start_utc"].get<std::string>()).seconds_since_1958();
    const double b = time::TaiTime::parse_iso_utc(g["end_utc"].get<std::string>()).seconds_since_1958();
    const euler::EulerResult r = ec.at(0.5 * (a + b));
    for (int k = 0; k < 3; ++k) {
      ss_seg += std::pow((g["euler_deg"][k].get<double>() - te[k]) * 3600.0, 2);
      ss_spl += std::pow((r.euler_deg[k] - te[k]) * 3600.0, 2);
    }
    ++n_seg;
  }
  ASSERT_GT(n_seg, 30);
  const double r_seg = std::sqrt(ss_seg / (3 * n_seg)), r_spl = std::sqrt(ss_spl / (3 * n_seg));
  std::printf("Euler angles, rms error over %d segments: segments %.3f arcsec, spline %.3f arcsec\n", n_seg, r_seg, r_spl);
  // The spline pools ~3 segments per knot interval: its noise is smaller; what both keep is the
  // dayside bias that follows the precession (52 days, resolved by 10-day knots). Strictly smaller
  // errors are the claim behind the default; the size of the gain is in docs/calibration.md.
  EXPECT_LT(rs_S, rd_S);
  EXPECT_LT(rs_b, rd_b);
  EXPECT_LT(r_spl, r_seg);
}

// A σ is a promise: over ten independent two-day passes (1 Hz, the simulator's default
// scenario: dayside Sq and EEJ fields, magnetospheric field with its Dst part, lithosphere
// beyond the reference's degree, noise and link faults; night selection, Dst terms), the
// error of each angle divided by its σ has an rms between 0.5 and 2. The σ with the
// along-track correlation of the residuals is the one held to it; it is never below the
// formal one. Seeds 201–210, each with its own orbit plane.
TEST(EulerOnSimulation, SigmaIsHonestOverTenSeeds) {
  std::array<double, 3> z2{}, z2_spline{}, z2_bins{};
  int n = 0, n_spline = 0;
  double worst_bins = 0.0, worst_bound = 0.0, ss_bins = 0.0;
  int n_bins = 0;
  for (std::uint64_t seed = 201; seed <= 210; ++seed) {
    json sc;
    sc["swarm"] = {{"enabled", false}};
    sc["orbit"] = {{"raan_deg", 36.0 * static_cast<double>(seed - 200)}};
    const auto dir = test::run_sim("euler-sigma", 2, 1.0, seed, sc);
    const auto data = dataset::load({(dir / "telemetry").string()});
    const auto pre = auxdata::Preflight::read((dir / "preflight.json").string());
    auxdata::GeomagneticIndices idx;
    idx.add_folder((dir / "indices").string());
    const json truth = test::read_json(dir / "truth.json");
    std::filesystem::remove_all(dir);
    const auto scalar = calib::parameters_by_day(calib::calibrate_days(data, pre, {}));
    euler::RunOptions o;
    o.segment_days = 2.0;
    o.euler.external_dst = true;
    // The same selected samples for the spline (one cubic over the pass: some passes have a day of storm
    // with no selected sample, so a knot a day would leave coefficients undetermined).
    spline::EulerColumns cols(true, o.euler.q1_induction);
    o.on_samples = [&](double, const std::vector<euler::VectorSample>& v) { cols.append_selected(v); };
    const json j = euler::run(data, scalar, pre, reference(), idx, o);
    ASSERT_EQ(j["segments"].size(), 1u);
    const auto& s = j["segments"][0];
    ASSERT_TRUE(s["usable"].get<bool>()) << s.dump();
    const auto t = truth["euler_deg"].get<std::array<double, 3>>();
    {
      const double t0 = time::TaiTime::parse_iso_utc(s["start_utc"].get<std::string>()).seconds_since_1958();
      const double t1 = time::TaiTime::parse_iso_utc(s["end_utc"].get<std::string>()).seconds_since_1958();
      spline::EulerSplineOptions so;
      so.knot_spacing_days = 2.0;
      const spline::EulerSplineResult sp = spline::estimate_euler_spline(cols, t0, t1, so);
      ASSERT_TRUE(sp.fit.usable) << sp.fit.reason;
      // At the samples' mean time and at the middle of the pass (the truth is constant).
      double mean_t = 0.0;
      for (std::size_t i = 0; i < cols.size(); ++i) mean_t += cols.t(i) / static_cast<double>(cols.size());
      // The same curve from the samples linearized at the segment's fit, as the Euler service
      // fits its windows (bins of 6 h, the segment's τ).
      euler::EulerResult at;
      at.usable = true;
      for (int k = 0; k < 3; ++k) at.euler_deg[k] = s["euler_deg"][k].get<double>();
      const char* ext[6] = {"q10", "q11", "s11", "q10_dst", "q11_dst", "s11_dst"};
      for (int k = 0; k < 6; ++k) at.external_nT[k] = s["external_nT"][ext[k]].get<double>();
      const auto bins = spline::linearize_samples(cols, at, t0, t1, o.euler);
      std::vector<const spline::LinearizedBin*> bp;
      for (const auto& b : bins) bp.push_back(&b);
      const spline::EulerSplineResult sb = spline::estimate_euler_spline(
          bp, true, o.euler.q1_induction, s["correlation_time_samples"].get<double>(), t0, t1, so);
      ASSERT_TRUE(sb.fit.usable) << sb.fit.reason;
      worst_bound = std::max(worst_bound, sb.linearization_bound_nT);
      for (double tm : {mean_t, 0.5 * (t0 + t1)}) {
        const euler::EulerResult r = sp.at(tm), rb = sb.at(tm);
        for (int k = 0; k < 3; ++k) {
          const double err = (r.euler_deg[k] - t[k]) * 3600.0, err_b = (rb.euler_deg[k] - t[k]) * 3600.0;
          std::printf("  spline at %+.0f s: angle %d error %+.3f″, σ %.3f″ (τ %.2f); from bins %+.3f″, σ %.3f″\n",
                      tm - 0.5 * (t0 + t1), k, err, r.sigma_correlated_arcsec[k], r.correlation_time, err_b,
                      rb.sigma_correlated_arcsec[k]);
          z2_spline[k] += (err / r.sigma_correlated_arcsec[k]) * (err / r.sigma_correlated_arcsec[k]);
          z2_bins[k] += (err_b / rb.sigma_correlated_arcsec[k]) * (err_b / rb.sigma_correlated_arcsec[k]);
          worst_bins = std::max(worst_bins, std::abs(err_b - err) / r.sigma_arcsec[k]);
          ss_bins += std::pow((err_b - err) / r.sigma_arcsec[k], 2);
          ++n_bins;
        }
        ++n_spline;
      }
    }
    for (int k = 0; k < 3; ++k) {
      const double err = (s["euler_deg"][k].get<double>() - t[k]) * 3600.0;
      const double sig = s["sigma_correlated_arcsec"][k].get<double>();
      EXPECT_GE(sig, s["sigma_arcsec"][k].get<double>());
      std::printf("seed %llu angle %d: error %+.3f″, σ %.3f″ (formal %.3f″, τ %.2f)\n", static_cast<unsigned long long>(seed), k,
                  err, sig, s["sigma_arcsec"][k].get<double>(), s["correlation_time_samples"].get<double>());
      z2[k] += (err / sig) * (err / sig);
    }
    ++n;
  }
  for (int k = 0; k < 3; ++k) {
    const double rms = std::sqrt(z2[k] / n);
    std::printf("angle %d: rms of error/σ over %d passes %.2f\n", k, n, rms);
    EXPECT_GT(rms, 0.5) << "angle " << k << ": σ too large";
    EXPECT_LT(rms, 2.0) << "angle " << k << ": σ too small";
    // The spline's σ (20 values an angle, two per pass, correlated within a pass).
    const double rs = std::sqrt(z2_spline[k] / n_spline);
    std::printf("angle %d: spline, rms of error/σ over %d values %.2f\n", k, n_spline, rs);
    EXPECT_GT(rs, 0.5) << "angle " << k << ": spline σ too large";
    EXPECT_LT(rs, 2.0) << "angle " << k << ": spline σ too small";
    const double rb = std::sqrt(z2_bins[k] / n_spline);
    std::printf("angle %d: spline from bins, rms of error/σ over %d values %.2f\n", k, n_spline, rb);
    EXPECT_GT(rb, 0.5) << "angle " << k << ": σ of the spline from bins too large";
    EXPECT_LT(rb, 2.0) << "angle " << k << ": σ of the spline from bins too small";
  }
  // The curve from bins against the fit of the samples: what the bins leave out is the
  // re-weighting at the curve (the weights and scale are the segment's fit's, and here the
  // curve is a cubic over the pass against the segment's constant). Measured on these seeds:
  // 0.16 rms, 0.34 at most, in formal σ (the correlated σ users get is larger). Allowed: 0.2
  // and 0.5; the σ of the curve from bins passes the same 0.5–2 test as the others.
  const double rms_bins = std::sqrt(ss_bins / std::max(n_bins, 1));
  std::printf("spline from bins against the fit of the samples: rms difference %.3f, largest %.3f formal σ; bound %.2g nT\n",
              rms_bins, worst_bins, worst_bound);
  EXPECT_LT(rms_bins, 0.2);
  EXPECT_LT(worst_bins, 0.5);
  EXPECT_LT(worst_bound, 1e-3);
}

// The residuals correlated as real ones are: the reference model to degree 16 against the
// simulation's internal field to degree 60 (the lithosphere beyond the model: nT over hundreds
// of kilometres along the track), with the simulation's ring current and its induced part, at
// 0.5 Hz, night selection (the default). The segments' correlated σ must still be honest.
// Measured on these seeds (2-core machine): rms of error/σ 1.03, 0.97, 0.64, τ 45–70.
// With the `paper` selection (dayside passes kept) the same passes give 0.79, 5.00, 3.07: the
// dayside fields bias β and γ alike in every orbit of a pass (the same local time), which no
// σ from the residuals' scatter can show (docs/calibration.md); that is not tested here.
TEST(EulerOnSimulation, SigmaIsHonestWithUnmodelledFieldsOverTenSeeds) {
  std::array<double, 3> z2{};
  int n = 0;
  for (std::uint64_t seed = 221; seed <= 230; ++seed) {
    const Mission m = simulate("euler-sigma-unmodelled", 2, 0.5, seed,
                               {{"orbit", {{"raan_deg", 36.0 * static_cast<double>(seed - 220)}}}});
    euler::RunOptions o;
    o.segment_days = 2.0;
    o.euler.external_dst = true;
    o.geometry.model_nmax = 16;
    const json j = euler::run(m.data, calib::parameters_by_day(calib::calibrate_days(m.data, m.pre, {})), m.pre, reference(), m.idx, o);
    ASSERT_EQ(j["segments"].size(), 1u);
    const auto& s = j["segments"][0];
    if (!s["usable"].get<bool>()) continue;  // a storm over the pass: nothing selected
    const auto t = m.truth["euler_deg"].get<std::array<double, 3>>();
    for (int k = 0; k < 3; ++k) {
      const double err = (s["euler_deg"][k].get<double>() - t[k]) * 3600.0;
      const double sig = s["sigma_correlated_arcsec"][k].get<double>();
      std::printf("seed %llu angle %d: error %+.3f″, σ %.3f″ (formal %.3f″, τ %.1f)\n", static_cast<unsigned long long>(seed), k,
                  err, sig, s["sigma_arcsec"][k].get<double>(), s["correlation_time_samples"].get<double>());
      z2[k] += (err / sig) * (err / sig);
    }
    ++n;
  }
  ASSERT_GE(n, 8);
  for (int k = 0; k < 3; ++k) {
    const double rms = std::sqrt(z2[k] / n);
    std::printf("angle %d: rms of error/σ over %d passes %.2f\n", k, n, rms);
    // Ten values an angle: the 0.5–2 band of an honest σ (rms of ten N(0,1) lies in 0.55–1.45 at 99 %).
    EXPECT_GT(rms, 0.5) << "angle " << k << ": σ too large";
    EXPECT_LT(rms, 2.0) << "angle " << k << ": σ too small";
  }
}
