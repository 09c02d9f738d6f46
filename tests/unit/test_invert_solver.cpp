// The joint-inversion solver on synthetic observations from a known model:
// exact recovery without noise, robust recovery with noise and outliers,
// covariance consistent with the scatter, and clear errors for data that
// cannot determine the parameters.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fgmcal/geomag/model.hpp"
#include "fgmcal/invert/inversion.hpp"
#include "fgmcal/invert/run.hpp"
#include "fgmcal/invert/synthetic.hpp"
#include "fgmcal/core/frames.hpp"

using namespace fgmcal;
using namespace fgmcal::invert;

namespace {

constexpr double kDeg = fgmcal::frames::kDegToRad;

// A field with a realistic decrease with degree, a degree-1 external field with Dst terms, angles per set.
SyntheticTruth make_truth(int ni, int ne, int sets, std::uint64_t seed) {
  SyntheticTruth t;
  std::mt19937_64 rng(seed);
  t.internal_degree = ni;
  t.external_degree = ne;
  t.internal.assign(geomag::coefficient_count(ni), 0.0);
  for (int n = 1; n <= ni; ++n)
    for (int m = -n; m <= n; ++m)
      t.internal[geomag::coefficient_index(n, m)] = std::normal_distribution<double>(0, 3e4 / std::pow(4.0, n - 1))(rng);
  t.internal[0] = -29500.0;
  t.external.assign(geomag::coefficient_count(ne), 0.0);
  for (auto& v : t.external) v = std::normal_distribution<double>(0, 5.0)(rng);
  t.dst_coefficients = {-0.85, 0.04, -0.03};
  for (int s = 0; s < sets; ++s) t.euler_rad.push_back({(89.93 + 0.01 * s) * kDeg, 55.33 * kDeg, (0.41 - 0.01 * s) * kDeg});
  return t;
}

std::vector<Observation> synthetic(const SyntheticTruth& t, std::size_t n, double noise, double outliers, std::uint64_t seed) {
  return synthetic_observations(t, {n, noise, outliers, seed});
}

Start start_from(const SyntheticTruth& t, double angle_error_deg, double field_error_nT) {
  Start s;
  s.internal = t.internal;
  for (std::size_t k = 0; k < s.internal.size(); ++k) s.internal[k] += field_error_nT * ((k % 2) ? 1 : -1);
  for (auto e : t.euler_rad) {
    for (auto& a : e) a += angle_error_deg * kDeg;
    s.euler_rad.push_back(e);
  }
  return s;
}

}  // namespace

TEST(InvertSolver, RecoversTheModelExactlyWithoutNoise) {
  const SyntheticTruth t = make_truth(6, 2, 2, 1);
  const auto obs = synthetic(t, 6000, 0.0, 0.0, 2);
  SolverOptions o;
  o.internal_degree = 6;
  o.external_degree = 2;
  o.euler_sets = 2;
  o.threads = 2;
  const Solution s = solve(obs, o, start_from(t, 0.05, 20.0));
  ASSERT_TRUE(s.converged);
  const Layout& L = s.layout;
  // Noise-free data: what is left is rounding, amplified by the condition number (≤ 1e8 here).
  for (int k = 0; k < L.ni; ++k) EXPECT_NEAR(s.parameters[k], t.internal[k], 1e-6) << parameter_name(L, k);
  for (int k = 0; k < L.ne; ++k) EXPECT_NEAR(s.parameters[L.external_at() + k], t.external[k], 1e-6) << parameter_name(L, L.external_at() + k);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(s.parameters[L.dst_at() + k], t.dst_coefficients[k], 1e-8);
  for (int set = 0; set < 2; ++set)
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(s.parameters[L.euler_at(set) + a], t.euler_rad[set][a], 1e-10) << "set " << set;
}

TEST(InvertSolver, StartsFromAZeroField) {
  // Zero internal field, angles 0.1° off: the vector data give the field in the first step,
  // the scalar rows join once the model field exists; the solution is the same.
  const SyntheticTruth t = make_truth(10, 3, 1, 9);
  const auto obs = synthetic(t, 9000, 0.3, 0.0, 10);
  SolverOptions o;
  o.internal_degree = 10;
  o.external_degree = 3;
  o.threads = 2;
  Start zero = start_from(t, 0.1, 0.0);
  zero.internal.clear();
  const Solution a = solve(obs, o, zero);
  const Solution b = solve(obs, o, start_from(t, 0.0, 0.0));
  ASSERT_TRUE(a.converged);
  // Both iterate to the same minimum; the convergence test stops each within a small
  // fraction of σ of it.
  for (int k = 0; k < a.layout.size(); ++k)
    EXPECT_NEAR(a.parameters[k], b.parameters[k], 0.05 * b.sigma[k]) << parameter_name(a.layout, k);
}

