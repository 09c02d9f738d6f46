// Reference frames of ICD §2: CRF → ITRF (IAU 2006/2000A through ERFA),
// geocentric spherical coordinates and the NEC basis, and WGS84 geodetic
// coordinates with the rotation between geodetic and geocentric NEC.
//
// Naming: dcm_AB maps components in frame B to components in frame A
// (v_A = dcm_AB · v_B); angles in radians unless the name says _deg.
#pragma once

#include <Eigen/Core>
#include <climits>
#include <cstdint>

#include "fgmcal/core/eop.hpp"
#include "fgmcal/core/time.hpp"

namespace fgmcal::frames {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;

/// Geocentric spherical position: radius, colatitude θ, longitude φ.
struct Spherical {
  double r = 0.0;      //!< [same unit as the Cartesian input, km or m]
  double theta = 0.0;  //!< [rad] geocentric colatitude, 0 at the north pole
  double phi = 0.0;    //!< [rad] east longitude
};

Spherical spherical_from_cartesian(const Vec3& x);
Vec3 cartesian_from_spherical(const Spherical& s);

/// dcm_NEC_ITRF at a position: rows are N = −θ̂, E = φ̂, C = −r̂ in Earth-fixed components.
Mat3 dcm_nec_from_itrf(const Spherical& s);

/// dcm_ITRF_CRF (IAU 2006/2000A, eraC2t06a) at a TAI instant, with UT1 − UTC and
/// polar motion from `eop` (zero by default, ICD §1).
Mat3 dcm_itrf_from_crf(const time::TaiTime& t, const time::EopValue& eop = {});
/// The same from explicit TT and UT1 two-part Julian dates and polar motion [rad].
Mat3 dcm_itrf_from_crf(const time::JulianDate& tt, const time::JulianDate& ut1, double xp_rad, double yp_rad);

/// dcm_ITRF_CRF for long series of close instants: the celestial-to-
/// intermediate matrix (precession-nutation, eraC2i06a) is computed on a
/// grid of `step_s` and interpolated linearly, the Earth rotation angle
/// (eraEra00) and polar motion exactly at each instant. With the default
/// 600 s grid the difference from eraC2t06a stays below 1e-11 rad.
class CrfToItrf {
 public:
  explicit CrfToItrf(double step_s = 600.0) : step_s_(step_s) {}
  Mat3 operator()(const time::TaiTime& t, const time::EopValue& eop = {});

 private:
  double step_s_;
  std::int64_t slot_ = INT64_MIN;
  Mat3 c2i_a_, c2i_b_;
  double slot_tai_minus_utc_ = 0.0;  ///< NaN when a leap second falls in the slot
};

/// Unit vector from the Earth to the Sun in the CRF (ERFA eraEpv00, geocentric, no aberration).
Vec3 sun_direction_crf(const time::TaiTime& t);

/// sun_direction_crf for long series: computed on a grid of `step_s` and
/// interpolated (the Sun moves 0.04° in 10 min; the error is below 1e-7 rad).
class SunDirection {
 public:
  explicit SunDirection(double step_s = 600.0) : step_s_(step_s) {}
  Vec3 operator()(const time::TaiTime& t);

 private:
  double step_s_;
  std::int64_t slot_ = INT64_MIN;
  Vec3 a_, b_;
};

/// Local solar time [h] at an Earth-fixed position, from the Sun direction in the same frame.
double local_time_h(const Vec3& r_itrf, const Vec3& sun_itrf);

/// Centred dipole of a field model (g10, g11, h11): the unit vector of its boreal pole.
Vec3 dipole_axis(double g10, double g11, double h11);
/// Magnetic local time [h] in the centred-dipole frame: 12 h + the magnetic
/// longitude of the position minus that of the sub-solar point.
double magnetic_local_time_h(const Vec3& r_itrf, const Vec3& sun_itrf, const Vec3& dipole);
/// Dipole (magnetic) latitude [rad].
double dipole_latitude(const Vec3& r_itrf, const Vec3& dipole);

/// WGS84 geodetic position.
struct Geodetic {
  double lat = 0.0;     //!< [rad] geodetic latitude
  double lon = 0.0;     //!< [rad] east longitude
  double height = 0.0;  //!< [m] above the ellipsoid
};

/// WGS84 geodetic → Earth-fixed Cartesian [m] (eraGd2gc) and back (eraGc2gd).
Vec3 cartesian_from_geodetic(const Geodetic& g);
Geodetic geodetic_from_cartesian(const Vec3& x_m);

/// Angle ψ = geodetic latitude − geocentric latitude at a geodetic position [rad].
double geodetic_minus_geocentric_latitude(const Geodetic& g);

/// Rotates (N, E, C) between the geocentric and the geodetic local frames
/// (E is common; N and C turn by ψ about E). `psi` from geodetic_minus_geocentric_latitude.
Vec3 geodetic_ned_from_geocentric_nec(const Vec3& b_nec, double psi);
Vec3 geocentric_nec_from_geodetic_ned(const Vec3& b_ned, double psi);

}  // namespace fgmcal::frames
