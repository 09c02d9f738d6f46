// The scalar calibration as B-splines in time (spline/scalar_spline.hpp): the
// basis, the fit against a known smoothly drifting truth, its σ over many
// seeds, and the JSON that carries the curve.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/spline/bspline.hpp"
#include "fgmcal/spline/scalar_spline.hpp"

using namespace fgmcal;
using fgmcal::frames::kPi;

namespace {

constexpr double kDeg = frames::kDegToRad;
constexpr double kDay0 = 8700.0;  // MJD2000 of the first day (2023-10-27)

// A smoothly varying instrument (what the spline should follow): S drifts by
// about 100 ppm over 120 days and follows the daily-mean sensor temperature,
// which varies with the ~52-day precession of the orbit's local time as in the
// simulator's scenario (4 °C, 2e-6 per °C); the offsets drift by a few tenths
// of a nT; the angles are constant (Table 1 of the source paper).
struct SmoothTruth {
  Eigen::Vector3d S0{0.9997, 0.9992, 0.9993};
  Eigen::Vector3d drift_per_120d{-1.0e-4, -0.6e-4, -0.8e-4};
  Eigen::Vector3d ks_daily_mean{2.0e-6, 1.5e-6, 1.8e-6};
  Eigen::Vector3d b0{-39.53, -1.54, -4.08};
  Eigen::Vector3d b_drift_per_day{0.002, -0.001, 0.0015};
  Eigen::Vector3d u_deg{-0.0118, -0.0005, 0.0248};

  [[nodiscard]] double temperature_mean(double day) const { return 20.0 + 4.0 * std::sin(2 * kPi * day / 52.0 + 0.7); }
  [[nodiscard]] calib::ScalarParameters at(double day) const {
    calib::ScalarParameters p;
    for (int i = 0; i < 3; ++i) {
      p.sensitivities[i] = S0[i] * (1.0 + drift_per_120d[i] * day / 120.0) +
                           ks_daily_mean[i] * (temperature_mean(day) - 20.0);
      p.offsets_nT[i] = b0[i] + b_drift_per_day[i] * day;
      p.nonorthogonality_deg[i] = u_deg[i];
    }
    return p;
  }
};

// Pairs every `cadence_s` over `days` days: the field turns over all
// directions along the orbit (5600 s) and |B| spans 20–50 µT, F = S·P·B + b
// with the truth at each pair's time, FGM noise 0.1 nT per axis and CDSM
// noise 0.05 nT (the simulator's defaults).
spline::PairColumns make_pairs(const SmoothTruth& tr, int days, double cadence_s, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  spline::PairColumns out;
  const double t0 = dataset::day_start_tai(kDay0);
  const auto n = static_cast<std::size_t>(days * 86400.0 / cadence_s);
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double s = static_cast<double>(i) * cadence_s, day = s / 86400.0;
    const double ph = 2 * kPi * s / 5600.0, ph2 = 2 * kPi * s / 86400.0;
    Eigen::Vector3d dir(std::cos(ph) * std::cos(3 * ph2), std::sin(ph), std::cos(ph) * std::sin(3 * ph2) + 0.3);
    dir.normalize();
    const double mag = 35000.0 + 15000.0 * std::sin(2 * ph + 0.3);
    const calib::ScalarParameters p = tr.at(day);
    const double s1 = std::sin(p.nonorthogonality_deg[0] * kDeg), c1 = std::cos(p.nonorthogonality_deg[0] * kDeg);
    const double s2 = std::sin(p.nonorthogonality_deg[1] * kDeg), s3 = std::sin(p.nonorthogonality_deg[2] * kDeg);
    Eigen::Matrix3d P;
    P << 1, 0, 0, -s1, c1, 0, s2, s3, std::sqrt(1 - s2 * s2 - s3 * s3);
    const Eigen::Vector3d PB = P * (mag * dir);
    calib::ScalarPair pr;
    pr.t = t0 + s;
    for (int a = 0; a < 3; ++a) pr.f_nT[a] = p.sensitivities[a] * PB[a] + p.offsets_nT[a] + 0.1 * g(rng);
    pr.b_cdsm_nT = mag + 0.05 * g(rng);
    out.append(pr);
  }
  return out;
}

