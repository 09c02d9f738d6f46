// The synthesis kernel: fused Legendre recursion and summation over a block of points.
#include "fgmcal/geomag/synthesis.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "fgmcal/geomag/model.hpp"

namespace fgmcal::geomag {
namespace {

inline int tri(int n, int m) { return n * (n + 1) / 2 + m; }

struct Constants {
  int N;  // degree the tables were built for
  const double* a;     // (2n−1)/sqrt(n²−m²)
  const double* b;     // sqrt((n−1)²−m²)/sqrt(n²−m²)
  const double* d;     // sqrt(n²−m²)
  const double* seed;  // sqrt((2m−1)/(2m)) for m ≥ 2
  const double* s0;    // sqrt(n(n+1)/2): ∂P_n^0/∂θ = −s0·P_n^1
};

// Recursion (Schmidt semi-normalised, fixed m, increasing n):
//   P_n^m = [(2n−1) cosθ P_{n−1}^m − sqrt((n−1)²−m²) P_{n−2}^m] / sqrt(n²−m²),
//   P_1^1 = sinθ, P_m^m = sqrt((2m−1)/(2m)) sinθ P_{m−1}^{m−1};
// derivative: sinθ ∂P_n^m/∂θ = n cosθ P_n^m − sqrt(n²−m²) P_{n−1}^m.
// For m ≥ 1 the recursion carries Q = P / sinθ (seed Q_1^1 = 1), so that
// ∂P/∂θ = n cosθ Q_n − sqrt(n²−m²) Q_{n−1} and B_φ ∝ m Q: no division by sinθ.
template <int K>
[[gnu::always_inline]] inline void kernel_impl(const Constants& c, const Expansion& in, const Expansion& ex,
                                               const double* r_km, const double* theta, const double* phi,
                                               const double* dt, double* rho_i, double* rho_e, FieldRtp* out) {
  const int N = std::max(in.nmax, ex.nmax);  // ≤ c.N, checked by the callers
  double x[K], s[K], cphi[K], sphi[K], cm[K] = {}, sm[K] = {}, qmm[K] = {};
  double br[K], bt[K], bp[K];
  for (int p = 0; p < K; ++p) {
    x[p] = std::cos(theta[p]);
    s[p] = std::sin(theta[p]);
    cphi[p] = std::cos(phi[p]);
    sphi[p] = std::sin(phi[p]);
    br[p] = bt[p] = bp[p] = 0.0;
    const double ar = kReferenceRadiusKm / r_km[p];
    double ri = ar * ar * ar;  // (a/r)^{n+2} at n = 1
    double re = 1.0;           // (r/a)^{n−1} at n = 1
    for (int n = 1; n <= N; ++n) {
      rho_i[n * K + p] = ri;
      rho_e[n * K + p] = re;
      ri *= ar;
      re /= ar;
    }
  }
  const bool has_in = in.nmax > 0, has_ex = ex.nmax > 0;
  auto load = [&](const Expansion& e, int k, double* v) {
    if (e.dgh) {
      for (int p = 0; p < K; ++p) v[p] = e.gh[k] + e.dgh[k] * (dt ? dt[p] : 0.0);
    } else {
      for (int p = 0; p < K; ++p) v[p] = e.gh[k];
    }
  };
  double g[K], h[K];

  // m = 0: only B_r here; ∂P_n^0/∂θ needs P_n^1 and is added in the m = 1 pass.
  {
    double prev2[K], prev[K], cur[K];
    for (int p = 0; p < K; ++p) {
      prev2[p] = 0.0;
      prev[p] = 1.0;
    }
    for (int n = 1; n <= N; ++n) {
      const double an = c.a[tri(n, 0)], bn = c.b[tri(n, 0)];
      for (int p = 0; p < K; ++p) cur[p] = an * x[p] * prev[p] - bn * prev2[p];
      if (has_in && n >= in.nmin && n <= in.nmax) {
        load(in, coefficient_index(n, 0), g);
        for (int p = 0; p < K; ++p) br[p] += (n + 1) * rho_i[n * K + p] * g[p] * cur[p];
      }
      if (has_ex && n >= ex.nmin && n <= ex.nmax) {
        load(ex, coefficient_index(n, 0), g);
        for (int p = 0; p < K; ++p) br[p] -= n * rho_e[n * K + p] * g[p] * cur[p];
      }
      for (int p = 0; p < K; ++p) {
        prev2[p] = prev[p];
        prev[p] = cur[p];
      }
    }
  }

  for (int m = 1; m <= N; ++m) {
    if (m == 1) {
      for (int p = 0; p < K; ++p) {
        cm[p] = cphi[p];
        sm[p] = sphi[p];
        qmm[p] = 1.0;
      }
    } else {
      const double sd = c.seed[m];
      for (int p = 0; p < K; ++p) {
        const double cn = cm[p] * cphi[p] - sm[p] * sphi[p];
        sm[p] = sm[p] * cphi[p] + cm[p] * sphi[p];
        cm[p] = cn;
        qmm[p] *= s[p] * sd;
      }
    }
    const bool in_m = has_in && m <= in.nmax;
    const bool ex_m = has_ex && m <= ex.nmax;
    if (!in_m && !ex_m) break;
    double prev[K], cur[K], dp[K];
    for (int p = 0; p < K; ++p) {
      prev[p] = 0.0;
      cur[p] = qmm[p];
    }
    for (int n = m; n <= N; ++n) {
      const int t = tri(n, m);
      if (n > m) {
        const double an = c.a[t], bn = c.b[t];
        for (int p = 0; p < K; ++p) {
          const double next = an * x[p] * cur[p] - bn * prev[p];
          prev[p] = cur[p];
          cur[p] = next;
        }
      }
      const double dn = c.d[t];
      for (int p = 0; p < K; ++p) dp[p] = n * x[p] * cur[p] - dn * prev[p];
      if (in_m && n >= in.nmin && n <= in.nmax) {
        load(in, coefficient_index(n, m), g);
        load(in, coefficient_index(n, -m), h);
        for (int p = 0; p < K; ++p) {
          const double rho = rho_i[n * K + p];
          const double ac = g[p] * cm[p] + h[p] * sm[p];
          const double cc = g[p] * sm[p] - h[p] * cm[p];
          br[p] += (n + 1) * rho * ac * s[p] * cur[p];
          bt[p] -= rho * ac * dp[p];
          bp[p] += rho * m * cc * cur[p];
        }
        if (m == 1) {
          load(in, coefficient_index(n, 0), g);
          const double s0 = c.s0[n];
          for (int p = 0; p < K; ++p) bt[p] += rho_i[n * K + p] * g[p] * s0 * s[p] * cur[p];
        }
      }
      if (ex_m && n >= ex.nmin && n <= ex.nmax) {
        load(ex, coefficient_index(n, m), g);
        load(ex, coefficient_index(n, -m), h);
        for (int p = 0; p < K; ++p) {
          const double rho = rho_e[n * K + p];
          const double ac = g[p] * cm[p] + h[p] * sm[p];
          const double cc = g[p] * sm[p] - h[p] * cm[p];
          br[p] -= n * rho * ac * s[p] * cur[p];
          bt[p] -= rho * ac * dp[p];
          bp[p] += rho * m * cc * cur[p];
        }
        if (m == 1) {
          load(ex, coefficient_index(n, 0), g);
          const double s0 = c.s0[n];
          for (int p = 0; p < K; ++p) bt[p] += rho_e[n * K + p] * g[p] * s0 * s[p] * cur[p];
        }
      }
    }
  }
  for (int p = 0; p < K; ++p) out[p] = {br[p], bt[p], bp[p]};
}

using KernelFn = void (*)(const Constants&, const Expansion&, const Expansion&, const double*, const double*,
                          const double*, const double*, double*, double*, FieldRtp*);

[[gnu::flatten]] void block_generic(const Constants& c, const Expansion& in, const Expansion& ex, const double* r,
                                    const double* t, const double* p, const double* dt, double* ri, double* re,
                                    FieldRtp* out) {
  kernel_impl<kBlock>(c, in, ex, r, t, p, dt, ri, re, out);
}

[[gnu::flatten, gnu::target("avx2,fma")]] void block_avx2(const Constants& c, const Expansion& in,
                                                          const Expansion& ex, const double* r, const double* t,
                                                          const double* p, const double* dt, double* ri,
                                                          double* re, FieldRtp* out) {
  kernel_impl<kBlock>(c, in, ex, r, t, p, dt, ri, re, out);
}

[[gnu::flatten, gnu::target("avx512f,avx512dq,avx512vl,avx2,fma")]] void block_avx512(
    const Constants& c, const Expansion& in, const Expansion& ex, const double* r, const double* t, const double* p,
    const double* dt, double* ri, double* re, FieldRtp* out) {
  kernel_impl<kBlock>(c, in, ex, r, t, p, dt, ri, re, out);
}

[[gnu::flatten]] void single(const Constants& c, const Expansion& in, const Expansion& ex, const double* r,
                             const double* t, const double* p, const double* dt, double* ri, double* re,
                             FieldRtp* out) {
  kernel_impl<1>(c, in, ex, r, t, p, dt, ri, re, out);
}

KernelFn pick_block_kernel() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq")) return block_avx512;
  return (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) ? block_avx2 : block_generic;
}

}  // namespace

