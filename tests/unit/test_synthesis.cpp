// The synthesis kernel against closed forms and an independent potential.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/core/frames.hpp"

using namespace fgmcal::geomag;

namespace {

constexpr double kA = kReferenceRadiusKm;

// Schmidt semi-normalised P_n^m from the C++17 special function (which has no
// Condon–Shortley phase): an implementation independent of the kernel.
double schmidt(int n, int m, double x) {
  const double p = std::assoc_legendre(n, m, x);
  if (m == 0) return p;
  return std::sqrt(2.0 * std::exp(std::lgamma(n - m + 1.0) - std::lgamma(n + m + 1.0))) * p;
}

// V/a summed directly (internal and external), for finite differences.
double potential(const std::vector<double>& gi, int ni, const std::vector<double>& ge, int ne, double r,
                 double theta, double phi) {
  double v = 0.0;
  const double x = std::cos(theta);
  for (int n = 1; n <= std::max(ni, ne); ++n) {
    for (int m = 0; m <= n; ++m) {
      const double y = schmidt(n, m, x);
      const double c = std::cos(m * phi), s = std::sin(m * phi);
      if (n <= ni) {
        const double g = gi[coefficient_index(n, m)], h = m ? gi[coefficient_index(n, -m)] : 0.0;
        v += std::pow(kA / r, n + 1) * (g * c + h * s) * y;
      }
      if (n <= ne) {
        const double g = ge[coefficient_index(n, m)], h = m ? ge[coefficient_index(n, -m)] : 0.0;
        v += std::pow(r / kA, n) * (g * c + h * s) * y;
      }
    }
  }
  return kA * v;
}

std::vector<double> random_coefficients(int nmax, std::mt19937& rng, double scale) {
  std::normal_distribution<double> d(0.0, 1.0);
  std::vector<double> c(coefficient_count(nmax));
  for (int n = 1; n <= nmax; ++n)
    for (int k = coefficient_index(n, 0); k < coefficient_index(n, 0) + 2 * n + 1; ++k) c[k] = scale * d(rng) / n;
  return c;
}

}  // namespace

TEST(Synthesis, AxialDipoleClosedForm) {
  Synthesizer s(1);
  SynthesisWorkspace ws;
  const std::vector<double> g{-29000.0, 0.0, 0.0};
  const double r = 6821.2, th = 1.1, ph = 0.4;
  const FieldRtp b = s.point({g.data(), nullptr, 1, 1}, {}, r, th, ph, ws);
  const double q = std::pow(kA / r, 3);
  EXPECT_NEAR(b.r, 2 * g[0] * q * std::cos(th), 1e-9);
  EXPECT_NEAR(b.theta, g[0] * q * std::sin(th), 1e-9);
  EXPECT_NEAR(b.phi, 0.0, 1e-12);
}

TEST(Synthesis, UniformExternalField) {
  // q_1^0 alone: V = a (r/a) q cosθ = q z, so B = −q ẑ everywhere.
  Synthesizer s(1);
  SynthesisWorkspace ws;
  const std::vector<double> q{20.0, 0.0, 0.0};
  const double th = 0.7;
  const FieldRtp b = s.point({}, {q.data(), nullptr, 1, 1}, 7000.0, th, 1.0, ws);
  EXPECT_NEAR(b.r, -20.0 * std::cos(th), 1e-12);
  EXPECT_NEAR(b.theta, 20.0 * std::sin(th), 1e-12);
}

TEST(Synthesis, GradientOfAnIndependentPotential) {
  std::mt19937 rng(42);
  const int ni = 13, ne = 3;
  const auto gi = random_coefficients(ni, rng, 3000.0);
  const auto ge = random_coefficients(ne, rng, 30.0);
  Synthesizer s(ni);
  SynthesisWorkspace ws;
  std::uniform_real_distribution<double> th(0.05, 3.09), ph(-3.14, 3.14), rr(6400.0, 7200.0);
  for (int i = 0; i < 50; ++i) {
    const double r = rr(rng), t = th(rng), p = ph(rng);
    const FieldRtp b = s.point({gi.data(), nullptr, 1, ni}, {ge.data(), nullptr, 1, ne}, r, t, p, ws);
    // Five-point differences with h = 1e-3 (km, rad): truncation ~h⁴·n⁵ ≈ 4e-7
    // relative; rounding ~1e-16·|V|/h with |V| ≈ 2e8 nT·km gives ~2e-5 nT.
    // The field is ~1e4 nT, so 1e-4 nT tests every digit that matters.
    const double h = 1e-3;
    auto V = [&](double r_, double t_, double p_) { return potential(gi, ni, ge, ne, r_, t_, p_); };
    auto d5 = [&](auto f) { return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h); };
    const double br = -d5([&](double e) { return V(r + e, t, p); });
    const double bt = -d5([&](double e) { return V(r, t + e, p); }) / r;
    const double bp = -d5([&](double e) { return V(r, t, p + e); }) / (r * std::sin(t));
    EXPECT_NEAR(b.r, br, 1e-4);
    EXPECT_NEAR(b.theta, bt, 1e-4);
    EXPECT_NEAR(b.phi, bp, 1e-4);
  }
}

