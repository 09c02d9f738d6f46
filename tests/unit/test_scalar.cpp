// The scalar-calibration estimator on synthetic pairs: analytic Jacobian,
// recovery of known parameters, Huber robustness, honest failure.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <tuple>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/calib/stability.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/robust/huber.hpp"

using namespace fgmcal::calib;

namespace {

constexpr double kDeg = fgmcal::frames::kDegToRad;

struct Truth {
  Eigen::Vector3d b{-39.53, -1.54, -4.08};
  Eigen::Vector3d S{0.9997, 0.9992, 0.9993};
  Eigen::Vector3d u_deg{-0.0118, -0.0005, 0.0248};
  double shift = 0.0;
  Eigen::Matrix<double, 3, 5> C = Eigen::Matrix<double, 3, 5>::Zero();
  Eigen::Vector3d ks = Eigen::Vector3d::Zero(), ko = Eigen::Vector3d::Zero();
};

Eigen::Matrix3d P_of(const Eigen::Vector3d& u_deg) {
  const double s1 = std::sin(u_deg[0] * kDeg), c1 = std::cos(u_deg[0] * kDeg);
  const double s2 = std::sin(u_deg[1] * kDeg), s3 = std::sin(u_deg[2] * kDeg);
  Eigen::Matrix3d P;
  P << 1, 0, 0, -s1, c1, 0, s2, s3, std::sqrt(1 - s2 * s2 - s3 * s3);
  return P;
}

// Pairs from the forward model F = S(1 + ks ΔT) P B + b + ko ΔT + C h + noise, with
// the field turning over all directions (as in orbit) and |B| 20–50 µT.
std::vector<ScalarPair> make_pairs(const Truth& tr, std::size_t n, double fgm_noise, double cdsm_noise,
                                   std::uint32_t seed, bool full_coverage = true) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<ScalarPair> out(n);
  const Eigen::Matrix3d P = P_of(tr.u_deg);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i);
    const double ph = 2 * fgmcal::frames::kPi * t / 5600.0, ph2 = 2 * fgmcal::frames::kPi * t / 86400.0;
    Eigen::Vector3d dir = full_coverage ? Eigen::Vector3d(std::cos(ph) * std::cos(3 * ph2), std::sin(ph), std::cos(ph) * std::sin(3 * ph2) + 0.3)
                                        : Eigen::Vector3d(1.0, 0.02 * std::sin(ph), 0.01 * std::cos(ph));
    dir.normalize();
    const double mag = 35000.0 + 15000.0 * std::sin(2 * ph + 0.3);
    const double dmag = 15000.0 * 2 * 2 * fgmcal::frames::kPi / 5600.0 * std::cos(2 * ph + 0.3);
    ScalarPair p;
    p.t = t;
    p.dt_sensor_degC = 3.0 * std::sin(ph + 1.0) + 2.0 * std::sin(ph2);
    p.t_sensor_degC = 20.0 + p.dt_sensor_degC;
    for (int k = 0; k < 5; ++k) p.hk[k] = (k < 2 ? 4.0 : 2.0) * std::sin(ph * (k + 1) + k) + (k == 0 ? 4.0 : 0.0);
    // The FGM sees the field δ later than its tag: |B(t + δ)| = mag + δ·dmag.
    const Eigen::Vector3d B = (mag + tr.shift * dmag) * dir;
    Eigen::Matrix<double, 5, 1> h;
    for (int k = 0; k < 5; ++k) h[k] = p.hk[k];
    Eigen::Vector3d F;
    for (int a = 0; a < 3; ++a) {
      F[a] = tr.S[a] * (1 + tr.ks[a] * p.dt_sensor_degC) * (P * B)[a] + tr.b[a] + tr.ko[a] * p.dt_sensor_degC +
             (tr.C * h)[a] + fgm_noise * g(rng);
    }
    p.f_nT = {F[0], F[1], F[2]};
    p.b_cdsm_nT = mag + cdsm_noise * g(rng);
    p.db_cdsm_dt = dmag;
    out[i] = p;
  }
  return out;
}

}  // namespace

