// The reference field along an MSS-1A-like track (circular, 450 km, 41°, the Earth turning
// under it) from nodes and cubic interpolation, against exact synthesis at every sample:
// CHAOS-7.18 core + static to degree 60, 1 Hz and 50 Hz, six hours. The bound of the issue
// is 0.005 nT on the vector difference; nodes 10 s apart give 0.002 nT.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "../support/models.hpp"
#include "fgmcal/geomag/field_model.hpp"

using namespace fgmcal;

namespace {

struct Track {
  std::vector<geomag::FieldPoint> p;
  std::vector<double> t;
};

// Circular orbit: argument of latitude u = n t, inclination i, node fixed in inertial space,
// longitude drifting with the Earth's rotation; a gap of 90 s in the middle.
Track track(double rate_hz, double hours) {
  constexpr double kPi = 3.14159265358979323846;
  const double r = 6371.2 + 450.0, mu = 398600.4418;  // km, km³/s²
  const double n = std::sqrt(mu / (r * r * r)), inc = 41.0 * kPi / 180.0, we = 7.2921150e-5;
  Track tr;
  const auto count = static_cast<std::size_t>(hours * 3600.0 * rate_hz);
  for (std::size_t k = 0; k < count; ++k) {
    const double t = static_cast<double>(k) / rate_hz;
    if (t > 3.0 * 3600.0 && t < 3.0 * 3600.0 + 90.0) continue;
    const double u = n * t;
    const double lat = std::asin(std::sin(inc) * std::sin(u));
    const double lon = std::atan2(std::cos(inc) * std::sin(u), std::cos(u)) - we * t + 1.0;
    tr.p.push_back({8724.0 + t / 86400.0, r, kPi / 2 - lat, std::remainder(lon, 2 * kPi)});
    tr.t.push_back(t);
  }
  return tr;
}

double max_difference(const geomag::FieldModel& m, const Track& tr, double h) {
  geomag::EvalOptions o;
  o.nmax = 60;
  std::vector<geomag::FieldRtp> exact(tr.p.size()), interp(tr.p.size());
  m.evaluate(tr.p, exact, o);
  m.evaluate_along_track(tr.p, tr.t, interp, h, o);
  double worst = 0.0;
  for (std::size_t i = 0; i < tr.p.size(); ++i) {
    const double dr = exact[i].r - interp[i].r, dt = exact[i].theta - interp[i].theta, dp = exact[i].phi - interp[i].phi;
    worst = std::max(worst, std::sqrt(dr * dr + dt * dt + dp * dp));
  }
  return worst;
}

}  // namespace

TEST(AlongTrack, InterpolatedFieldWithinFivePicoteslaAtOneAndFiftyHertz) {
  const auto m = test::chaos_reference();
  for (double rate : {1.0, 50.0}) {
    const Track tr = track(rate, rate > 1.0 ? 2.0 : 6.0);
    const double worst = max_difference(m, tr, 10.0);  // the spacing the Euler geometry uses (GeometryOptions)
    std::printf("%g Hz, %zu samples, nodes 10 s apart: largest |ΔB| %.2e nT\n", rate, tr.p.size(), worst);
    EXPECT_LE(worst, 0.005) << rate << " Hz";
    EXPECT_GT(worst, 0.0) << "the interpolated path was not taken";
  }
}

TEST(AlongTrack, NodesTooFarApartShowTheErrorGrowingAsTheFourthPower) {
  // The bound is not luck: halving the spacing divides the error by about 2⁴ (a cubic's h⁴).
  const auto m = test::chaos_reference();
  const Track tr = track(1.0, 6.0);
  const double e5 = max_difference(m, tr, 5.0), e10 = max_difference(m, tr, 10.0);
  std::printf("nodes 5 s apart: %.2e nT, 10 s: %.2e nT (ratio %.1f)\n", e5, e10, e10 / e5);
  EXPECT_GT(e10 / e5, 8.0);
  EXPECT_LT(e10 / e5, 32.0);
  // Spacing 0: exact everywhere (up to the rounding of the round trip through x, y, z).
  EXPECT_LT(max_difference(m, tr, 0.0), 1e-9);
}
