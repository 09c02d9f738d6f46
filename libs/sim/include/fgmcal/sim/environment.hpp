// The simulated environment: orbit, attitude, the field sources beyond the
// internal model (magnetospheric, Dst-driven with induction, ionospheric),
// and geomagnetic activity (Dst, Kp, IMF By) consistent with them.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <vector>

#include "fgmcal/auxdata/indices.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/sim/scenario.hpp"

namespace fgmcal::sim {

using frames::Mat3;
using frames::Vec3;

inline constexpr double kGm = 3.986004418e14;         //!< [m³/s²] WGS84
inline constexpr double kEarthRadiusM = 6378137.0;     //!< [m] WGS84 equatorial radius
inline constexpr double kJ2 = 1.08262668e-3;           //!< EGM2008 C20 (unnormalised, negated)

/// Circular orbit in the CRF with the secular J2 drifts of the node
/// (Ω̇ = −3/2 n J2 (R/a)² cos i) and of the argument of latitude
/// (u̇ = n [1 + 3/4 J2 (R/a)² (6 − 8 sin² i)]).
class CircularOrbit {
 public:
  CircularOrbit(double inclination_deg, double altitude_km, double raan_deg, double arg_lat_deg, bool j2);
  /// Position [m] and velocity [m/s] in the CRF, `dt` seconds after the epoch.
  void state(double dt, Vec3& r, Vec3& v) const;
  [[nodiscard]] double raan(double dt) const { return raan0_ + node_rate_ * dt; }
  [[nodiscard]] double argument_of_latitude(double dt) const { return u0_ + u_rate_ * dt; }
  [[nodiscard]] double node_rate() const { return node_rate_; }   //!< [rad/s]
  [[nodiscard]] double period_s() const { return 2.0 * frames::kPi / u_rate_; }
  [[nodiscard]] double semi_major_axis_m() const { return a_; }
  [[nodiscard]] double inclination() const { return inc_; }

 private:
  double a_, inc_, raan0_, u0_, node_rate_, u_rate_;
};

/// Nadir-pointing body frame: z to nadir, y opposite the orbit normal, x completing (≈ along track).
Mat3 dcm_body_from_crf(const Vec3& r_crf, const Vec3& v_crf);

/// Degree-1 external field and its Dst-driven part with induction (eq. 9 of the
/// source paper), in ITRF Cartesian components [nT] at an ITRF position [m].
Vec3 external_field_itrf(const FieldParams& f, double dst_nT, const Vec3& r_itrf_m);


/// Dayside ionospheric fields (Sq-like and an equatorial electrojet) in NEC [nT],
/// as functions of local solar time [h] and dipole latitude [rad].
Vec3 ionospheric_field_nec(const FieldParams& f, double local_time_h, double dipole_latitude);

using frames::local_time_h;

/// Synthetic geomagnetic activity: hourly Dst (integer nT, as WDC files hold
/// it) with quiet times and storms, three-hourly Kp in thirds following the
/// activity, hourly IMF By (0.1 nT). Deterministic for a seed.
auxdata::GeomagneticIndices synthesize_indices(const IndexParams& p, double first_day_mjd2000, int days,
                                               std::uint64_t seed);

/// Derives a reproducible 64-bit seed for one stream (day, instrument) from the run's seed.
std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0);

}  // namespace fgmcal::sim