// The daily fits of the same pairs (the source paper's method), as day results.
std::vector<calib::DayResult> daily_fits(const spline::PairColumns& pairs, int days) {
  std::vector<calib::DayResult> out;
  for (int d = 0; d < days; ++d) {
    const double a = dataset::day_start_tai(kDay0 + d), b = dataset::day_start_tai(kDay0 + d + 1);
    const std::size_t lo = pairs.lower_index(a), hi = pairs.lower_index(b);
    std::vector<calib::ScalarPair> day;
    for (std::size_t i = lo; i < hi; ++i) day.push_back(pairs.pair(i));
    calib::DayResult r;
    r.day_mjd2000 = kDay0 + d;
    r.date = dataset::utc_date(a);
    r.fit = calib::calibrate_scalar(day);
    out.push_back(r);
  }
  return out;
}

spline::ScalarSplineResult fit(const spline::PairColumns& pairs, int days, double knots_days, int threads = 2) {
  spline::ScalarSplineOptions o;
  o.knot_spacing_days = knots_days;
  o.threads = threads;
  return spline::calibrate_scalar_spline(pairs, dataset::day_start_tai(kDay0), dataset::day_start_tai(kDay0 + days), o);
}

std::array<double, 9> flat(const calib::ScalarParameters& p) {
  return {p.offsets_nT[0],    p.offsets_nT[1],    p.offsets_nT[2],    p.sensitivities[0],        p.sensitivities[1],
          p.sensitivities[2], p.nonorthogonality_deg[0], p.nonorthogonality_deg[1], p.nonorthogonality_deg[2]};
}

}  // namespace

TEST(UniformCubic, PartitionOfUnityAndTwiceContinuousAtTheKnots) {
  const spline::UniformCubic g(100.0, 10.0, 5);
  EXPECT_EQ(g.coefficients(), 8);
  // Random coefficients; value, slope and curvature from either side of each inner knot.
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<double> c(8);
  for (double& v : c) v = n(rng);
  auto f = [&](double t) {
    const spline::BasisAt b = g.at(t);
    double s = 0.0, w = 0.0;
    for (int k = 0; k < 4; ++k) {
      s += b.w[k] * c[b.first + k];
      w += b.w[k];
      EXPECT_GE(b.w[k], 0.0);
    }
    EXPECT_NEAR(w, 1.0, 1e-15);  // the weights sum to one (rounding only)
    return s;
  };
  for (int i = 1; i < 5; ++i) {
    const double k = g.knot(i), h = 1e-4;
    // Each side's polynomial extended to the knot: the left interval evaluated at u → 1.
    auto left = [&](double t) {
      const double u = (t - g.knot(i - 1)) / 10.0, u2 = u * u, u3 = u2 * u, v = 1 - u;
      const double w[4] = {v * v * v / 6, (3 * u3 - 6 * u2 + 4) / 6, (-3 * u3 + 3 * u2 + 3 * u + 1) / 6, u3 / 6};
      double s = 0.0;
      for (int m = 0; m < 4; ++m) s += w[m] * c[i - 1 + m];
      return s;
    };
    // Finite differences of order h² on each side (tolerances: a few h² · |f'''|, f''' = O(|c|/10³)).
    EXPECT_NEAR(left(k), f(k), 1e-13);
    const double dl = (left(k) - left(k - h)) / h, dr = (f(k + h) - f(k)) / h;
    EXPECT_NEAR(dl, dr, 1e-5);
    const double ddl = (left(k) - 2 * left(k - h) + left(k - 2 * h)) / (h * h);
    const double ddr = (f(k + 2 * h) - 2 * f(k + h) + f(k)) / (h * h);
    EXPECT_NEAR(ddl, ddr, 2e-3);
  }
  // The grid over a period: a whole number of intervals close to the spacing asked for.
  const spline::UniformCubic o = spline::UniformCubic::over(0.0, 201 * 86400.0, 10 * 86400.0);
  EXPECT_EQ(o.intervals(), 20);
  EXPECT_NEAR(o.spacing() / 86400.0, 10.05, 1e-12);
}