TEST(InvertSolver, RobustToOutliersAndHonestAboutItsUncertainty) {
  const SyntheticTruth t = make_truth(8, 1, 1, 3);
  SolverOptions o;
  o.internal_degree = 8;
  o.external_degree = 1;
  o.threads = 2;
  // Twenty noise realisations: the spread of the estimates against the σ the solver reports.
  double chi2_angles = 0.0;
  int dof = 0;
  for (int rep = 0; rep < 20; ++rep) {
    const auto obs = synthetic(t, 9000, 0.5, 0.01, 100 + rep);
    const Solution s = solve(obs, o, start_from(t, 0.02, 5.0));
    ASSERT_TRUE(s.converged);
    for (int a = 0; a < 3; ++a) {
      const double z = (s.parameters[s.layout.euler_at(0) + a] - t.euler_rad[0][a]) / s.sigma[s.layout.euler_at(0) + a];
      chi2_angles += z * z;
      ++dof;
    }
    // 1 % outliers of up to ±20 nT: the Huber weights keep g10 within a few σ of the truth.
    EXPECT_LT(std::abs(s.parameters[0] - t.internal[0]), 5 * s.sigma[0]) << "rep " << rep;
    // The robust scale of each class estimates the injected 0.5 nT (MAD of 3000 values: ±3 %, plus the outliers).
    for (int c = 0; c < kClassCount; ++c) EXPECT_NEAR(s.class_sigma[c], 0.5, 0.06) << class_name(c);
  }
  // χ² of 60 standardised errors: 60 ± 11 (2σ ≈ 22) if σ is right; a σ off by 30 % would give 35 or 100.
  EXPECT_GT(chi2_angles / dof, 0.6);
  EXPECT_LT(chi2_angles / dof, 1.45);
}

TEST(InvertSolver, RefusesDataThatCannotDetermineTheModel) {
  const SyntheticTruth t = make_truth(4, 1, 1, 5);
  auto obs = synthetic(t, 3000, 0.1, 0.0, 6);
  SolverOptions o;
  o.internal_degree = 4;
  o.external_degree = 1;
  o.euler_sets = 2;  // the second set has no data
  EXPECT_THROW(solve(obs, o, start_from(t, 0.0, 0.0)), std::runtime_error);
  // All data at one point cannot separate degree-4 coefficients.
  for (auto& ob : obs) {
    ob.theta = 1.0;
    ob.phi = 0.5;
  }
  o.euler_sets = 1;
  try {
    solve(obs, o, start_from(t, 0.0, 0.0));
    FAIL() << "a singular problem was solved";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("least constrained parameter"), std::string::npos) << e.what();
  }
}

TEST(InvertConfig, RejectsUnknownKeysAndBadValuesNamingThem) {
  nlohmann::json j = {{"telemetry", {"tm"}}, {"preflight", "p.json"}, {"indices", "idx"}, {"swarm", {"sw"}},
                      {"period", {{"start", "2023-11-01"}, {"end", "2023-12-01"}}}, {"output", "out"}};
  EXPECT_NO_THROW(InversionConfig::from_json(j));
  const InversionConfig c = InversionConfig::from_json(j);
  EXPECT_EQ(c.internal_degree, 19);
  EXPECT_EQ(c.external_degree, 3);
  EXPECT_DOUBLE_EQ(c.q1_induction, 0.27);
  EXPECT_DOUBLE_EQ(c.selection.min_spacing_s, 30.0);
  auto message = [](const nlohmann::json& bad) {
    try {
      InversionConfig::from_json(bad);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  auto k = j;
  k["selection"] = {{"kp_maximum", 2}};
  EXPECT_NE(message(k).find("selection.kp_maximum"), std::string::npos) << message(k);
  k = j;
  k["period"]["end"] = "2023-10-01";
  EXPECT_NE(message(k).find("period.end"), std::string::npos) << message(k);
  k = j;
  k["selection"] = {{"mlt_window_h", {21}}};
  EXPECT_NE(message(k).find("mlt_window_h"), std::string::npos) << message(k);
  k = j;
  k["degrees"] = {{"internal", "nineteen"}};
  EXPECT_NE(message(k).find("degrees.internal"), std::string::npos) << message(k);
  k = j;
  k.erase("output");
  EXPECT_NE(message(k).find("output"), std::string::npos) << message(k);
}