TEST(ScalarModel, AnalyticJacobianMatchesNumericDifferences) {
  ScalarOptions o;
  o.time_shift = o.hk_coupling = o.temperature_terms = true;
  const ScalarModel m(o);
  ASSERT_EQ(m.size(), 9 + 1 + 15 + 6);
  Truth tr;
  const auto pairs = make_pairs(tr, 50, 0.0, 0.0, 1);
  std::mt19937 rng(2);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::VectorXd x = m.initial();
  for (int i = 0; i < 3; ++i) {
    x[i] = 40 * g(rng);
    x[3 + i] = 1.0 + 1e-3 * g(rng);
    x[6 + i] = 0.01 * g(rng);  // rad: far larger than in flight, to exercise every term
  }
  for (int i = 9; i < m.size(); ++i) x[i] = 0.01 * g(rng);
  std::vector<double> J(m.size());
  for (const auto& p : pairs) {
    m.residual(x, p, J.data());
    for (int k = 0; k < m.size(); ++k) {
      // Central differences with a step scaled to the parameter: truncation h²·r''' and
      // rounding 1e-16·|B|/h balance near h ≈ 1e-5 relative; 1e-6 relative agreement.
      const double h = 1e-5 * std::max(1.0, std::abs(x[k]));
      Eigen::VectorXd xp = x, xm = x;
      xp[k] += h;
      xm[k] -= h;
      const double num = (m.residual(xp, p, nullptr) - m.residual(xm, p, nullptr)) / (2 * h);
      EXPECT_NEAR(J[k], num, 1e-6 * std::max(1.0, std::abs(num))) << m.names()[k];
    }
  }
}

TEST(ScalarFit, RecoversTruthFromNoiseFreePairs) {
  Truth tr;
  const auto pairs = make_pairs(tr, 20000, 0.0, 0.0, 3);
  const ScalarResult r = calibrate_scalar(pairs);
  ASSERT_TRUE(r.usable) << r.reason;
  for (int i = 0; i < 3; ++i) {
    // Exact data: the solution is exact to the solver's rounding.
    EXPECT_NEAR(r.parameters.offsets_nT[i], tr.b[i], 1e-6);
    EXPECT_NEAR(r.parameters.sensitivities[i], tr.S[i], 1e-10);
    EXPECT_NEAR(r.parameters.nonorthogonality_deg[i], tr.u_deg[i], 1e-8);
  }
  EXPECT_LT(r.rms_nT, 1e-6);
}

TEST(ScalarFit, HuberKeepsOnePercentGrossOutliersOut) {
  Truth tr;
  auto pairs = make_pairs(tr, 86400, 0.1, 0.05, 4);
  const ScalarResult clean = calibrate_scalar(pairs);
  std::mt19937 rng(5);
  for (std::size_t i = 0; i < pairs.size(); i += 100) pairs[i].b_cdsm_nT += (rng() % 2 ? 50.0 : -50.0);
  const ScalarResult r = calibrate_scalar(pairs);
  ASSERT_TRUE(r.usable) << r.reason;
  EXPECT_EQ(r.n_rejected_outliers, 864u);  // ±50 nT is > 400 σ: every one of them, nothing else
  for (int i = 0; i < 3; ++i) {
    // The outliers are rejected, so the solution is the clean one to within a fraction of σ.
    EXPECT_NEAR(r.parameters.offsets_nT[i], clean.parameters.offsets_nT[i], 0.2 * clean.sigma.offsets_nT[i] + 1e-4);
    EXPECT_NEAR(r.parameters.offsets_nT[i], tr.b[i], 0.03);
    EXPECT_NEAR(r.parameters.sensitivities[i], tr.S[i], 3e-6);
  }
  // Residual scatter: FGM 0.1 nT along B and CDSM 0.05 nT → 0.112 nT.
  EXPECT_NEAR(r.rms_nT, 0.1118, 0.01);
}

