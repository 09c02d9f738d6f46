// The configuration of `fgmcal invert` (JSON; unknown keys are errors naming the key):
//   telemetry [files|folders], preflight, indices (folder), swarm [files|folders],
//   period {start, end} (UTC dates, end exclusive), degrees {internal, external},
//   selection {kp_max, mlt_window_h [from, to], dst_abs_max_nT, ddst_dt_abs_max_nT_per_h,
//              imf_by_abs_max_nT, min_spacing_s, swarm_vector_abs_lat_min_deg,
//              swarm_scalar_abs_mlat_min_deg, mss1_abs_lat_max_deg},
//   output (folder); optionally name, q1_induction, euler_segment_days (0: one set),
//   start_model [files], start_field (model|zero), reference_models {label: [files]}, solver {huber_k,
//   max_iterations, misfit_tolerance, threads}, histogram {bin_nT, half_range_nT}.
#pragma once

#include <array>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fgmcal/invert/inversion.hpp"

namespace fgmcal::invert {

struct SelectionConfig {
  double kp_max = 2.0;                         ///< Kp ≤ (inclusive)
  std::array<double, 2> mlt_window_h{21.0, 3.0};  ///< [from, to), may wrap midnight
  double dst_abs_max_nT = 10.0;                ///< |Dst| ≤
  double ddst_dt_abs_max_nT_per_h = 3.0;       ///< |dDst/dt| <
  double imf_by_abs_max_nT = 3.0;              ///< |IMF By| <
  double min_spacing_s = 30.0;                 ///< decimation of each satellite's series
  double swarm_vector_abs_lat_min_deg = 41.0;  ///< Swarm vector data where |geocentric latitude| ≥
  double swarm_scalar_abs_mlat_min_deg = 55.0; ///< Swarm F where |dipole latitude| ≥
  double mss1_abs_lat_max_deg = 41.0;          ///< MSS-1 vector data where |geocentric latitude| ≤
};

struct InversionConfig {
  std::string name = "joint-inversion";
  std::vector<std::string> telemetry;
  std::string preflight, indices;
  std::vector<std::string> swarm;
  std::string start, end;  ///< YYYY-MM-DD, UTC
  int internal_degree = 19, external_degree = 3;
  double q1_induction = 0.27;
  double euler_segment_days = 0.0;
  SelectionConfig selection;
  std::string output;
  std::vector<std::string> start_model{"IGRF13.shc"};  ///< closed-form angles, dipole for MLT; the start field
  std::string start_field = "model";  ///< "model": the field starts from start_model; "zero": from nothing
  std::map<std::string, std::vector<std::string>> reference_models{
      {"IGRF13", {"IGRF13.shc"}}, {"CHAOS7", {"CHAOS-7.18_core.shc", "CHAOS-7_static.shc"}}};
  SolverOptions solver;
  double histogram_bin_nT = 0.25, histogram_half_range_nT = 10.0;

  /// The period as MJD2000 (UTC) days, end exclusive.
  [[nodiscard]] double from_mjd2000() const;
  [[nodiscard]] double to_mjd2000() const;

  static InversionConfig from_json(const nlohmann::json& j);
  static InversionConfig read(const std::string& path);
  /// Applies `f` to every file or folder name of the configuration (for path resolution).
  void rewrite_paths(const std::function<std::string(const std::string&)>& data,
                     const std::function<std::string(const std::string&)>& model);
};

}  // namespace fgmcal::invert