// 120 days with a smooth drift: the spline (knots 10 days apart) against the
// daily fits, both against the truth at 12:00 UTC of each day, over 10 seeds;
// the standardised errors of the spline, (estimate − truth)/σ, over the same.
TEST(ScalarSpline, CloserToASmoothTruthThanDailyFitsWithHonestSigma) {
  const SmoothTruth truth;
  constexpr int kDays = 120;
  const std::uint32_t seeds[] = {11, 12, 13, 14, 15, 16, 17, 18, 19, 20};
  std::array<double, 9> ss_daily{}, ss_spline{}, ss_z{};
  std::array<int, 9> n_daily{}, n_spline{};
  for (std::uint32_t seed : seeds) {
    // One pair every 10 s (8640 a day) keeps 10 seeds × 120 days in the unit tier.
    const spline::PairColumns pairs = make_pairs(truth, kDays, 10.0, seed);
    const auto daily = daily_fits(pairs, kDays);
    const spline::ScalarSplineResult s = fit(pairs, kDays, 10.0);
    ASSERT_TRUE(s.fit.usable) << s.fit.reason;
    EXPECT_EQ(s.fit.n_used + s.fit.n_rejected_outliers, pairs.size());
    const auto days = spline::spline_days(s, pairs, daily);
    ASSERT_EQ(days.size(), daily.size());
    for (std::size_t d = 0; d < days.size(); ++d) {
      const auto tr = flat(truth.at(static_cast<double>(d) + 0.5));
      const auto es = flat(days[d].fit.parameters), sg = flat(days[d].fit.sigma);
      for (int k = 0; k < 9; ++k) {
        ss_spline[k] += (es[k] - tr[k]) * (es[k] - tr[k]);
        ss_z[k] += (es[k] - tr[k]) * (es[k] - tr[k]) / (sg[k] * sg[k]);
        ++n_spline[k];
      }
      if (!daily[d].fit.usable) continue;
      const auto ed = flat(daily[d].fit.parameters);
      for (int k = 0; k < 9; ++k) {
        ss_daily[k] += (ed[k] - tr[k]) * (ed[k] - tr[k]);
        ++n_daily[k];
      }
    }
  }
  const char* names[9] = {"b1", "b2", "b3", "S1", "S2", "S3", "u1", "u2", "u3"};
  for (int k = 0; k < 9; ++k) {
    const double rd = std::sqrt(ss_daily[k] / n_daily[k]), rs = std::sqrt(ss_spline[k] / n_spline[k]);
    const double z = std::sqrt(ss_z[k] / n_spline[k]);
    // The figures: at least 2× closer to the truth than the daily fits;
    // the rms of the standardised error between 0.7 and 1.5 (10 seeds × 120 days).
    EXPECT_LT(rs * 2.0, rd) << names[k] << ": spline rms " << rs << ", daily rms " << rd;
    EXPECT_GT(z, 0.7) << names[k];
    EXPECT_LT(z, 1.5) << names[k];
    std::printf("%s: daily rms %.3g, spline rms %.3g (%.1fx), rms(error/sigma) %.2f\n", names[k], rd, rs, rd / rs, z);
  }
}

TEST(ScalarSpline, TheJsonCarriesTheCurveAndItsSigma) {
  const SmoothTruth truth;
  const spline::PairColumns pairs = make_pairs(truth, 30, 10.0, 5);
  const auto daily = daily_fits(pairs, 30);
  const spline::ScalarSplineResult s = fit(pairs, 30, 7.0);
  ASSERT_TRUE(s.fit.usable) << s.fit.reason;
  const auto days = spline::spline_days(s, pairs, daily);
  const nlohmann::json j = spline::spline_json(s, days, 7.0);
  EXPECT_EQ(j.at("intervals").get<int>(), 4);  // 30 days / 7 → 4 intervals of 7.5 days
  ASSERT_EQ(j.at("days").size(), 30u);
  // Day records with the keys of a daily fit, readable by the same reader.
  for (const auto& d : j.at("days")) {
    const calib::DayRecord r = calib::read_day_record(d);
    EXPECT_TRUE(r.usable);
  }
  const calib::ParametersByDay by_day = calib::parameters_by_day(j);
  EXPECT_EQ(by_day.size(), 30u);
  // Read back: the same parameters and σ at any time (JSON keeps 17 digits).
  const spline::ScalarSplineResult back = spline::read_spline_json(j);
  for (double t = s.fit.grid.t0(); t < s.fit.grid.t_end(); t += 37000.3) {
    const calib::ScalarResult a = s.at(t), b = back.at(t);
    const auto pa = flat(a.parameters), pb = flat(b.parameters), sa = flat(a.sigma), sb = flat(b.sigma);
    for (int k = 0; k < 9; ++k) {
      EXPECT_NEAR(pa[k], pb[k], 1e-12 * std::max(1.0, std::abs(pa[k])));
      EXPECT_NEAR(sa[k], sb[k], 1e-9 * sa[k]);
    }
  }
  // A knot interval without data is refused with the reason, not solved.
  spline::PairColumns gap;
  for (std::size_t i = 0; i < pairs.size(); ++i)
    if (pairs.t(i) < dataset::day_start_tai(kDay0 + 10) || pairs.t(i) >= dataset::day_start_tai(kDay0 + 20))
      gap.append(pairs.pair(i));
  const spline::ScalarSplineResult g = fit(gap, 30, 5.0);
  EXPECT_FALSE(g.fit.usable);
  EXPECT_NE(g.fit.reason.find("too few"), std::string::npos) << g.fit.reason;
}

