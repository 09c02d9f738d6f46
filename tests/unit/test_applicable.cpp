// The applicability rule (products/applicable.hpp) on plain histories: one
// case per branch of the rule, the Birge scaling and the drift rates against
// values known by construction.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fgmcal/products/applicable.hpp"

using fgmcal::products::applied_at;
using fgmcal::products::CalibrationHistory;
using fgmcal::products::curve_scale;
using fgmcal::products::decide;
using fgmcal::products::drift_rates;
using fgmcal::products::Source;
using fgmcal::products::UnitFit;
using fgmcal::spline::SplineFit;
using fgmcal::spline::UniformCubic;

namespace {

constexpr double kDay = 86400.0;

// A curve of p parameters constant at `value`, each coefficient with variance `var`, uncorrelated,
// knots `days_apart` days apart over [0, days) days.
SplineFit constant_curve(int p, double value, double var, int days, double days_apart) {
  SplineFit f;
  f.grid = UniformCubic::over(0.0, days * kDay, days_apart * kDay);
  const int n = f.grid.coefficients();
  f.coefficients = Eigen::MatrixXd::Constant(n, p, value);
  f.covariance = var * Eigen::MatrixXd::Identity(n * p, n * p);
  f.usable = true;
  return f;
}

UnitFit day_fit(int day, int p, double value, double sigma) {
  return {day * kDay, (day + 1) * kDay, Eigen::VectorXd::Constant(p, value),
          sigma * sigma * Eigen::MatrixXd::Identity(p, p)};
}

CalibrationHistory history(int p) {
  CalibrationHistory h;
  h.metric = Eigen::MatrixXd::Identity(p, p);
  return h;
}

}  // namespace

TEST(Applicable, OwnFitWithoutACurve) {
  CalibrationHistory h = history(2);
  h.fits = {day_fit(0, 2, 1.0, 0.1), day_fit(1, 2, 2.0, 0.1)};
  const auto d = decide(h, kDay, 2 * kDay);
  EXPECT_EQ(d.source, Source::own_fit);
  EXPECT_TRUE(d.own_data);
  EXPECT_EQ(d.fit, 1u);
  EXPECT_DOUBLE_EQ(applied_at(h, d, 1.5 * kDay).x[0], 2.0);
}

TEST(Applicable, ACurveMorePreciseAndConsistentIsApplied) {
  CalibrationHistory h = history(2);
  // Ten days at 1 ± 0.1, a curve at 1 with σ at most √(var·Σw²) ≤ 0.03 anywhere.
  for (int k = 0; k < 10; ++k) h.fits.push_back(day_fit(k, 2, 1.0, 0.1));
  const SplineFit c = constant_curve(2, 1.0, 0.001, 10, 5.0);
  h.curve = &c;
  h.window_t1 = 10 * kDay;
  const auto d = decide(h, 4 * kDay, 5 * kDay);
  EXPECT_EQ(d.source, Source::curve) << d.why;
  EXPECT_TRUE(d.own_data);
  // The fits lie exactly on the curve: no scaling.
  EXPECT_DOUBLE_EQ(d.scale[0], 1.0);
  const auto a = applied_at(h, d, 4.5 * kDay);
  EXPECT_DOUBLE_EQ(a.x[1], 1.0);
  EXPECT_NEAR(a.cov(0, 0), c.covariance_at(4.5 * kDay)(0, 0), 1e-15);
}

TEST(Applicable, ACurveLessPreciseThanTheDaysOwnFitIsNotApplied) {
  CalibrationHistory h = history(2);
  for (int k = 0; k < 2; ++k) h.fits.push_back(day_fit(k, 2, 1.0, 0.01));
  const SplineFit c = constant_curve(2, 1.0, 0.01, 2, 2.0);  // σ ~ 0.06 against the day's 0.01
  h.curve = &c;
  h.window_t1 = 2 * kDay;
  const auto d = decide(h, kDay, 2 * kDay);
  EXPECT_EQ(d.source, Source::own_fit) << d.why;
  EXPECT_GT(d.curve_error_nT, d.own_error_nT);
}

