// Frames: spherical coordinates, NEC, CRF→ITRF, WGS84 geodetic.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "fgmcal/core/frames.hpp"

using namespace fgmcal::frames;

TEST(Frames, SphericalRoundTrip) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-7000.0, 7000.0);
  for (int i = 0; i < 1000; ++i) {
    const Vec3 x(u(rng), u(rng), u(rng));
    EXPECT_LT((cartesian_from_spherical(spherical_from_cartesian(x)) - x).norm(), 1e-11);
  }
}

TEST(Frames, NecBasis) {
  const Spherical s{6821.0, 0.8, -2.1};
  const Mat3 m = dcm_nec_from_itrf(s);
  EXPECT_LT((m * m.transpose() - Mat3::Identity()).cwiseAbs().maxCoeff(), 1e-15);
  // N × E = C (right-handed), C points to the centre, N has a positive z component.
  EXPECT_LT((Vec3(m.row(0)).cross(Vec3(m.row(1))) - Vec3(m.row(2))).norm(), 1e-15);
  const Vec3 x = cartesian_from_spherical(s);
  EXPECT_NEAR(Vec3(m.row(2)).dot(x), -x.norm(), 1e-9);
  EXPECT_GT(m(0, 2), 0.0);
  // B_NEC = (−B_θ, B_φ, −B_r) for a field given in spherical components.
  const Vec3 r_hat = x.normalized();
  const Vec3 b_itrf = 1000.0 * r_hat;  // purely radial, outward
  EXPECT_NEAR((m * b_itrf).z(), -1000.0, 1e-10);
}

TEST(Frames, CrfToItrfMatchesErfaTestValue) {
  // ERFA's own test of eraC2t06a (t_erfa_c.c): TT = UT1 = MJD 53736.0,
  // xp = 2.55060238e-7 rad, yp = 1.860359247e-6 rad; values to 1e-12 there.
  const fgmcal::time::JulianDate tt{2400000.5, 53736.0}, ut1{2400000.5, 53736.0};
  const Mat3 m = dcm_itrf_from_crf(tt, ut1, 2.55060238e-7, 1.860359247e-6);
  Mat3 expected;
  expected << -0.1810332128305897282, 0.9834769806938592296, 0.6555550962998436505e-4,
      -0.9834768134136214897, -0.1810332203649130832, 0.5749800844905594110e-3,
      0.5773474024748545878e-3, 0.3961816829632690581e-4, 0.9999998325501747785;
  EXPECT_LT((m - expected).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Frames, CrfToItrfFromTaiUsesTtAndUt1) {
  // On 2024-03-01 TT = UTC + 69.184 s; with dut1 the Earth angle moves by
  // 2π·1.0027·dut1/86400 rad about the pole.
  const auto t = fgmcal::time::TaiTime::parse_iso_utc("2024-03-01T06:00:00");
  const Mat3 a = dcm_itrf_from_crf(t, {0.0, 0.0, 0.0});
  const Mat3 b = dcm_itrf_from_crf(t, {0.5, 0.0, 0.0});
  const Mat3 d = b * a.transpose();  // a rotation about the ITRF z axis
  const double angle = std::atan2(-d(1, 0), d(0, 0));
  EXPECT_NEAR(angle, 2 * kPi * 1.00273781191135448 * 0.5 / 86400.0, 1e-12);
  const fgmcal::time::JulianDate tt{2460370.5, (6 * 3600.0 + 69.184) / 86400.0}, ut1{2460370.5, 0.25};
  EXPECT_LT((dcm_itrf_from_crf(tt, ut1, 0.0, 0.0) - a).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Frames, GeodeticLatitudeOffset) {
  // At h = 0: tan φc = (1 − f)² tan φg (WGS84 f = 1/298.257223563).
  const double f = 1.0 / 298.257223563;
  for (const double lat_deg : {-80.0, -45.0, 0.0, 10.0, 45.0, 89.0}) {
    const Geodetic g{lat_deg * kDegToRad, 0.3, 0.0};
    const double expected = g.lat - std::atan((1 - f) * (1 - f) * std::tan(g.lat));
    EXPECT_NEAR(geodetic_minus_geocentric_latitude(g), expected, 1e-12);
    const Geodetic back = geodetic_from_cartesian(cartesian_from_geodetic(g));
    EXPECT_NEAR(back.lat, g.lat, 1e-12);
    EXPECT_NEAR(back.height, 0.0, 1e-6);
  }
}

TEST(Frames, GeodeticNecRotationIsItsOwnInverse) {
  const Vec3 b(21000.0, -3000.0, 40000.0);
  const double psi = 0.0033;
  EXPECT_LT((geocentric_nec_from_geodetic_ned(geodetic_ned_from_geocentric_nec(b, psi), psi) - b).norm(), 1e-10);
  EXPECT_NEAR(geodetic_ned_from_geocentric_nec(b, psi).norm(), b.norm(), 1e-9);
  // Northern hemisphere (ψ > 0): the geodetic north axis leans towards geocentric down.
  EXPECT_GT(geodetic_ned_from_geocentric_nec(Vec3(0, 0, 1), psi).x(), 0.0);
}

TEST(Frames, CachedCrfToItrfMatchesErfa) {
  CrfToItrf c2t;
  auto t = fgmcal::time::TaiTime::parse_iso_utc("2023-11-20T00:00:00");
  const fgmcal::time::EopValue eop{0.1, 1e-6, 2e-6};
  double worst = 0.0;
  for (int i = 0; i < 3000; ++i) {
    const auto ti = t.plus_seconds(i * 7.3);
    worst = std::max(worst, (c2t(ti, eop) - dcm_itrf_from_crf(ti, eop)).cwiseAbs().maxCoeff());
  }
  // Precession-nutation is smooth over 10 min: linear interpolation errs by
  // ~(Δt²/8)·|C̈| ≈ 1e-12; the bound is 1e-11 rad (0.002 mas).
  EXPECT_LT(worst, 1e-11);
}

TEST(Frames, SunDirectionAtTheEquinoxAndSolstice) {
  // At the March equinox (2024-03-20T03:06 UTC) the Sun is at the true
  // equinox of date, which precession has moved along the ecliptic by
  // ψ = 50.29"/yr × 24.2 yr = 0.338° since J2000: in the CRF it sits at
  // δ = −ψ sin ε = −0.134° (±0.01° for the Sun's motion over the minute
  // and nutation). At the June solstice δ = ε = 23.44° on the true equator,
  // within 0.2° in the CRF.
  const Vec3 e = sun_direction_crf(fgmcal::time::TaiTime::parse_iso_utc("2024-03-20T03:06:00"));
  EXPECT_GT(e.x(), 0.9999);
  EXPECT_NEAR(std::asin(e.z()) / kDegToRad, -0.134, 0.01);
  const Vec3 s = sun_direction_crf(fgmcal::time::TaiTime::parse_iso_utc("2024-06-20T20:51:00"));
  EXPECT_NEAR(std::asin(s.z()) / kDegToRad, 23.44, 0.2);
}

TEST(Frames, CachedSunDirectionMatchesErfa) {
  SunDirection sun;
  const auto t = fgmcal::time::TaiTime::parse_iso_utc("2024-01-10T00:00:00");
  double worst = 0.0;
  for (int i = 0; i < 500; ++i) {
    const auto ti = t.plus_seconds(i * 97.0);
    worst = std::max(worst, (sun(ti) - sun_direction_crf(ti)).norm());
  }
  EXPECT_LT(worst, 1e-7);  // chord-vs-arc error of 0.04° steps: (7e-4)²/8 ≈ 6e-8 rad
}