namespace {

// The days' pairs linearized at their daily fits, in bins (what the scalar service keeps of a
// day): the linearized part of each day's data with its fit's weights.
std::vector<std::vector<spline::LinearizedBin>> day_bins(const spline::PairColumns& pairs,
                                                         const std::vector<calib::DayResult>& daily, double bin_s) {
  std::vector<std::vector<spline::LinearizedBin>> out;
  for (const auto& d : daily) {
    const double a = dataset::day_start_tai(d.day_mjd2000), b = dataset::day_start_tai(d.day_mjd2000 + 1.0);
    std::vector<calib::ScalarPair> day;
    for (std::size_t i = pairs.lower_index(a), hi = pairs.lower_index(b); i < hi; ++i) day.push_back(pairs.pair(i));
    out.push_back(spline::linearize_pairs(day, d.fit.parameters, a, b, {}, bin_s));
  }
  return out;
}

std::vector<const spline::LinearizedBin*> flat_bins(const std::vector<std::vector<spline::LinearizedBin>>& days) {
  std::vector<const spline::LinearizedBin*> out;
  for (const auto& d : days)
    for (const auto& b : d) out.push_back(&b);
  return out;
}

}  // namespace

// A 30-day window (knots 10 days apart, the pipeline's default) fitted from the days'
// linearized bins against the robust fit of every pair: the curve and its σ at 12:00 UTC
// of each day, over three seeds.
TEST(ScalarSpline, FromTheDaysLinearizedBinsAsFromThePairs) {
  const SmoothTruth truth;
  constexpr int kDays = 30;
  double worst_dev = 0.0, worst_sigma = 0.0, worst_bound = 0.0;
  std::array<double, 9> ss_dev{}, ss_e{}, ss_l{};
  for (std::uint32_t seed : {31u, 32u, 33u}) {
    const spline::PairColumns pairs = make_pairs(truth, kDays, 10.0, seed);
    const auto daily = daily_fits(pairs, kDays);
    const spline::ScalarSplineResult exact = fit(pairs, kDays, 10.0);
    ASSERT_TRUE(exact.fit.usable) << exact.fit.reason;
    const auto bins = day_bins(pairs, daily, spline::kScalarBinSeconds);
    spline::ScalarSplineOptions o;
    o.knot_spacing_days = 10.0;
    const spline::ScalarSplineResult lin = spline::calibrate_scalar_spline(
        flat_bins(bins), dataset::day_start_tai(kDay0), dataset::day_start_tai(kDay0 + kDays), o);
    ASSERT_TRUE(lin.fit.usable) << lin.fit.reason;
    EXPECT_EQ(lin.fit.grid.spacing(), exact.fit.grid.spacing());
    EXPECT_EQ(lin.fit.n_used + lin.fit.n_rejected_outliers, pairs.size());
    worst_bound = std::max(worst_bound, lin.linearization_bound_nT);
    for (int d = 0; d < kDays; ++d) {
      const double t = dataset::day_start_tai(kDay0 + d + 0.5);
      const auto pe = flat(exact.at(t).parameters), pl = flat(lin.at(t).parameters);
      const auto se = flat(exact.at(t).sigma), sl = flat(lin.at(t).sigma);
      const auto tr = flat(truth.at(static_cast<double>(d) + 0.5));
      for (int k = 0; k < 9; ++k) {
        worst_dev = std::max(worst_dev, std::abs(pl[k] - pe[k]) / se[k]);
        worst_sigma = std::max(worst_sigma, std::abs(sl[k] / se[k] - 1.0));
        ss_dev[k] += std::pow((pl[k] - pe[k]) / se[k], 2);
        ss_e[k] += std::pow((pe[k] - tr[k]) / se[k], 2);
        ss_l[k] += std::pow((pl[k] - tr[k]) / se[k], 2);
      }
    }
    // The day records: the same counts as the fit of the pairs, the rms within 1 %.
    const auto de = spline::spline_days(exact, pairs, daily);
    std::vector<std::vector<const spline::LinearizedBin*>> per_day;
    for (const auto& d : bins) {
      per_day.emplace_back();
      for (const auto& b : d) per_day.back().push_back(&b);
    }
    const auto dl = spline::spline_days(lin, per_day, daily);
    ASSERT_EQ(dl.size(), de.size());
    for (std::size_t d = 0; d < dl.size(); ++d) {
      EXPECT_EQ(dl[d].fit.n_pairs, de[d].fit.n_pairs);
      EXPECT_NEAR(dl[d].fit.rms_nT, de[d].fit.rms_nT, 0.01 * de[d].fit.rms_nT);
    }
  }
  const char* names[9] = {"b1", "b2", "b3", "S1", "S2", "S3", "u1", "u2", "u3"};
  for (int k = 0; k < 9; ++k) {
    const double dev = std::sqrt(ss_dev[k] / 90), ee = std::sqrt(ss_e[k] / 90), el = std::sqrt(ss_l[k] / 90);
    std::printf("%s: rms (bins - pairs)/sigma %.3f; rms error/sigma: pairs %.3f, bins %.3f\n", names[k], dev, ee, el);
    // What the bins leave out is the re-weighting at the curve: the residuals move by the
    // curve's departure from the daily fits (≈ 0.01 nT against σ ≈ 0.1 nT), which changes
    // the weights of the few pairs near the threshold, and the scale is each day's MAD, not
    // the window's. Measured: 0.03–0.06 σ rms over the 90 days. Allowed: 0.1 σ rms, and no
    // further from the truth than the fit of the pairs by more than 5 % (the S rows are the
    // cubic's misfit of the truth's 52-day term over 30 days, the same for both).
    EXPECT_LT(dev, 0.1) << names[k];
    EXPECT_LT(el, 1.05 * ee) << names[k];
  }
  std::printf("largest difference %.3g sigma, sigma within %.3g, bound %.3g nT\n", worst_dev, worst_sigma, worst_bound);
  EXPECT_LT(worst_dev, 0.3);    // 0.19 measured
  EXPECT_LT(worst_sigma, 0.05);  // 0.018 measured: the σ is that of the fit of the pairs
  // The second-order term left out: far below anything measured (0.1 nT noise).
  EXPECT_LT(worst_bound, 1e-4);
}

