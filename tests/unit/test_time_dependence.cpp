// Piecewise-polynomial time dependence from B-spline samples (ICD §5).
#include <gtest/gtest.h>

#include <cmath>

#include "fgmcal/geomag/model.hpp"

using namespace fgmcal::geomag;

TEST(TimeDependence, SplineOfOrderSixReproducesAQuinticExactly) {
  // A quintic is a spline of order 6 on any knots: sampled at 26 epochs with
  // breaks every 5th, the fit must give it back everywhere in the window.
  std::vector<double> epochs, samples;
  auto f = [](double t) { return 3.0 - 2.0 * t + 0.5 * std::pow(t, 3) - 0.1 * std::pow(t, 5); };
  auto df = [](double t) { return -2.0 + 1.5 * t * t - 0.5 * std::pow(t, 4); };
  for (int i = 0; i <= 25; ++i) {
    epochs.push_back(2000.0 + 0.1 * i);
    samples.push_back(f(0.1 * i));
    samples.push_back(7.0);  // a constant second coefficient
  }
  const auto p = PiecewisePolynomial::from_spline_samples(epochs, samples, 2, 6, 5);
  EXPECT_EQ(p.breaks().size(), 6u);
  for (double t = 0.0; t <= 2.5; t += 0.0173) {
    double v[2], d[2];
    p.evaluate(2000.0 + t, v, d, true);
    EXPECT_NEAR(v[0], f(t), 1e-11);
    EXPECT_NEAR(d[0], df(t), 1e-9);
    EXPECT_NEAR(v[1], 7.0, 1e-12);
  }
}

TEST(TimeDependence, GenuineSplineIsInterpolatedAtItsSamples) {
  // Samples that are not one polynomial (a kink in the 3rd derivative between
  // pieces is allowed): the fit goes through every sample of a spline it can
  // represent. Here: order 2 (piecewise linear), step 1, as IGRF.
  const std::vector<double> epochs{1900, 1905, 1910, 1915};
  const std::vector<double> samples{1.0, 3.0, 2.0, 2.5};
  const auto p = PiecewisePolynomial::from_spline_samples(epochs, samples, 1, 2, 1);
  double v = 0.0, d = 0.0;
  for (std::size_t i = 0; i < epochs.size(); ++i) {
    p.evaluate(epochs[i], &v, nullptr, true);
    EXPECT_NEAR(v, samples[i], 1e-12);
  }
  p.evaluate(1907.5, &v, &d, true);
  EXPECT_NEAR(v, 2.5, 1e-12);
  EXPECT_NEAR(d, -0.2, 1e-12);
  // Linear continuation beyond the last break with the last slope (0.1/yr).
  p.evaluate(1920.0, &v, &d, true);
  EXPECT_NEAR(v, 3.0, 1e-11);  // the end slope is sampled 1e-12 of a piece inside the end
}

TEST(TimeDependence, RejectsInconsistentLayouts) {
  const std::vector<double> epochs{2000, 2001, 2002, 2003};
  const std::vector<double> samples{1, 2, 3, 4};
  EXPECT_THROW(PiecewisePolynomial::from_spline_samples(epochs, samples, 1, 6, 5), std::invalid_argument);
  const std::vector<double> bad{2000, 2002, 2001, 2003};
  EXPECT_THROW(PiecewisePolynomial::from_spline_samples(bad, samples, 1, 2, 1), std::invalid_argument);
}

TEST(TimeDependence, LinearSecularVariation) {
  const auto p = PiecewisePolynomial::linear(2025.0, 5.0, {100.0, -5.0}, {2.0, 0.5});
  double v[2], d[2];
  p.evaluate(2027.5, v, d, true);
  EXPECT_DOUBLE_EQ(v[0], 105.0);
  EXPECT_DOUBLE_EQ(v[1], -3.75);
  EXPECT_DOUBLE_EQ(d[0], 2.0);
}
