// The pre-flight calibration file of the instrument team (ICD §6) and its
// application to raw FGM samples:
//   s_i = sensitivity + ks_sensor·(Ts − Ts0) + ks_electronics·(Te − Te0)
//   o_i = offset_nT   + ko_sensor·(Ts − Ts0) + ko_electronics·(Te − Te0)
//   F_i = (F_raw,i − o_i) / s_i
// Reading is strict: a missing or unknown key is an error naming the key.
#pragma once

#include <array>
#include <stdexcept>
#include <string>

#include <nlohmann/json_fwd.hpp>

namespace fgmcal::auxdata {

inline constexpr const char* kPreflightFormat = "fgm-preflight-calibration/1";

struct PreflightAxis {
  double sensitivity = 1.0;                 //!< [1]
  double offset_nT = 0.0;                   //!< [nT]
  double ks_sensor_per_degC = 0.0;          //!< [1/°C]
  double ks_electronics_per_degC = 0.0;     //!< [1/°C]
  double ko_sensor_nT_per_degC = 0.0;       //!< [nT/°C]
  double ko_electronics_nT_per_degC = 0.0;  //!< [nT/°C]
};

class PreflightError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Preflight {
  std::string instrument = "MSS-1A FGM";
  double reference_temperature_sensor_degC = 20.0;       //!< Ts0 [°C]
  double reference_temperature_electronics_degC = 20.0;  //!< Te0 [°C]
  std::array<PreflightAxis, 3> axes{};
  std::array<double, 3> vfm_euler_deg{};  //!< ε_VFM (α, β, γ) [deg], ASC → VFM

  /// Reads and validates a file; errors name the file and the key.
  static Preflight read(const std::string& path);
  static Preflight from_json(const nlohmann::json& j, const std::string& source);
  [[nodiscard]] nlohmann::json to_json() const;
  void write(const std::string& path) const;

  /// Sensitivity and offset of axis i at the given temperatures.
  [[nodiscard]] double sensitivity(int i, double t_sensor_degC, double t_electronics_degC) const;
  [[nodiscard]] double offset_nT(int i, double t_sensor_degC, double t_electronics_degC) const;
  /// F = (F_raw − o(T)) / s(T), per axis: the "sensor output" of ICD §2.
  [[nodiscard]] std::array<double, 3> apply(const std::array<double, 3>& f_raw_nT, double t_sensor_degC,
                                            double t_electronics_degC) const;
  /// The inverse: F_raw = s(T)·F + o(T) (used by the simulator).
  [[nodiscard]] std::array<double, 3> unapply(const std::array<double, 3>& f_nT, double t_sensor_degC,
                                              double t_electronics_degC) const;
};

}  // namespace fgmcal::auxdata