// The bins' algebra: the same data in bins of a day and of 6 h (knots on the boundaries of
// both) give the same curve, to rounding, on grids whose knots fall at several offsets.
TEST(ScalarSpline, TheBinsLengthDoesNotChangeTheCurve) {
  const SmoothTruth truth;
  const spline::PairColumns pairs = make_pairs(truth, 24, 20.0, 41);
  const auto daily = daily_fits(pairs, 24);
  const auto quarter = day_bins(pairs, daily, spline::kScalarBinSeconds), whole = day_bins(pairs, daily, 86400.0);
  spline::ScalarSplineOptions o;
  for (double k : {6.0, 8.0, 12.0}) {
    o.knot_spacing_days = k;
    const double a = dataset::day_start_tai(kDay0), b = dataset::day_start_tai(kDay0 + 24);
    const auto q = spline::calibrate_scalar_spline(flat_bins(quarter), a, b, o);
    const auto w = spline::calibrate_scalar_spline(flat_bins(whole), a, b, o);
    ASSERT_TRUE(q.fit.usable) << q.fit.reason;
    ASSERT_TRUE(w.fit.usable) << w.fit.reason;
    ASSERT_EQ(q.fit.grid.spacing(), w.fit.grid.spacing());
    for (int d = 0; d < 24; ++d) {
      const double t = dataset::day_start_tai(kDay0 + d + 0.37);
      const auto pq = flat(q.at(t).parameters), pw = flat(w.at(t).parameters), sq = flat(q.at(t).sigma);
      for (int i = 0; i < 9; ++i) EXPECT_NEAR(pq[i], pw[i], 1e-6 * sq[i]) << "knots " << k << " day " << d << " param " << i;
    }
  }
  // A grid whose knots fall inside the bins is refused with the reason.
  const spline::SplineFit bad = spline::fit_linearized(flat_bins(whole), spline::UniformCubic(dataset::day_start_tai(kDay0), 7.5 * 86400.0, 3), {});
  EXPECT_FALSE(bad.usable);
  EXPECT_NE(bad.reason.find("crosses a knot"), std::string::npos) << bad.reason;
}

