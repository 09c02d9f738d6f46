// The design-matrix basis of B = −∇V per Gauss coefficient (pole-safe).
#include "fgmcal/geomag/design.hpp"

#include <cmath>
#include <stdexcept>

namespace fgmcal::geomag {
namespace {
inline int tri(int n, int m) { return n * (n + 1) / 2 + m; }
}  // namespace

DesignBasis::DesignBasis(int nmax) : nmax_(nmax) {
  if (nmax < 1) throw std::invalid_argument("DesignBasis: nmax must be at least 1");
  diag_.assign(nmax + 1, 0.0);
  for (int m = 2; m <= nmax; ++m) diag_[m] = std::sqrt((2.0 * m - 1.0) / (2.0 * m));
  a_.assign(tri(nmax, nmax) + 1, 0.0);
  b_.assign(tri(nmax, nmax) + 1, 0.0);
  for (int m = 0; m <= nmax; ++m) {
    for (int n = m + 1; n <= nmax; ++n) {
      const double den = std::sqrt(static_cast<double>(n * n - m * m));
      a_[tri(n, m)] = (2.0 * n - 1.0) / den;
      b_[tri(n, m)] = std::sqrt(static_cast<double>((n - 1) * (n - 1) - m * m)) / den;
    }
  }
}

void DesignBasis::compute(Source source, double r_km, double theta, double phi, double* br, double* bt,
                          double* bp) const {
  const int N = nmax_;
  const int T = tri(N, N) + 1;
  // P (m = 0) or P / sin θ (m ≥ 1), and ∂P/∂θ, per (n, m).
  thread_local std::vector<double> P, dP;
  P.assign(T, 0.0);
  dP.assign(T, 0.0);
  const double c = std::cos(theta), s = std::sin(theta);
  for (int m = 0; m <= N; ++m) {
    // Seed P_m^m (or P_m^m / sin θ) and its derivative.
    if (m == 0) {
      P[0] = 1.0;
      dP[0] = 0.0;
    } else if (m == 1) {
      P[tri(1, 1)] = 1.0;  // P_1^1 / sin θ
      dP[tri(1, 1)] = c;
    } else {
      // P_m^m = k s P_{m-1}^{m-1}: in the P / sin θ form, Q_m^m = k s Q_{m-1}^{m-1};
      // ∂P_m^m/∂θ = k (c P_{m-1}^{m-1} + s ∂P_{m-1}^{m-1}) with P_{m-1}^{m-1} = s Q_{m-1}^{m-1}.
      const double q = P[tri(m - 1, m - 1)], dq = dP[tri(m - 1, m - 1)];
      P[tri(m, m)] = diag_[m] * s * q;
      dP[tri(m, m)] = diag_[m] * (c * s * q + s * dq);
    }
    // For m ≥ 1 the stored values are P/sinθ, while the derivative recursion needs P itself:
    // −s P_{n−1}^m = −s² Q_{n−1}^m.
    const double sp = m == 0 ? s : s * s;
    for (int n = m + 1; n <= N; ++n) {
      const int k = tri(n, m);
      const double p1 = P[tri(n - 1, m)], d1 = dP[tri(n - 1, m)];
      const double p2 = n - 2 >= m ? P[tri(n - 2, m)] : 0.0, d2 = n - 2 >= m ? dP[tri(n - 2, m)] : 0.0;
      P[k] = a_[k] * c * p1 - b_[k] * p2;
      dP[k] = a_[k] * (c * d1 - sp * p1) - b_[k] * d2;
    }
  }
  const double ratio = kReferenceRadiusKm / r_km;
  for (int n = 1; n <= N; ++n) {
    const double radial = source == Source::internal ? std::pow(ratio, n + 2) : std::pow(1.0 / ratio, n - 1);
    const double fr = source == Source::internal ? (n + 1) * radial : -n * radial;
    for (int m = 0; m <= n; ++m) {
      const int k = tri(n, m);
      const double cm = std::cos(m * phi), sm = std::sin(m * phi);
      const double p = m == 0 ? P[k] : s * P[k];  // P_n^m
      const double q = m == 0 ? 0.0 : P[k];       // P_n^m / sin θ
      const int ig = coefficient_index(n, m);
      br[ig] = fr * cm * p;
      bt[ig] = -radial * cm * dP[k];
      bp[ig] = radial * m * sm * q;
      if (m > 0) {
        const int ih = coefficient_index(n, -m);
        br[ih] = fr * sm * p;
        bt[ih] = -radial * sm * dP[k];
        bp[ih] = -radial * m * cm * q;
      }
    }
  }
}

}  // namespace fgmcal::geomag