TEST(ScalarFit, AllOptionsRecoverShiftCouplingsAndTemperatureTerms) {
  Truth tr;
  tr.shift = 0.035;
  tr.C << 0.3, -0.1, 1.2, -0.4, 0.2, 0.1, 0.5, 0.8, -1.5, 2.0, -0.2, 0.15, 0.6, -0.9, 1.1;
  tr.ks << 3e-6, -2e-6, 4e-6;
  tr.ko << 0.03, -0.02, 0.04;
  const auto pairs = make_pairs(tr, 86400, 0.1, 0.05, 6);
  ScalarOptions o;
  o.time_shift = o.hk_coupling = o.temperature_terms = true;
  const ScalarResult r = calibrate_scalar(pairs, o);
  ASSERT_TRUE(r.usable) << r.reason;
  EXPECT_NEAR(r.parameters.time_shift_s, 0.035, 0.002);
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 5; ++k) EXPECT_NEAR(r.parameters.hk_coupling_nT[i][k], tr.C(i, k), 0.02) << i << "," << k;
    EXPECT_NEAR(r.parameters.scale_per_degC[i], tr.ks[i], 1e-6);
    EXPECT_NEAR(r.parameters.offset_nT_per_degC[i], tr.ko[i], 0.01);
    EXPECT_NEAR(r.parameters.offsets_nT[i], tr.b[i], 0.1);
  }
  EXPECT_NEAR(r.rms_nT, 0.1118, 0.01);
  // Without the options the same data leave nT-level residuals.
  const ScalarResult plain = calibrate_scalar(pairs);
  EXPECT_GT(plain.rms_nT, 1.0);
}

TEST(ScalarFit, PoorCoverageIsReportedNotStored) {
  Truth tr;
  const auto pairs = make_pairs(tr, 20000, 0.1, 0.05, 7, false);  // the field barely leaves one axis
  const ScalarResult r = calibrate_scalar(pairs);
  const ScalarResult good = calibrate_scalar(make_pairs(tr, 20000, 0.1, 0.05, 7));
  EXPECT_TRUE(good.usable);
  EXPECT_LT(good.condition, 100.0);  // all directions: O(10)
  EXPECT_GT(r.condition, 1e6);       // one direction ± 1°: O(1e7)
  EXPECT_FALSE(r.usable);
  EXPECT_NE(r.reason.find("ill-conditioned"), std::string::npos) << r.reason;
  const ScalarResult few = calibrate_scalar(std::span(pairs).first(100));
  EXPECT_FALSE(few.usable);
  EXPECT_NE(few.reason.find("too few"), std::string::npos);
  // Stored and exported, neither carries an estimate as numbers: null beside the reason.
  for (const ScalarResult* f : {&r, &few}) {
    DayResult d;
    d.date = "2023-11-20";
    d.fit = *f;
    const nlohmann::json j = day_json(d, ScalarOptions{});
    EXPECT_FALSE(j["usable"].get<bool>());
    EXPECT_EQ(j["reason"], f->reason);
    for (const char* k : {"rms_nT", "robust_sigma_nT", "offsets_nT", "sensitivities", "nonorthogonality_deg", "sigma"})
      EXPECT_TRUE(j[k].is_null()) << k << ": " << j[k];
    EXPECT_FALSE(j.contains("correlation"));
    const DayRecord back = read_day_record(j);  // and the record reads back as unusable with its reason
    EXPECT_FALSE(back.usable);
    EXPECT_EQ(back.reason, f->reason);
  }
}

TEST(ScalarFit, NonFinitePairsAreCounted) {
  Truth tr;
  auto pairs = make_pairs(tr, 20000, 0.1, 0.05, 8);
  pairs[10].f_nT[1] = std::nan("");
  pairs[20].b_cdsm_nT = std::numeric_limits<double>::infinity();
  const ScalarResult r = calibrate_scalar(pairs);
  EXPECT_EQ(r.n_rejected_nonfinite, 2u);
  EXPECT_EQ(r.n_used + r.n_rejected, pairs.size());
  EXPECT_TRUE(r.usable);
}

TEST(Stability, TrendOfALine) {
  std::vector<double> d, v, ts;
  for (int i = 0; i < 50; ++i) {
    d.push_back(i);
    v.push_back(1.0 + 2e-6 * i + (i % 2 ? 1e-6 : -1e-6));
    ts.push_back(20.0);
  }
  const Trend t = trend(d, v, ts);
  // ±1e-6 alternation about the line: slope exact to 1e-8/day, scatter 1e-6 (n−2 dof: ×sqrt(50/48)).
  EXPECT_NEAR(t.slope_per_day, 2e-6, 2e-8);
  EXPECT_NEAR(t.std_about_trend, 1e-6 * std::sqrt(50.0 / 48.0), 2e-8);
  EXPECT_NEAR(t.mean, 1.0 + 2e-6 * 24.5, 1e-9);
}