Synthesizer::Synthesizer(int nmax) : nmax_(nmax) {
  if (nmax < 1 || nmax > 2000) throw std::invalid_argument("Synthesizer: degree out of range");
  const int size = tri(nmax, nmax) + 1;
  a_.assign(size, 0.0);
  b_.assign(size, 0.0);
  d_.assign(size, 0.0);
  for (int n = 1; n <= nmax; ++n) {
    for (int m = 0; m <= n; ++m) {
      const double nm = std::sqrt(static_cast<double>(n * n - m * m));
      const int t = tri(n, m);
      d_[t] = nm;
      if (n > m) {
        a_[t] = (2.0 * n - 1.0) / nm;
        const int n1 = n - 1;
        b_[t] = n1 >= m ? std::sqrt(static_cast<double>(n1 * n1 - m * m)) / nm : 0.0;
      }
    }
  }
  seed_.assign(nmax + 1, 0.0);
  for (int m = 2; m <= nmax; ++m) seed_[m] = std::sqrt((2.0 * m - 1.0) / (2.0 * m));
  s0_.assign(nmax + 1, 0.0);
  for (int n = 1; n <= nmax; ++n) s0_[n] = std::sqrt(n * (n + 1.0) / 2.0);
}

void Synthesizer::block(const Expansion& internal, const Expansion& external, int count, const double* r_km,
                        const double* theta, const double* phi, const double* dt, FieldRtp* out,
                        SynthesisWorkspace& ws) const {
  if (std::max(internal.nmax, external.nmax) > nmax_) throw std::invalid_argument("Synthesizer: degree too high");
  if (count < 1 || count > kBlock) throw std::invalid_argument("Synthesizer::block: count must be 1..kBlock");
  static const KernelFn kernel = pick_block_kernel();
  const Constants c{nmax_, a_.data(), b_.data(), d_.data(), seed_.data(), s0_.data()};
  const std::size_t half = static_cast<std::size_t>(nmax_ + 1) * kBlock;
  if (ws.data.size() < 2 * half) ws.data.assign(2 * half, 0.0);
  double* ri = ws.data.data();
  double* re = ws.data.data() + half;
  if (count == kBlock) {
    kernel(c, internal, external, r_km, theta, phi, dt, ri, re, out);
    return;
  }
  // A partial block: pad with the last point and keep the first `count` results.
  double r[kBlock], t[kBlock], p[kBlock], d[kBlock];
  for (int i = 0; i < kBlock; ++i) {
    const int j = i < count ? i : count - 1;
    r[i] = r_km[j];
    t[i] = theta[j];
    p[i] = phi[j];
    d[i] = dt ? dt[j] : 0.0;
  }
  FieldRtp tmp[kBlock];
  kernel(c, internal, external, r, t, p, d, ri, re, tmp);
  for (int i = 0; i < count; ++i) out[i] = tmp[i];
}

FieldRtp Synthesizer::point(const Expansion& internal, const Expansion& external, double r_km, double theta,
                            double phi, SynthesisWorkspace& ws) const {
  if (std::max(internal.nmax, external.nmax) > nmax_) throw std::invalid_argument("Synthesizer: degree too high");
  const Constants c{nmax_, a_.data(), b_.data(), d_.data(), seed_.data(), s0_.data()};
  FieldRtp out;
  const std::size_t half = static_cast<std::size_t>(nmax_ + 1);
  if (ws.data.size() < 2 * half) ws.data.assign(2 * half, 0.0);
  single(c, internal, external, &r_km, &theta, &phi, nullptr, ws.data.data(), ws.data.data() + half, &out);
  return out;
}

}  // namespace fgmcal::geomag
