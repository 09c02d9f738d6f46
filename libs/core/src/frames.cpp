// CRF → ITRF through ERFA, spherical and geodetic coordinates, NEC, the Sun
// direction and dipole coordinates (see frames.hpp).
#include "fgmcal/core/frames.hpp"

#include <erfa.h>
#include <erfam.h>

#include <algorithm>
#include <cmath>
#include <Eigen/Geometry>
#include <stdexcept>

namespace fgmcal::frames {

Spherical spherical_from_cartesian(const Vec3& x) {
  const double rho = std::hypot(x.x(), x.y());
  return {x.norm(), std::atan2(rho, x.z()), std::atan2(x.y(), x.x())};
}

Vec3 cartesian_from_spherical(const Spherical& s) {
  const double st = std::sin(s.theta);
  return {s.r * st * std::cos(s.phi), s.r * st * std::sin(s.phi), s.r * std::cos(s.theta)};
}

Mat3 dcm_nec_from_itrf(const Spherical& s) {
  const double st = std::sin(s.theta), ct = std::cos(s.theta);
  const double sp = std::sin(s.phi), cp = std::cos(s.phi);
  Mat3 m;
  // θ̂ = (cosθ cosφ, cosθ sinφ, −sinθ); φ̂ = (−sinφ, cosφ, 0); r̂ = (sinθ cosφ, sinθ sinφ, cosθ).
  m.row(0) << -ct * cp, -ct * sp, st;   // N = −θ̂
  m.row(1) << -sp, cp, 0.0;             // E = φ̂
  m.row(2) << -st * cp, -st * sp, -ct;  // C = −r̂
  return m;
}

Mat3 dcm_itrf_from_crf(const time::TaiTime& t, const time::EopValue& eop) {
  return dcm_itrf_from_crf(t.tt_jd(), t.ut1_jd(eop.dut1_s), eop.xp_rad, eop.yp_rad);
}

Mat3 dcm_itrf_from_crf(const time::JulianDate& tt, const time::JulianDate& ut1, double xp_rad, double yp_rad) {
  double rc2t[3][3];
  eraC2t06a(tt.jd1, tt.jd2, ut1.jd1, ut1.jd2, xp_rad, yp_rad, rc2t);
  Mat3 m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = rc2t[i][j];
  return m;
}

Mat3 CrfToItrf::operator()(const time::TaiTime& t, const time::EopValue& eop) {
  const double secs = t.seconds_since_1958();
  const auto slot = static_cast<std::int64_t>(std::floor(secs / step_s_));
  auto c2i_at = [](double tai_seconds) {
    const auto whole = static_cast<std::int64_t>(std::floor(tai_seconds));
    const time::JulianDate tt = time::TaiTime::from_seconds(whole, tai_seconds - static_cast<double>(whole)).tt_jd();
    double m[3][3];
    eraC2i06a(tt.jd1, tt.jd2, m);
    Mat3 r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r(i, j) = m[i][j];
    return r;
  };
  if (slot != slot_) {
    if (slot == slot_ + 1) {
      c2i_a_ = c2i_b_;
    } else {
      c2i_a_ = c2i_at(static_cast<double>(slot) * step_s_);
    }
    c2i_b_ = c2i_at(static_cast<double>(slot + 1) * step_s_);
    slot_ = slot;
    // TAI − UTC over the slot: constant unless a leap second falls inside it.
    const double a = time::TaiTime::from_seconds(static_cast<std::int64_t>(std::floor(slot * step_s_))).tai_minus_utc();
    const double b = time::TaiTime::from_seconds(static_cast<std::int64_t>(std::ceil((slot + 1) * step_s_))).tai_minus_utc();
    slot_tai_minus_utc_ = a == b ? a : NAN;
  }
  const double w = (secs - static_cast<double>(slot) * step_s_) / step_s_;
  const Mat3 c2i = c2i_a_ + w * (c2i_b_ - c2i_a_);
  // TT and UT1 as two-part Julian dates from TAI seconds (ERFA's eraTaitt and eraUtcut1 do the
  // same sums); the exact conversions where a leap second falls in the slot.
  // Whole days in integers, the rest of the day in a double: no precision lost.
  auto jd = [&t](double offset_s) {
    const std::int64_t w = t.whole_seconds();
    const std::int64_t days = (w >= 0 ? w : w - 86399) / 86400;
    return time::JulianDate{2436204.5 + static_cast<double>(days),
                            (static_cast<double>(w - days * 86400) + t.fraction() + offset_s) / 86400.0};
  };
  const bool plain = std::isfinite(slot_tai_minus_utc_);
  const time::JulianDate tt = plain ? jd(32.184) : t.tt_jd();
  const time::JulianDate ut1 = plain ? jd(eop.dut1_s - slot_tai_minus_utc_) : t.ut1_jd(eop.dut1_s);
  const double era = eraEra00(ut1.jd1, ut1.jd2);
  double rpom[3][3], c2i_arr[3][3], rc2t[3][3];
  eraPom00(eop.xp_rad, eop.yp_rad, eraSp00(tt.jd1, tt.jd2), rpom);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) c2i_arr[i][j] = c2i(i, j);
  eraC2tcio(c2i_arr, era, rpom, rc2t);
  Mat3 m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = rc2t[i][j];
  return m;
}