TEST(Stability, CorrelationWithTemperature) {
  std::vector<double> d, v, ts, te;
  for (int i = 0; i < 60; ++i) {
    const double T = 20.0 + 4.0 * std::sin(2 * fgmcal::frames::kPi * i / 52.0);
    d.push_back(i);
    ts.push_back(T);
    te.push_back(25.0 + std::cos(i * 1.7));
    v.push_back(1.0 + 2e-6 * (T - 20.0));  // follows the sensor temperature only
  }
  const Trend t = trend(d, v, ts, te);
  EXPECT_NEAR(t.corr_t_sensor, 1.0, 1e-9);
  EXPECT_LT(std::abs(t.corr_t_electronics), 0.3);
}

// The model's sines and cosines of the non-orthogonality angles (a series below 0.05 rad,
// libm above) are libm's to rounding: within 2 ulp of std::sin and std::cos at angles on
// both sides of the switch, and exact at zero.
TEST(ScalarModel, SinesAndCosinesOfTheAnglesAreLibmsToRounding) {
  const ScalarModel m(ScalarOptions{});
  Eigen::VectorXd x = m.initial();
  const double eps = std::numeric_limits<double>::epsilon();
  int checked = 0;
  for (double a = -0.1; a <= 0.1; a += 1.37e-4) {
    for (double v : {a, a * 1e-3, a * 1e-7}) {
      x[6] = v;
      x[7] = -v;
      x[8] = 0.5 * v;
      const auto q = m.prepare(x);
      for (const auto& [s, c, u] : {std::tuple{q.s1, q.c1, x[6]}, std::tuple{q.s2, q.c2, x[7]}, std::tuple{q.s3, q.c3, x[8]}}) {
        EXPECT_LE(std::abs(s - std::sin(u)), 2 * eps * std::abs(std::sin(u))) << u;
        EXPECT_LE(std::abs(c - std::cos(u)), 2 * eps) << u;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 4000);
  x.segment<3>(6).setZero();
  const auto q = m.prepare(x);
  EXPECT_EQ(q.s1, 0.0);
  EXPECT_EQ(q.c1, 1.0);
}

// The median and MAD of single-precision values by radix selection (the spline fit's scale over
// a window of millions of residuals, with no copy of them) equal those of median_inplace and
// mad_sigma on the same numbers held as doubles, to the last bit: odd and even counts, one and
// two values, heavy tails, ties, negative zero, and values skipped by the visitor.
TEST(RobustScale, RadixSelectedMadEqualsTheOneOnACopy) {
  std::mt19937 rng(31);
  std::student_t_distribution<double> heavy(2.0);
  for (std::size_t n : {1u, 2u, 7u, 1000u, 100001u}) {
    std::vector<float> f(n);
    for (auto& x : f) x = static_cast<float>(0.3 * heavy(rng));
    if (n > 10) {
      f[3] = f[4] = f[5];  // ties
      f[6] = -0.0f;
      f[7] = 0.0f;
    }
    std::vector<double> d;
    for (std::size_t i = 0; i < n; ++i)
      if (i % 5 != 4 || n < 10) d.push_back(f[i]);  // every fifth value skipped (a rejected item)
    std::vector<double> scratch, dm = d;
    const double mad = fgmcal::robust::mad_sigma(d, scratch), med = fgmcal::robust::median_inplace(dm);
    const auto [m2, s2] = fgmcal::robust::median_and_mad_sigma(d.size(), [&](auto&& visit) {
      for (std::size_t i = 0; i < n; ++i)
        if (i % 5 != 4 || n < 10) visit(f[i]);
    });
    EXPECT_EQ(m2, med) << n;
    EXPECT_EQ(s2, mad) << n;
  }
  const auto [m0, s0] = fgmcal::robust::median_and_mad_sigma(0, [](auto&&) {});
  EXPECT_TRUE(std::isnan(m0) && std::isnan(s0));
}
