// The simulated environment: orbit, attitude, the field sources beyond the
// internal model, and geomagnetic activity consistent with them (see environment.hpp).
#include "fgmcal/sim/environment.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "fgmcal/geomag/model.hpp"

namespace fgmcal::sim {

using frames::kDegToRad;
using frames::kPi;

CircularOrbit::CircularOrbit(double inclination_deg, double altitude_km, double raan_deg, double arg_lat_deg, bool j2)
    : a_(kEarthRadiusM + altitude_km * 1000.0),
      inc_(inclination_deg * kDegToRad),
      raan0_(raan_deg * kDegToRad),
      u0_(arg_lat_deg * kDegToRad) {
  const double n = std::sqrt(kGm / (a_ * a_ * a_));
  const double k = j2 ? kJ2 * (kEarthRadiusM / a_) * (kEarthRadiusM / a_) : 0.0;
  const double si = std::sin(inc_);
  node_rate_ = -1.5 * n * k * std::cos(inc_);
  u_rate_ = n * (1.0 + 0.75 * k * (6.0 - 8.0 * si * si));
}

void CircularOrbit::state(double dt, Vec3& r, Vec3& v) const {
  const double u = argument_of_latitude(dt), O = raan(dt);
  const double cu = std::cos(u), su = std::sin(u), cO = std::cos(O), sO = std::sin(O);
  const double ci = std::cos(inc_), si = std::sin(inc_);
  r = a_ * Vec3(cu * cO - su * ci * sO, cu * sO + su * ci * cO, su * si);
  const Vec3 du(-su * cO - cu * ci * sO, -su * sO + cu * ci * cO, cu * si);
  const Vec3 dO(-cu * sO - su * ci * cO, cu * cO - su * ci * sO, 0.0);
  v = a_ * (u_rate_ * du + node_rate_ * dO);
}

Mat3 dcm_body_from_crf(const Vec3& r, const Vec3& v) {
  const Vec3 z = -r.normalized();
  const Vec3 y = -(r.cross(v)).normalized();
  const Vec3 x = y.cross(z);
  Mat3 m;
  m.row(0) = x;
  m.row(1) = y;
  m.row(2) = z;
  return m;
}

Vec3 external_field_itrf(const FieldParams& f, double dst, const Vec3& r_m) {
  // V = a (r/a) [q10 cosθ + (q11 cosφ + s11 sinφ) sinθ] = q10 z + q11 x + s11 y:
  // a uniform field B = −(q11, s11, q10). The Dst-driven external part is the
  // same with Dst·q̃; its induced part V = a Dst Q1 (a/r)² (m̂·r̂) is a dipole,
  // B = a³ Dst Q1 [3 (m·r̂) r̂ − m] / r³ with m = (q̃11, s̃11, q̃10).
  const Vec3 q(f.external_q1_nT[1], f.external_q1_nT[2], f.external_q1_nT[0]);
  const Vec3 m(f.external_dst_coeffs[1], f.external_dst_coeffs[2], f.external_dst_coeffs[0]);
  Vec3 b = -q - dst * m;
  if (std::isfinite(dst) && dst != 0.0) {
    const double a = geomag::kReferenceRadiusKm * 1e3;
    const double rn = r_m.norm();
    const Vec3 rh = r_m / rn;
    const double k = std::pow(a / rn, 3) * dst * f.q1_induction;
    b += k * (3.0 * m.dot(rh) * rh - m);
  }
  return b;
}


Vec3 ionospheric_field_nec(const FieldParams& f, double lt, double mlat) {
  // Sq: a dayside system centred on local noon (Gaussian of 3.5 h), whose
  // signature above the currents reverses across the magnetic equator in C.
  const double d_sq = std::exp(-std::pow((lt - 12.0) / 3.5, 2));
  const double A = f.sq_amplitude_nT * d_sq;
  Vec3 b(-A * std::cos(2.0 * mlat), 0.3 * A * std::sin(kPi * (lt - 12.0) / 6.0), 0.8 * A * std::sin(2.0 * mlat));
  // EEJ: an eastward jet along the magnetic equator before noon; above it B_N < 0.
  const double d_eej = std::exp(-std::pow((lt - 11.5) / 2.5, 2));
  const double x = mlat / (4.0 * kDegToRad);
  const double E = f.eej_amplitude_nT * d_eej * std::exp(-x * x);
  b += Vec3(-E, 0.0, 0.6 * E * x);
  return b;
}


std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  // splitmix64 of the combined words: well-mixed, reproducible, order-free.
  auto mix = [](std::uint64_t z) {
    z += 0x9E3779B97F4A7C15ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  };
  return mix(mix(mix(seed) ^ a) ^ (b * 0x632BE59BD9B4E019ULL));
}

auxdata::GeomagneticIndices synthesize_indices(const IndexParams& p, double first_day, int days, std::uint64_t seed) {
  std::mt19937_64 rng(stream_seed(seed, 0x1D1CE5));
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int hours = days * 24;
  // Storm onsets: roughly every storm_interval_days (±30 %), the first after two quiet days.
  std::vector<std::pair<double, double>> storms;  // (onset hour, minimum Dst)
  for (double h = 48.0 + u(rng) * 24.0 * p.storm_interval_days; h < hours;
       h += 24.0 * p.storm_interval_days * (0.7 + 0.6 * u(rng))) {
    storms.emplace_back(h, p.storm_min_dst_nT * (0.5 + 0.5 * u(rng)));
  }
  std::vector<double> dst(hours);
  double ar = 0.0;
  for (int h = 0; h < hours; ++h) {
    ar = 0.85 * ar + 1.5 * g(rng);  // hourly AR(1), ~3 nT quiet-time scatter
    double v = p.quiet_dst_nT + ar;
    for (const auto& [onset, depth] : storms) {
      const double t = h + 0.5 - onset;
      if (t < 0.0) continue;
      // Main phase: 6 h linear; recovery: exponential with a 12 h time constant.
      v += t < 6.0 ? depth * t / 6.0 : depth * std::exp(-(t - 6.0) / 12.0);
    }
    dst[h] = std::round(v);  // WDC files hold whole nT
  }
  auxdata::GeomagneticIndices idx;
  for (int h = 0; h < hours; ++h) idx.set_dst(first_day + h / 24.0, dst[h]);
  // Kp follows the disturbance: level below quiet and its rate of change.
  for (int k = 0; k < days * 8; ++k) {
    double dist = 0.0, rate = 0.0;
    for (int j = 0; j < 3; ++j) {
      const int h = 3 * k + j;
      dist = std::max(dist, p.quiet_dst_nT - dst[h]);
      if (h > 0) rate = std::max(rate, std::abs(dst[h] - dst[h - 1]));
    }
    double kp = 0.7 + 0.5 * std::abs(g(rng)) + std::max(0.0, dist - 6.0) / 18.0 + rate / 4.0;
    kp = std::clamp(std::round(kp * 3.0) / 3.0, 0.0, 9.0);
    idx.set_kp(first_day + k / 8.0, std::round(kp * 1000.0) / 1000.0);
  }
  double by = 0.0;
  for (int h = 0; h < hours; ++h) {
    by = 0.8 * by + 0.6 * p.by_sigma_nT * g(rng);  // stationary σ = by_sigma_nT
    idx.set_imf_by(first_day + h / 24.0, std::round(by * 10.0) / 10.0);
  }
  return idx;
}

}  // namespace fgmcal::sim