TEST(Synthesis, PolesAreFiniteAndContinuous) {
  std::mt19937 rng(9);
  const int n = 20;
  const auto g = random_coefficients(n, rng, 3000.0);
  Synthesizer s(n);
  SynthesisWorkspace ws;
  for (const double pole : {0.0, fgmcal::frames::kPi}) {
    const double phi = 0.77;
    const FieldRtp at = s.point({g.data(), nullptr, 1, n}, {}, 6871.2, pole, phi, ws);
    const double near = pole == 0.0 ? 1e-9 : pole - 1e-9;
    const FieldRtp close = s.point({g.data(), nullptr, 1, n}, {}, 6871.2, near, phi, ws);
    ASSERT_TRUE(std::isfinite(at.r) && std::isfinite(at.theta) && std::isfinite(at.phi));
    // ∂B/∂θ is at most ~n·|B| ≈ 2e5 nT/rad here, so 1e-9 rad moves B by ≤ 2e-4 nT.
    EXPECT_NEAR(at.r, close.r, 1e-3);
    EXPECT_NEAR(at.theta, close.theta, 1e-3);
    EXPECT_NEAR(at.phi, close.phi, 1e-3);
    EXPECT_GT(std::abs(at.phi), 1.0);  // B_φ at the pole is a real, non-zero horizontal component
  }
}

TEST(Synthesis, BlockEqualsSinglePoints) {
  std::mt19937 rng(4);
  const int n = 60;
  const auto g = random_coefficients(n, rng, 3000.0);
  const auto dg = random_coefficients(n, rng, 0.1);
  Synthesizer s(n);
  SynthesisWorkspace ws;
  std::uniform_real_distribution<double> th(0.0, 3.14159), ph(-3.14, 3.14), rr(6400.0, 7200.0), dtd(-0.02, 0.02);
  for (int count = 1; count <= kBlock; ++count) {
    double r[kBlock], t[kBlock], p[kBlock], dt[kBlock];
    for (int i = 0; i < count; ++i) {
      r[i] = rr(rng);
      t[i] = th(rng);
      p[i] = ph(rng);
      dt[i] = dtd(rng);
    }
    FieldRtp out[kBlock];
    s.block({g.data(), dg.data(), 1, n}, {}, count, r, t, p, dt, out, ws);
    for (int i = 0; i < count; ++i) {
      std::vector<double> gi(g.size());
      for (std::size_t k = 0; k < g.size(); ++k) gi[k] = g[k] + dg[k] * dt[i];
      const FieldRtp one = s.point({gi.data(), nullptr, 1, n}, {}, r[i], t[i], p[i], ws);
      // Same arithmetic up to FMA contraction in the vector path: 1e-9 nT of ~1e4 nT.
      EXPECT_NEAR(out[i].r, one.r, 1e-9);
      EXPECT_NEAR(out[i].theta, one.theta, 1e-9);
      EXPECT_NEAR(out[i].phi, one.phi, 1e-9);
    }
  }
}

TEST(Synthesis, DegreeWindow) {
  // Degrees [nmin, nmax] of a set equal the full set minus the others.
  std::mt19937 rng(8);
  const int n = 15;
  const auto g = random_coefficients(n, rng, 1000.0);
  Synthesizer s(n);
  SynthesisWorkspace ws;
  const FieldRtp all = s.point({g.data(), nullptr, 1, n}, {}, 6800.0, 1.2, 0.3, ws);
  const FieldRtp low = s.point({g.data(), nullptr, 1, 4}, {}, 6800.0, 1.2, 0.3, ws);
  const FieldRtp high = s.point({g.data(), nullptr, 5, n}, {}, 6800.0, 1.2, 0.3, ws);
  EXPECT_NEAR(all.r, low.r + high.r, 1e-9);
  EXPECT_NEAR(all.theta, low.theta + high.theta, 1e-9);
  EXPECT_NEAR(all.phi, low.phi + high.phi, 1e-9);
}

TEST(Spectrum, LowesMauersbergerAndCorrelation) {
  std::vector<double> c(coefficient_count(2), 0.0);
  c[coefficient_index(1, 0)] = -3.0;
  c[coefficient_index(1, 1)] = 4.0;   // R_1 = 2·(9 + 16) = 50 at r = a
  c[coefficient_index(2, -2)] = 1.0;  // R_2 = 3·1 = 3
  const auto r = lowes_mauersberger(c, 2, kA);
  EXPECT_DOUBLE_EQ(r[0], 50.0);
  EXPECT_DOUBLE_EQ(r[1], 3.0);
  const auto r2 = lowes_mauersberger(c, 2, 2 * kA);  // (a/r)^{2n+4}
  EXPECT_DOUBLE_EQ(r2[0], 50.0 / 64.0);
  auto neg = c;
  for (auto& v : neg) v = -v;
  const auto rho = degree_correlation(c, neg, 2);
  EXPECT_DOUBLE_EQ(rho[0], -1.0);
  EXPECT_DOUBLE_EQ(rho[1], -1.0);
}
