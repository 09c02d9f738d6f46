// The mission scenario of the simulator: every physical and instrumental
// parameter, with the defaults of the source paper (MSS-1A, Table 1).
// A scenario JSON file overrides any subset; unknown keys are errors that
// name the key (e.g. "fgm.offset_nT").
#pragma once

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace fgmcal::sim {

using Vec3d = std::array<double, 3>;

struct OrbitParams {
  double inclination_deg = 41.0;
  double altitude_km = 450.0;         ///< above the WGS84 equatorial radius
  double raan_deg = 0.0;              ///< right ascension of the ascending node at the start
  double argument_of_latitude_deg = 0.0;  ///< at the start
  bool j2 = true;                     ///< J2 secular drift of the node and of the argument of latitude
};

struct AttitudeParams {
  Vec3d asc_mounting_euler_deg{12.0, 25.0, -40.0};  ///< body → ASC, 3-2-3 [deg]
  double asc_noise_arcsec = 3.0;                     ///< star-tracker noise per axis (1σ)
};

struct FgmParams {
  Vec3d offset_nT{-39.53, -1.54, -4.08};              ///< b at the start (Table 1)
  Vec3d sensitivity{0.9997, 0.9992, 0.9993};          ///< S at the start (Table 1)
  Vec3d nonorthogonality_deg{-0.0118, -0.0005, 0.0248};  ///< u1, u2, u3 (Table 1)
  Vec3d euler_deg{89.93, 55.33, 0.41};                ///< ASC → FGM, 3-2-3
  Vec3d sensitivity_drift_per_day{-4.0e-7, -2.5e-7, -3.0e-7};  ///< slow drift of S
  Vec3d sensitivity_per_degC_daily_mean{2.0e-6, 1.5e-6, 1.8e-6}; ///< S vs daily-mean sensor temperature
  Vec3d offset_drift_nT_per_day{0.002, -0.001, 0.0015};
  /// false: S and b are constant through each day (drift applied day by day, the
  /// truth a daily fit recovers); true: the drifts act at each sample's time,
  /// so the instrument changes smoothly across midnight (the daily-mean
  /// temperature coupling still steps at midnight: set it to zero for a smooth truth).
  bool smooth_drift = false;
  Vec3d spacecraft_field_nT{1.5, -0.8, 2.1};          ///< static field at the sensor, FGM frame
  /// FGM-frame field per unit of HK quantity: rows FGM axes, columns solar-array
  /// current [A], battery current [A], magnetorquer dipole x, y, z [A·m²].
  std::array<std::array<double, 5>, 3> hk_coupling_nT{};
  double time_shift_s = 0.0;  ///< > 0: the FGM samples the field later than its time tag
  double noise_nT = 0.1;      ///< per axis (1σ)
};

struct PreflightTruth {
  /// True temperature dependence of the sensor (what the pre-flight file describes).
  double reference_temperature_sensor_degC = 20.0;
  double reference_temperature_electronics_degC = 20.0;
  Vec3d sensitivity{1.00021, 0.99987, 1.00012};
  Vec3d offset_nT{3.2, -1.7, 0.9};
  Vec3d ks_sensor_per_degC{3.0e-5, 2.6e-5, 2.8e-5};
  Vec3d ks_electronics_per_degC{4.0e-6, 5.0e-6, 3.0e-6};
  Vec3d ko_sensor_nT_per_degC{0.05, -0.04, 0.03};
  Vec3d ko_electronics_nT_per_degC{0.01, 0.02, -0.01};
  /// What the delivered file gets wrong (added to the true values when writing it).
  Vec3d file_error_ks_sensor_per_degC{0.0, 0.0, 0.0};
  Vec3d file_error_ko_sensor_nT_per_degC{0.0, 0.0, 0.0};
};

struct TemperatureParams {
  double sensor_mean_degC = 20.0;
  double sensor_orbital_amplitude_degC = 3.0;
  double sensor_seasonal_amplitude_degC = 4.0;  ///< follows the local time of the node
  double electronics_mean_degC = 24.0;
  double electronics_orbital_amplitude_degC = 1.5;
  double electronics_seasonal_amplitude_degC = 2.0;
};

struct OtherInstruments {
  double cdsm_noise_nT = 0.05;
  double vfm_noise_nT = 0.1;
  Vec3d vfm_euler_deg{0.35, 1.2, -0.8};  ///< ASC → VFM, 3-2-3
  double gps_noise_m = 0.5;
};

struct FieldParams {
  std::string core_model = "CHAOS-7.18_core.shc";
  std::string static_model = "CHAOS-7_static.shc";
  int static_nmax = 60;  ///< highest degree of the whole internal field (core and static)
  /// "YYYY-MM-DD": the core field frozen at that epoch (no secular variation); "": time-varying.
  std::string core_epoch;
  /// Degree-1 external field (q10, q11, s11) [nT], static part.
  Vec3d external_q1_nT{18.0, 1.2, -0.9};
  /// Dst-driven part: Dst·[(r/a) + Q1 (a/r)²]·(q̃10 P10 + (q̃11 cos φ + s̃11 sin φ) P11) (eq. 9 of the paper).
  Vec3d external_dst_coeffs{-0.85, 0.04, -0.03};
  double q1_induction = 0.27;
  double sq_amplitude_nT = 8.0;   ///< dayside ionospheric (Sq-like) field at 450 km
  double eej_amplitude_nT = 10.0; ///< equatorial electrojet signature at 450 km
};

struct IndexParams {
  double quiet_dst_nT = -5.0;
  double storm_interval_days = 11.0;
  double storm_min_dst_nT = -90.0;
  double by_sigma_nT = 3.0;
};

struct HkParams {
  double solar_array_current_A = 8.0;
  double battery_charge_A = 2.0;
  double battery_discharge_A = -4.5;
  double mtq_dipole_sigma_Am2 = 2.5;
};

struct FaultParams {
  double corrupt_per_day = 4;
  double duplicate_per_day = 4;
  double reorder_per_day = 4;
  double gaps_per_day = 2;
  double nan_per_day = 3;
  double gap_min_s = 5.0, gap_max_s = 60.0;
};

struct SwarmParams {
  bool enabled = true;
  std::string spacecraft = "A";
  double inclination_deg = 87.4;
  double altitude_km = 460.0;
  double raan_deg = 100.0;
  double interval_s = 10.0;
  double noise_nT = 0.3;
};

struct Scenario {
  OrbitParams orbit;
  AttitudeParams attitude;
  FgmParams fgm;
  PreflightTruth preflight;
  TemperatureParams temperature;
  OtherInstruments instruments;
  FieldParams field;
  IndexParams indices;
  HkParams hk;
  FaultParams faults;
  SwarmParams swarm;

  /// Defaults overridden by a JSON document; unknown keys throw ScenarioError naming them.
  static Scenario from_json(const nlohmann::json& j);
  static Scenario read(const std::string& path);
  [[nodiscard]] nlohmann::json to_json() const;
};

class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace fgmcal::sim
