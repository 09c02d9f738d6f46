// Quaternion and Euler conventions of ICD §2.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fgmcal/core/rotation.hpp"
#include "fgmcal/core/frames.hpp"

using namespace fgmcal::rotation;

namespace {
constexpr double kPi = fgmcal::frames::kPi;

// R(q) typed in from ICD §2, independently of the library.
Mat3 icd_matrix(double q0, double q1, double q2, double q3) {
  Mat3 m;
  m << 1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2),
      2 * (q1 * q2 - q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 + q0 * q1),
      2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2);
  return m;
}

Quaternion random_unit(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Quaternion{n(rng), n(rng), n(rng), n(rng)}.normalized();
}
}  // namespace

TEST(Quaternion, MatrixIsTheIcdMatrix) {
  std::mt19937 rng(11);
  for (int i = 0; i < 1000; ++i) {
    const Quaternion q = random_unit(rng);
    const Mat3 expected = icd_matrix(q.q0, q.q1, q.q2, q.q3);
    // Rounding of a few products and sums of unit-size numbers: a few ulp, 4e-15.
    EXPECT_LT((dcm_from_quaternion(q) - expected).cwiseAbs().maxCoeff(), 4e-15);
    EXPECT_LT((dcm_from_quaternion(q.negated()) - expected).cwiseAbs().maxCoeff(), 4e-15);
  }
}

TEST(Quaternion, RotationAboutZIsPassiveR3) {
  const double a = 0.7;
  const Quaternion q{std::cos(a / 2), 0.0, 0.0, std::sin(a / 2)};
  EXPECT_LT((dcm_from_quaternion(q) - r3(a)).cwiseAbs().maxCoeff(), 1e-15);
  // v_B = R v_A: the x axis of A seen from B, which is turned by +a about z.
  const Vec3 v = dcm_from_quaternion(q) * Vec3::UnitX();
  EXPECT_NEAR(v.x(), std::cos(a), 1e-15);
  EXPECT_NEAR(v.y(), -std::sin(a), 1e-15);
}

TEST(Quaternion, MatrixRoundTripBothSigns) {
  std::mt19937 rng(12);
  for (int i = 0; i < 1000; ++i) {
    const Quaternion q = random_unit(rng);
    const Quaternion back = quaternion_from_dcm(dcm_from_quaternion(q));
    EXPECT_GE(back.q0, 0.0);
    EXPECT_LT(attitude_difference(back, q), 1e-14);
    EXPECT_LT(attitude_difference(back, q.negated()), 1e-14);
  }
  // 180° rotations (q0 = 0) are the hard case for naive conversions.
  const Quaternion flip{0.0, 0.0, 1.0, 0.0};
  EXPECT_LT(attitude_difference(quaternion_from_dcm(dcm_from_quaternion(flip)), flip), 1e-14);
}

TEST(Quaternion, SlerpIsSignSafe) {
  const Quaternion a{1.0, 0.0, 0.0, 0.0};
  const Quaternion b = Quaternion{std::cos(0.05), 0.0, std::sin(0.05), 0.0};
  const Quaternion mid = slerp(a, b.negated(), 0.5);  // the far sign must not send it the long way
  EXPECT_NEAR(attitude_difference(mid, a), 0.05, 1e-12);
  EXPECT_NEAR(attitude_difference(mid, b), 0.05, 1e-12);
}

TEST(Euler323, MatrixIsR3R2R3) {
  const std::array<double, 3> e{0.3, -1.1, 2.0};
  Mat3 expected;  // R3(γ) R2(β) R3(α) multiplied out by hand, ICD §2
  const double ca = std::cos(e[0]), sa = std::sin(e[0]), cb = std::cos(e[1]), sb = std::sin(e[1]);
  const double cg = std::cos(e[2]), sg = std::sin(e[2]);
  expected << cg * cb * ca - sg * sa, cg * cb * sa + sg * ca, -cg * sb, -sg * cb * ca - cg * sa,
      -sg * cb * sa + cg * ca, sg * sb, sb * ca, sb * sa, cb;
  EXPECT_LT((dcm_from_euler323(e) - expected).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Euler323, ExtractionOverTheWholeRange) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ag(-kPi, kPi), b(1e-6, kPi - 1e-6);
  for (int i = 0; i < 20000; ++i) {
    const std::array<double, 3> e{ag(rng), b(rng), ag(rng)};
    const auto back = euler323_from_dcm(dcm_from_euler323(e));
    // Angles are recovered to ~1e-16/sin β; sin β ≥ 1e-6 here.
    const double tol = 1e-15 / std::sin(e[1]) + 1e-13;
    auto wrap = [](double x) { return std::remainder(x, 2 * kPi); };
    EXPECT_LT(std::abs(wrap(back[0] - e[0])), tol);
    EXPECT_NEAR(back[1], e[1], 1e-13);
    EXPECT_LT(std::abs(wrap(back[2] - e[2])), tol);
  }
}

TEST(Euler323, GimbalLockStillReproducesTheMatrix) {
  for (const double beta : {0.0, kPi, 1e-14, kPi - 1e-14}) {
    for (const double a : {-2.0, 0.4, 3.0}) {
      const std::array<double, 3> e{a, beta, 0.9};
      const Mat3 m = dcm_from_euler323(e);
      const auto back = euler323_from_dcm(m);
      EXPECT_LT((dcm_from_euler323(back) - m).cwiseAbs().maxCoeff(), 1e-13) << "beta " << beta << " alpha " << a;
    }
  }
}

TEST(Euler323, MissionAnglesRoundTrip) {
  const double d = kPi / 180.0;
  const std::array<double, 3> e{89.93 * d, 55.33 * d, 0.41 * d};
  const auto back = euler323_from_dcm(dcm_from_euler323(e));
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(back[k], e[k], 1e-14);
}

TEST(Euler323, PartialsMatchCentralDifferences) {
  const std::array<double, 3> e{1.2, 0.7, -2.1};
  const auto d = dcm_euler323_partials(e);
  const double h = 1e-6;
  for (int k = 0; k < 3; ++k) {
    auto ep = e, em = e;
    ep[k] += h;
    em[k] -= h;
    const Mat3 num = (dcm_from_euler323(ep) - dcm_from_euler323(em)) / (2 * h);
    // Central difference error ~ h²/6 · |R'''| ≈ 2e-13 plus rounding 1e-16/h ≈ 1e-10.
    EXPECT_LT((num - d[k]).cwiseAbs().maxCoeff(), 1e-9) << "angle " << k;
  }
}
