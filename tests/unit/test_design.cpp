// Design-matrix basis functions against the synthesis kernel: Σ_k c_k basis_k
// must equal the field synthesised from the coefficient set c.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fgmcal/geomag/design.hpp"
#include "fgmcal/geomag/synthesis.hpp"
#include "fgmcal/core/frames.hpp"

using namespace fgmcal::geomag;

namespace {

struct Case {
  double r_km, theta, phi;
};

void check(Source source, int nmax, const std::vector<Case>& cases) {
  std::mt19937_64 rng(7);
  // Coefficients with a realistic decrease with degree (nT), so that every degree matters.
  std::vector<double> c(coefficient_count(nmax));
  for (int n = 1; n <= nmax; ++n)
    for (int m = -n; m <= n; ++m) c[coefficient_index(n, m)] = std::normal_distribution<double>(0.0, 3e4 / std::pow(3.0, n))(rng);
  const Synthesizer syn(nmax);
  SynthesisWorkspace ws;
  const DesignBasis basis(nmax);
  std::vector<double> br(basis.count()), bt(basis.count()), bp(basis.count());
  Expansion with{c.data(), nullptr, 1, nmax}, none{};
  for (const auto& k : cases) {
    const FieldRtp ref = source == Source::internal ? syn.point(with, none, k.r_km, k.theta, k.phi, ws)
                                                    : syn.point(none, with, k.r_km, k.theta, k.phi, ws);
    basis.compute(source, k.r_km, k.theta, k.phi, br.data(), bt.data(), bp.data());
    double r = 0, t = 0, p = 0;
    for (int i = 0; i < basis.count(); ++i) {
      r += c[i] * br[i];
      t += c[i] * bt[i];
      p += c[i] * bp[i];
    }
    // Both are double-precision sums of ~400 terms of at most 3e4 nT: agreement to 1e-8 nT
    // leaves room for rounding (≈ 400 · 3e4 · 1e-16 ≈ 1e-9) and nothing else.
    EXPECT_NEAR(r, ref.r, 1e-8) << "theta " << k.theta << " phi " << k.phi;
    EXPECT_NEAR(t, ref.theta, 1e-8) << "theta " << k.theta << " phi " << k.phi;
    EXPECT_NEAR(p, ref.phi, 1e-8) << "theta " << k.theta << " phi " << k.phi;
  }
}

std::vector<Case> cases() {
  std::vector<Case> v{{6371.2, 0.0, 0.3}, {6371.2, fgmcal::frames::kPi, 1.2}, {6821.0, 1e-9, -2.0}, {6821.0, 0.5, 0.1},
                      {6900.0, 1.5707963, 3.0}, {7200.0, 2.9, -0.7}};
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 50; ++i) v.push_back({6500.0 + 800.0 * u(rng), std::acos(1 - 2 * u(rng)), 2 * fgmcal::frames::kPi * u(rng)});
  return v;
}

}  // namespace

TEST(DesignBasis, InternalMatchesSynthesisToDegree19) { check(Source::internal, 19, cases()); }
TEST(DesignBasis, ExternalMatchesSynthesisToDegree3) { check(Source::external, 3, cases()); }
TEST(DesignBasis, InternalMatchesSynthesisToDegree40) { check(Source::internal, 40, cases()); }
TEST(DesignBasis, RejectsDegreeZero) { EXPECT_THROW(DesignBasis(0), std::invalid_argument); }