// The curve does not depend on the number of threads (the pipeline's `calibration.threads`):
// the same coefficients, covariance and statistics, bit for bit, on one thread and on three.
TEST(ScalarSpline, TheCurveIsTheSameOnAnyNumberOfThreads) {
  const SmoothTruth truth;
  const spline::PairColumns pairs = make_pairs(truth, 20, 10.0, 9);
  const spline::ScalarSplineResult one = fit(pairs, 20, 7.0, 1), three = fit(pairs, 20, 7.0, 3);
  ASSERT_TRUE(one.fit.usable) << one.fit.reason;
  EXPECT_EQ(one.fit.coefficients, three.fit.coefficients);
  EXPECT_EQ(one.fit.covariance, three.fit.covariance);
  EXPECT_EQ(one.fit.solver_iterations, three.fit.solver_iterations);
  EXPECT_EQ(one.fit.rms, three.fit.rms);
  EXPECT_EQ(one.fit.residual, three.fit.residual);
}

// Columns appended to others share their storage, with the semantics of a copy: the window
// holds every pair in order, and pairs added afterwards to a day (or to the window) reach
// only the columns they were added to.
TEST(PairColumns, AWindowSharesItsDaysAndBehavesAsACopy) {
  auto pair_at = [](double t) {
    calib::ScalarPair p;
    p.t = t;
    p.b_cdsm_nT = 40000.0 + t;
    p.f_nT = {t, 2.0 * t, 3.0 * t};
    return p;
  };
  spline::PairColumns day1, day2, window;
  for (int i = 0; i < 5; ++i) day1.append(pair_at(i));
  for (int i = 10; i < 13; ++i) day2.append(pair_at(i));
  window.append(day1);
  window.append(spline::PairColumns{});  // an empty day adds nothing
  window.append(day2);
  day2.append(pair_at(13));    // after the window took day 2: not in the window
  window.append(pair_at(20));  // into the window only
  const std::vector<double> want = {0, 1, 2, 3, 4, 10, 11, 12, 20};
  ASSERT_EQ(window.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    EXPECT_EQ(window.t(i), want[i]);
    EXPECT_EQ(window.pair(i).b_cdsm_nT, 40000.0 + want[i]);
    EXPECT_EQ(window.pair(i).f_nT[2], 3.0 * want[i]);
  }
  ASSERT_EQ(day2.size(), 4u);
  EXPECT_EQ(day2.t(3), 13.0);
  EXPECT_EQ(day1.size(), 5u);
  EXPECT_EQ(window.lower_index(-1.0), 0u);
  EXPECT_EQ(window.lower_index(4.5), 5u);
  EXPECT_EQ(window.lower_index(12.0), 7u);
  EXPECT_EQ(window.lower_index(99.0), window.size());
  EXPECT_THROW(window.append(pair_at(19)), std::invalid_argument);
  EXPECT_THROW(window.append(day1), std::invalid_argument);
}