Vec3 sun_direction_crf(const time::TaiTime& t) {
  const time::JulianDate tdb = t.tt_jd();  // TDB − TT < 2 ms: irrelevant for a direction
  double pvh[2][3], pvb[2][3];
  eraEpv00(tdb.jd1, tdb.jd2, pvh, pvb);
  return -Vec3(pvh[0][0], pvh[0][1], pvh[0][2]).normalized();
}

Vec3 SunDirection::operator()(const time::TaiTime& t) {
  const double secs = t.seconds_since_1958();
  const auto slot = static_cast<std::int64_t>(std::floor(secs / step_s_));
  auto at = [](double s) {
    const auto whole = static_cast<std::int64_t>(std::floor(s));
    return sun_direction_crf(time::TaiTime::from_seconds(whole, s - static_cast<double>(whole)));
  };
  if (slot != slot_) {
    a_ = slot == slot_ + 1 ? b_ : at(static_cast<double>(slot) * step_s_);
    b_ = at(static_cast<double>(slot + 1) * step_s_);
    slot_ = slot;
  }
  const double w = (secs - static_cast<double>(slot) * step_s_) / step_s_;
  return (a_ + w * (b_ - a_)).normalized();
}

double local_time_h(const Vec3& r, const Vec3& sun) {
  const double lon = std::atan2(r.y(), r.x()), lon_sun = std::atan2(sun.y(), sun.x());
  double lt = std::fmod(12.0 + (lon - lon_sun) * 12.0 / kPi, 24.0);
  return lt < 0.0 ? lt + 24.0 : lt;
}

Vec3 dipole_axis(double g10, double g11, double h11) { return -Vec3(g11, h11, g10).normalized(); }

namespace {
// Longitude in the dipole frame: z along the dipole axis, x in the plane of
// the axis and the geographic pole (the usual centred-dipole convention).
double magnetic_longitude(const Vec3& v, const Vec3& m) {
  const Vec3 y = Vec3::UnitZ().cross(m).normalized();
  const Vec3 x = y.cross(m);
  return std::atan2(v.dot(y), v.dot(x));
}
}  // namespace

double magnetic_local_time_h(const Vec3& r, const Vec3& sun, const Vec3& m) {
  double mlt = std::fmod(12.0 + (magnetic_longitude(r, m) - magnetic_longitude(sun, m)) * 12.0 / kPi, 24.0);
  return mlt < 0.0 ? mlt + 24.0 : mlt;
}

double dipole_latitude(const Vec3& r, const Vec3& m) { return std::asin(std::clamp(r.normalized().dot(m), -1.0, 1.0)); }

Vec3 cartesian_from_geodetic(const Geodetic& g) {
  double xyz[3];
  if (eraGd2gc(ERFA_WGS84, g.lon, g.lat, g.height, xyz) != 0) {
    throw std::invalid_argument("geodetic position out of range");
  }
  return {xyz[0], xyz[1], xyz[2]};
}

Geodetic geodetic_from_cartesian(const Vec3& x_m) {
  double xyz[3] = {x_m.x(), x_m.y(), x_m.z()};
  Geodetic g;
  if (eraGc2gd(ERFA_WGS84, xyz, &g.lon, &g.lat, &g.height) != 0) {
    throw std::invalid_argument("Cartesian position cannot be converted to geodetic");
  }
  return g;
}

double geodetic_minus_geocentric_latitude(const Geodetic& g) {
  const Vec3 x = cartesian_from_geodetic(g);
  const double lat_c = std::atan2(x.z(), std::hypot(x.x(), x.y()));
  return g.lat - lat_c;
}

Vec3 geodetic_ned_from_geocentric_nec(const Vec3& b_nec, double psi) {
  // The geodetic vertical is the geocentric one tilted by ψ towards north:
  // up_gd = cosψ r̂ + sinψ N̂, hence north_gd = cosψ N̂ + sinψ Ĉ and
  // down_gd = cosψ Ĉ − sinψ N̂ (WMM technical report, eq. 17).
  const double c = std::cos(psi), s = std::sin(psi);
  return {c * b_nec.x() + s * b_nec.z(), b_nec.y(), -s * b_nec.x() + c * b_nec.z()};
}

Vec3 geocentric_nec_from_geodetic_ned(const Vec3& b_ned, double psi) {
  const double c = std::cos(psi), s = std::sin(psi);
  return {c * b_ned.x() - s * b_ned.z(), b_ned.y(), s * b_ned.x() + c * b_ned.z()};
}

}  // namespace fgmcal::frames
