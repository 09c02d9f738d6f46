// Synthesis of B = −∇V from Gauss coefficients (the numerical kernel).
//
// V = a Σ_n (a/r)^{n+1} Σ_m (g cos mφ + h sin mφ) P_n^m(cos θ)   (internal)
//   + a Σ_n (r/a)^n     Σ_m (q cos mφ + s sin mφ) P_n^m(cos θ)   (external)
// with Schmidt semi-normalised P_n^m. The Legendre recursion runs on
// P_n^m / sin θ for m ≥ 1, so B_φ = −∂V/(r sin θ ∂φ) and ∂P/∂θ are finite and
// correct at the poles. Points are processed in blocks of kBlock with the
// per-point loops innermost, so the compiler vectorises across points; an
// AVX-512 or AVX2/FMA variant is chosen at run time where the processor has
// it. 32 points a block keep several independent recursions in flight per
// (n, m) step and spread the coefficient loads over more points: on the
// development machine 32 ran 1.6× (AVX2) and 2× (AVX-512) faster than 8,
// 64 slower again (bench-synthesis).
#pragma once

#include <span>
#include <vector>

namespace fgmcal::geomag {

/// Field in geocentric spherical components [nT].
struct FieldRtp {
  double r = 0.0, theta = 0.0, phi = 0.0;
};

/// One expansion for the kernel: coefficients (layout of model.hpp) plus an
/// optional rate per unit of `dt`, so that point p uses gh + dgh·dt[p].
struct Expansion {
  const double* gh = nullptr;
  const double* dgh = nullptr;
  int nmin = 1;
  int nmax = 0;  ///< 0: no expansion
};

inline constexpr int kBlock = 32;

/// Scratch memory for one thread's calls (radial factors per degree and point).
struct SynthesisWorkspace {
  std::vector<double> data;
};

/// Recursion tables for degrees up to nmax; immutable, shareable across threads.
class Synthesizer {
 public:
  explicit Synthesizer(int nmax);
  [[nodiscard]] int nmax() const { return nmax_; }

  /// Up to kBlock points (count ≤ kBlock): radius [km], colatitude and longitude [rad],
  /// dt (may be null: all zero). Results in out[0..count).
  void block(const Expansion& internal, const Expansion& external, int count, const double* r_km,
             const double* theta, const double* phi, const double* dt, FieldRtp* out,
             SynthesisWorkspace& ws) const;
  /// One point.
  FieldRtp point(const Expansion& internal, const Expansion& external, double r_km, double theta, double phi,
                 SynthesisWorkspace& ws) const;

 private:
  int nmax_;
  std::vector<double> a_, b_, d_, seed_, s0_;  // recursion constants per (n, m)
};

}  // namespace fgmcal::geomag