// Columns moved to a file (spill) and read back a page at a time give the same pairs, the
// same lower_index (duplicated times across the pages' edges included) and the same curve,
// bit for bit, on three threads; a directory where no file can be made leaves them in memory.
TEST(PairColumns, SpilledToAFileTheyReadBackTheSameAndTheCurveIsUnchanged) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("fgmcal-spill-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const SmoothTruth truth;
  const spline::PairColumns mem = make_pairs(truth, 20, 10.0, 9);  // 172 800 pairs: 21 pages
  spline::PairColumns disk;
  for (int d = 0; d < 20; ++d) {  // as the scalar service builds a window: one set of columns a day
    spline::PairColumns day;
    const std::size_t lo = mem.lower_index(dataset::day_start_tai(kDay0 + d)),
                      hi = mem.lower_index(dataset::day_start_tai(kDay0 + d + 1));
    for (std::size_t i = lo; i < hi; ++i) day.append(mem.pair(i));
    if (d != 7) day.spill(dir.string());  // day 7 stays in memory: both kinds in one window
    disk.append(day);
  }
  EXPECT_EQ(disk.pairs_in_memory(), mem.size() / 20);
  EXPECT_TRUE(fs::is_empty(dir));  // unnamed files: nothing to clean up
  ASSERT_EQ(disk.size(), mem.size());
  for (std::size_t i = 0; i < mem.size(); i += 7) {
    ASSERT_EQ(disk.t(i), mem.t(i)) << i;
    ASSERT_EQ(disk.pair(i).f_nT, mem.pair(i).f_nT) << i;
    ASSERT_EQ(disk.pair(i).b_cdsm_nT, mem.pair(i).b_cdsm_nT) << i;
  }
  for (std::size_t i = 0; i < mem.size(); i += 997) EXPECT_EQ(disk.lower_index(mem.t(i)), i);
  EXPECT_EQ(disk.lower_index(mem.t(0) - 1.0), 0u);
  EXPECT_EQ(disk.lower_index(mem.t(mem.size() - 1) + 1.0), mem.size());
  const spline::ScalarSplineResult a = fit(mem, 20, 7.0, 3), b = fit(disk, 20, 7.0, 3);
  ASSERT_TRUE(a.fit.usable) << a.fit.reason;
  EXPECT_EQ(a.fit.coefficients, b.fit.coefficients);
  EXPECT_EQ(a.fit.covariance, b.fit.covariance);
  EXPECT_EQ(a.fit.residual, b.fit.residual);

  // Every column (the optional terms on), and equal times on both sides of a page's edge.
  calib::ScalarOptions o;
  o.time_shift = o.temperature_terms = o.hk_coupling = true;
  spline::PairColumns all(o);
  const std::size_t n = 2 * spline::PairColumns::kPage + 100, edge = spline::PairColumns::kPage;
  for (std::size_t i = 0; i < n; ++i) {  // six equal times across the first page's edge
    calib::ScalarPair p;
    p.t = i < edge - 3 ? 0.1 * static_cast<double>(i) : i <= edge + 2 ? 1000.0 : 1000.0 + static_cast<double>(i);
    p.b_cdsm_nT = 30000.0 + static_cast<double>(i);
    p.f_nT = {1.0 * i, 2.0 * i, 3.0 * i};
    p.db_cdsm_dt = 0.5 * i;
    p.dt_sensor_degC = -0.25 * i;
    p.hk = {1.0 * i, 2.0, 3.0, 4.0, 5.0 * i};
    all.append(p);
  }
  std::vector<calib::ScalarPair> before;
  for (std::size_t i = 0; i < n; ++i) before.push_back(all.pair(i));
  EXPECT_THROW(all.spill((dir / "missing" / "deeper").string()), std::runtime_error);
  EXPECT_EQ(all.pairs_in_memory(), n);  // a failed spill changes nothing
  all.spill(dir.string());
  EXPECT_EQ(all.pairs_in_memory(), 0u);
  for (std::size_t i = n; i-- > 0;) {  // backwards: every page read again
    const calib::ScalarPair p = all.pair(i);
    ASSERT_EQ(p.t, before[i].t) << i;
    ASSERT_EQ(p.b_cdsm_nT, before[i].b_cdsm_nT) << i;
    ASSERT_EQ(p.f_nT, before[i].f_nT) << i;
    ASSERT_EQ(p.db_cdsm_dt, before[i].db_cdsm_dt) << i;
    ASSERT_EQ(p.dt_sensor_degC, before[i].dt_sensor_degC) << i;
    ASSERT_EQ(p.hk, before[i].hk) << i;
  }
  EXPECT_EQ(all.lower_index(1000.0), edge - 3);  // the first of the equal times, in the page before the edge
  EXPECT_EQ(all.lower_index(999.5), edge - 3);
  EXPECT_EQ(all.lower_index(1000.5), edge + 3);
  all.append(before.back());  // a spilled block is not written to: the pair goes to a new block in memory
  EXPECT_EQ(all.pairs_in_memory(), 1u);
  EXPECT_EQ(all.pair(n).hk, before.back().hk);
  fs::remove_all(dir);
}
