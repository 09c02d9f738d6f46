// Euler estimation pieces on synthetic data: Wahba, the IRLS estimator,
// selection flags, the Lomb–Scargle periodogram.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fgmcal/core/rotation.hpp"
#include "fgmcal/euler/euler.hpp"
#include "fgmcal/core/frames.hpp"

using namespace fgmcal;
using euler::Mat3;
using euler::Vec3;

namespace {
constexpr double kDeg = fgmcal::frames::kDegToRad;

std::vector<euler::VectorSample> synthetic(const std::array<double, 3>& e_deg, int n, double noise, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  const Mat3 R = rotation::dcm_from_euler323({e_deg[0] * kDeg, e_deg[1] * kDeg, e_deg[2] * kDeg});
  std::vector<euler::VectorSample> v(n);
  for (int i = 0; i < n; ++i) {
    auto& s = v[i];
    const rotation::Quaternion q = rotation::Quaternion{g(rng), g(rng), g(rng), g(rng)}.normalized();
    s.dcm_asc_itrf = rotation::dcm_from_quaternion(q);
    s.b_model_itrf = 40000.0 * Vec3(g(rng), g(rng), g(rng)).normalized();
    s.r_itrf_m = 6.8e6 * Vec3(g(rng), g(rng), 0.3 * g(rng)).normalized();
    s.b_fgm = R * s.dcm_asc_itrf * s.b_model_itrf + noise * Vec3(g(rng), g(rng), g(rng));
    s.dst = -10.0 + 5.0 * std::sin(i * 0.001);
  }
  return v;
}
}  // namespace

TEST(Wahba, RecoversARotationExactly) {
  const auto s = synthetic({30.0, 100.0, -60.0}, 50, 0.0, 1);
  std::vector<Vec3> a, b;
  for (const auto& x : s) {
    a.push_back(x.dcm_asc_itrf * x.b_model_itrf);
    b.push_back(x.b_fgm);
  }
  const auto e = rotation::euler323_from_dcm(euler::wahba(a, b));
  EXPECT_NEAR(e[0] / kDeg, 30.0, 1e-9);
  EXPECT_NEAR(e[1] / kDeg, 100.0, 1e-9);
  EXPECT_NEAR(e[2] / kDeg, -60.0, 1e-9);
}

TEST(EulerEstimator, RecoversTheMissionAnglesWithHonestSigma) {
  // 0.5 nT per component on 40 µT: σ per angle ≈ 0.5/40000/sqrt(n·2/3) rad ≈ 0.04″ for n = 20000.
  const std::array<double, 3> truth{89.93, 55.33, 0.41};
  double sum2 = 0.0;
  int m = 0;
  for (std::uint32_t seed = 1; seed <= 10; ++seed) {
    const auto s = synthetic(truth, 20000, 0.5, seed);
    const euler::EulerResult r = euler::estimate_euler(s);
    ASSERT_TRUE(r.usable) << r.reason;
    for (int k = 0; k < 3; ++k) {
      const double err = (r.euler_deg[k] - truth[k]) * 3600.0;
      EXPECT_LT(std::abs(err), 5.0 * r.sigma_arcsec[k]);
      sum2 += (err / r.sigma_arcsec[k]) * (err / r.sigma_arcsec[k]);
      ++m;
    }
  }
  const double ratio = std::sqrt(sum2 / m);  // 30 unit normals: 1 ± 0.13
  EXPECT_GT(ratio, 0.6);
  EXPECT_LT(ratio, 1.5);
}

TEST(EulerEstimator, ExternalFieldTermsAreRecovered) {
  const std::array<double, 3> truth{89.93, 55.33, 0.41};
  auto s = synthetic(truth, 30000, 0.3, 3);
  const std::array<double, 6> p{15.0, 1.0, -2.0, -0.8, 0.05, 0.03};
  const Mat3 R = rotation::dcm_from_euler323({truth[0] * kDeg, truth[1] * kDeg, truth[2] * kDeg});
  for (auto& x : s) x.b_fgm += R * x.dcm_asc_itrf * euler::external_field_itrf(p, x.dst, x.r_itrf_m, 0.27);
  euler::EulerOptions o;
  o.external_dst = true;
  const euler::EulerResult r = euler::estimate_euler(s, o);
  ASSERT_TRUE(r.usable) << r.reason;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(r.euler_deg[k], truth[k], 5.0 * r.sigma_arcsec[k] / 3600.0);
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(r.external_nT[k], p[k], 5.0 * r.external_sigma_nT[k] + 1e-6) << k;
  // Without the terms the unmodelled ~16 nT field stays in the residuals.
  const euler::EulerResult plain = euler::estimate_euler(s);
  EXPECT_NEAR(r.robust_sigma_nT, 0.3, 0.03);
  EXPECT_GT(plain.robust_sigma_nT, 5.0);
}

TEST(Selection, FlagsEachCriterion) {
  std::vector<euler::VectorSample> v(6);
  for (auto& s : v) {
    s.kp = 1.0;
    s.dst = -5.0;
    s.ddst_dt = 0.0;
    s.imf_by = 1.0;
    s.mlt_h = 23.0;
  }
  v[1].kp = 2.0;      // paper: Kp < 2, strictly
  v[2].dst = -15.0;   // |Dst| < 15
  v[3].imf_by = 3.5;  // night: |By| < 3
  v[4].mlt_h = 4.0;   // night: MLT 21–03 (wraps midnight)
  v[5].dst = std::nan("");
  const auto c = euler::apply_selection(v, euler::Selection::preset("night"));
  EXPECT_EQ(v[0].flags, 0u);
  EXPECT_EQ(v[1].flags, euler::kKp);
  EXPECT_EQ(v[2].flags, euler::kDst);
  EXPECT_EQ(v[3].flags, euler::kImfBy);
  EXPECT_EQ(v[4].flags, euler::kMlt);
  EXPECT_EQ(v[5].flags, euler::kIndexMissing);
  EXPECT_EQ(c.at("kp"), 1u);
  EXPECT_EQ(c.at("mlt"), 1u);
  v[4].mlt_h = 2.5;
  euler::apply_selection(v, euler::Selection::preset("night"));
  EXPECT_EQ(v[4].flags, 0u);
  euler::apply_selection(v, euler::Selection::preset("paper"));
  EXPECT_EQ(v[3].flags, 0u);  // paper has no By or MLT criterion
  EXPECT_THROW(euler::Selection::preset("dayside"), std::invalid_argument);
}

TEST(LombScargle, FindsAPeriodInUnevenSamplesAndRejectsNoise) {
  std::mt19937 rng(2);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> t, y, noise;
  for (double d = 0; d < 150; d += 3.0) {
    if (u(rng) < 0.2) continue;  // gaps
    t.push_back(d + u(rng));
    y.push_back(3.0 * std::sin(2 * fgmcal::frames::kPi * t.back() / 52.0) + g(rng));
    noise.push_back(g(rng));
  }
  const auto p = euler::lomb_scargle(t, y, 7.0, 150.0);
  EXPECT_NEAR(p.period_days, 52.0, 3.0);
  EXPECT_LT(p.false_alarm, 1e-3);
  const auto q = euler::lomb_scargle(t, noise, 7.0, 150.0);
  EXPECT_GT(q.false_alarm, 0.01);
}