TEST(Applicable, ACurveThatDepartsFromTheDaysFitIsNotApplied) {
  CalibrationHistory h = history(2);
  // Nine days on the curve, one (a temperature step) 1.0 away with σ 0.1: 10 σ.
  for (int k = 0; k < 10; ++k) h.fits.push_back(day_fit(k, 2, k == 6 ? 2.0 : 1.0, 0.1));
  const SplineFit c = constant_curve(2, 1.0, 1e-4, 10, 5.0);
  h.curve = &c;
  h.window_t1 = 10 * kDay;
  const auto d6 = decide(h, 6 * kDay, 7 * kDay);
  EXPECT_EQ(d6.source, Source::own_fit) << d6.why;
  EXPECT_GT(d6.departure_sigmas, 4.0);
  // The step also widens the curve's σ everywhere: the Birge ratio is √(mean of d²/v) over the ten
  // days, d = 1 on day 6 only, v = 0.01 − the curve's variance there.
  const double v6 = 0.01 - c.covariance_at(6.5 * kDay)(0, 0);
  EXPECT_NEAR(d6.scale[0], std::sqrt(1.0 / v6 / 10.0), 1e-9);
  const auto d2 = decide(h, 2 * kDay, 3 * kDay);
  // Scaled by 3.2 the curve's σ (0.01·3.2 at most) stays below the day's 0.1 per parameter: applied.
  EXPECT_EQ(d2.source, Source::curve) << d2.why;
  const auto a = applied_at(h, d2, 2.5 * kDay);
  EXPECT_NEAR(a.cov(0, 0), d2.scale[0] * d2.scale[0] * c.covariance_at(2.5 * kDay)(0, 0), 1e-15);
}

TEST(Applicable, ADayWithoutAFitGetsTheCurveInsideItsWindowFlagged) {
  CalibrationHistory h = history(1);
  for (int k : {0, 1, 2, 4, 5}) h.fits.push_back(day_fit(k, 1, 1.0, 0.1));  // day 3: a storm
  const SplineFit c = constant_curve(1, 1.0, 1e-3, 6, 3.0);
  h.curve = &c;
  h.window_t1 = 6 * kDay;
  const auto d = decide(h, 3 * kDay, 4 * kDay);
  EXPECT_EQ(d.source, Source::curve);
  EXPECT_FALSE(d.own_data);
}

TEST(Applicable, AfterTheWindowTheCurvesEndIsHeldWithItsSigmaGrowing) {
  CalibrationHistory h = history(1);
  // A random walk of known rate: steps of 0.05 a day, fits with σ 0.01 (seeded).
  std::mt19937 rng(7);
  std::normal_distribution<double> step(0.0, 0.05), noise(0.0, 0.01);
  double x = 0.0;
  for (int k = 0; k < 400; ++k) {
    x += step(rng);
    UnitFit f = day_fit(k, 1, x + noise(rng), 0.01);
    h.fits.push_back(f);
  }
  const Eigen::VectorXd q = drift_rates(h.fits, 1);
  // 399 differences: the estimated rate's relative error is about √(2/399) = 7 %; 25 % is 3.5 of that.
  EXPECT_NEAR(q[0] * kDay, 0.05 * 0.05, 0.25 * 0.05 * 0.05);
  const SplineFit c = constant_curve(1, h.fits.back().x[0], 1e-4, 400, 10.0);
  h.curve = &c;
  h.window_t1 = 400 * kDay;
  const auto d = decide(h, 402 * kDay, 403 * kDay);  // two days after the window, no fit
  EXPECT_EQ(d.source, Source::curve_end);
  EXPECT_FALSE(d.own_data);
  const auto a0 = applied_at(h, d, 400 * kDay);
  const auto a3 = applied_at(h, d, 403 * kDay);
  EXPECT_NEAR(a3.cov(0, 0) - a0.cov(0, 0), 3.0 * kDay * q[0], 1e-9);
}

TEST(Applicable, WithoutACurveTheNearestFitWithTheDriftAddedOrNothing) {
  CalibrationHistory h = history(1);
  EXPECT_EQ(decide(h, 0.0, kDay).source, Source::none);
  h.fits = {day_fit(0, 1, 0.0, 0.1), day_fit(1, 1, 0.3, 0.1), day_fit(5, 1, 9.0, 0.1)};
  const auto d = decide(h, 2 * kDay, 3 * kDay);  // one day after day 1, three before day 5
  EXPECT_EQ(d.source, Source::nearest_fit);
  EXPECT_EQ(d.fit, 1u);
  EXPECT_FALSE(d.own_data);
  // Drift from the consecutive pair (0, 1) only (day 5 is 4 days on: within 5, so both pairs):
  // (0.09 − 0.02 + 76.41 − 0.02) / (5 days).
  EXPECT_NEAR(d.drift[0] * kDay, (0.09 - 0.02 + 8.7 * 8.7 - 0.02) / 5.0, 1e-9);
  const auto a = applied_at(h, d, 2.5 * kDay);
  EXPECT_NEAR(a.cov(0, 0), 0.01 + d.drift[0] * 0.5 * kDay, 1e-12);
}

TEST(Applicable, OnlyTheComparedParametersAreScaledAndGrown) {
  CalibrationHistory h = history(1);  // of 2 parameters, the first compared
  for (int k = 0; k < 4; ++k) h.fits.push_back(day_fit(k, 2, k % 2 ? 1.3 : 0.7, 0.1));
  const SplineFit c = constant_curve(2, 1.0, 1e-4, 4, 2.0);
  h.curve = &c;
  h.window_t1 = 4 * kDay;
  const auto d = decide(h, kDay, 2 * kDay);
  ASSERT_EQ(d.scale.size(), 1);
  EXPECT_GT(d.scale[0], 2.5);
  const auto a = applied_at(h, d, 1.5 * kDay);
  EXPECT_NEAR(a.cov(1, 1), c.covariance_at(1.5 * kDay)(1, 1), 1e-15);
}

TEST(Applicable, OnTheUnitsOwnDataTheCurveIsJudgedByItsDeltaChi2) {
  CalibrationHistory h = history(1);
  // Ten days 1.0 ± 0.1 away from a curve of σ 0.01: 10 σ in parameter space, as when the days'
  // constant fits absorb a change within each day that the curve follows.
  for (int k = 0; k < 10; ++k) h.fits.push_back(day_fit(k, 1, k % 2 ? 2.0 : 0.0, 0.1));
  SplineFit c = constant_curve(1, 1.0, 1e-4, 10, 5.0);
  h.curve = &c;
  h.window_t1 = 10 * kDay;
  EXPECT_EQ(decide(h, 4 * kDay, 5 * kDay).source, Source::own_fit) << "without support: the parameters decide";
  // The data say the curve fits every day better than the day's fit (Δχ² < 0): no scaling, applied.
  for (int k = 0; k < 10; ++k) c.support.push_back({k * kDay, (k + 1) * kDay, -50.0, 86400});
  const auto d = decide(h, 4 * kDay, 5 * kDay);
  EXPECT_EQ(d.source, Source::curve) << d.why;
  EXPECT_DOUBLE_EQ(d.scale[0], 1.0);
  EXPECT_DOUBLE_EQ(d.delta_chi2, -50.0);
  // One day the curve does not fit (Δχ² 40 > the χ²₁ 0.999 quantile, 10.8): that day keeps its own fit;
  // the window's mean Δχ² (−41) stays below q: the others keep the curve, unscaled.
  c.support[4].delta_chi2 = 40.0;
  EXPECT_EQ(decide(h, 4 * kDay, 5 * kDay).source, Source::own_fit);
  EXPECT_EQ(decide(h, 5 * kDay, 6 * kDay).source, Source::curve);
  // A curve less precise by its σ than the day's fit is still applied where it fits the day's data
  // better than the day's own constant fit by more than noise can (Δχ² −50 < −3√2): the day holds a
  // change the constant fit cannot follow, which that fit's σ does not include.
  {
    CalibrationHistory w = history(1);
    for (int k = 0; k < 4; ++k) w.fits.push_back(day_fit(k, 1, 1.0, 0.01));
    SplineFit loose = constant_curve(1, 1.0, 0.01, 4, 2.0);  // σ ≈ 0.07 against the day's 0.01
    w.curve = &loose;
    w.window_t1 = 4 * kDay;
    EXPECT_EQ(decide(w, kDay, 2 * kDay).source, Source::own_fit);
    for (int k = 0; k < 4; ++k) loose.support.push_back({k * kDay, (k + 1) * kDay, k == 1 ? -50.0 : 0.5, 86400});
    EXPECT_EQ(decide(w, kDay, 2 * kDay).source, Source::curve) << decide(w, kDay, 2 * kDay).why;
    EXPECT_EQ(decide(w, 2 * kDay, 3 * kDay).source, Source::own_fit);
  }
  // Every day misfits: the parameter-space Birge ratios scale the curve (about 10 here).
  for (auto& s : c.support) s.delta_chi2 = 40.0;
  EXPECT_GT(decide(h, 5 * kDay, 6 * kDay).scale[0], 9.0);
}

TEST(Applicable, ADaysFitCarriesTheChangeWithinTheDayItCannotFollow) {
  CalibrationHistory h = history(1);
  // A steady drift of 1 a day, fits with σ 0.01: the day's constant fit misses (1 × 1 day)²/12.
  for (int k : {0, 1, 2, 6}) h.fits.push_back(day_fit(k, 1, k, 0.01));
  const auto d1 = decide(h, kDay, 2 * kDay);
  EXPECT_NEAR(d1.intraday[0], (4.0 - 2e-4) / 4.0 / 12.0, 1e-12);
  EXPECT_NEAR(applied_at(h, d1, 1.5 * kDay).cov(0, 0), 1e-4 + d1.intraday[0], 1e-12);
  // Day 6, alone after a gap: no neighbours; the drift rate measured on days 0–2 (steps of 1 a day,
  // Q = (1 − 2·10⁻⁴)/day; day 6 is 4 days from day 2, within 5: (16 − 2·10⁻⁴) joins) gives Q·day/12.
  const auto d6 = decide(h, 6 * kDay, 7 * kDay);
  EXPECT_NEAR(d6.intraday[0], d6.drift[0] * kDay / 12.0, 1e-15);
  EXPECT_NEAR(d6.drift[0] * kDay, (1.0 + 1.0 + 16.0 - 6e-4) / 6.0, 1e-9);
}
