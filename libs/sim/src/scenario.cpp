// The simulator scenario: defaults and strict JSON reading (config::Section)
// and writing, with each section's keys listed once.
#include "fgmcal/sim/scenario.hpp"

#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "fgmcal/config/section.hpp"
#include "fgmcal/core/json.hpp"

namespace fgmcal::sim {
namespace {

using nlohmann::json;

// One walker for reading (config::Section, strict) and writing: each section lists its keys once.
struct Writer {
  json* j;
  template <class T>
  void operator()(const char* key, const T& v) {
    (*j)[key] = v;
  }
};

template <class V, class O>
void walk(V& v, O& o) {
  v("inclination_deg", o.inclination_deg);
  v("altitude_km", o.altitude_km);
  v("raan_deg", o.raan_deg);
  v("argument_of_latitude_deg", o.argument_of_latitude_deg);
  v("j2", o.j2);
}
template <class V>
void walk_att(V& v, auto& o) {
  v("asc_mounting_euler_deg", o.asc_mounting_euler_deg);
  v("asc_noise_arcsec", o.asc_noise_arcsec);
}
template <class V>
void walk_fgm(V& v, auto& o) {
  v("offset_nT", o.offset_nT);
  v("sensitivity", o.sensitivity);
  v("nonorthogonality_deg", o.nonorthogonality_deg);
  v("euler_deg", o.euler_deg);
  v("sensitivity_drift_per_day", o.sensitivity_drift_per_day);
  v("sensitivity_per_degC_daily_mean", o.sensitivity_per_degC_daily_mean);
  v("offset_drift_nT_per_day", o.offset_drift_nT_per_day);
  v("smooth_drift", o.smooth_drift);
  v("spacecraft_field_nT", o.spacecraft_field_nT);
  v("hk_coupling_nT", o.hk_coupling_nT);
  v("time_shift_s", o.time_shift_s);
  v("noise_nT", o.noise_nT);
}
template <class V>
void walk_pre(V& v, auto& o) {
  v("reference_temperature_sensor_degC", o.reference_temperature_sensor_degC);
  v("reference_temperature_electronics_degC", o.reference_temperature_electronics_degC);
  v("sensitivity", o.sensitivity);
  v("offset_nT", o.offset_nT);
  v("ks_sensor_per_degC", o.ks_sensor_per_degC);
  v("ks_electronics_per_degC", o.ks_electronics_per_degC);
  v("ko_sensor_nT_per_degC", o.ko_sensor_nT_per_degC);
  v("ko_electronics_nT_per_degC", o.ko_electronics_nT_per_degC);
  v("file_error_ks_sensor_per_degC", o.file_error_ks_sensor_per_degC);
  v("file_error_ko_sensor_nT_per_degC", o.file_error_ko_sensor_nT_per_degC);
}
template <class V>
void walk_temp(V& v, auto& o) {
  v("sensor_mean_degC", o.sensor_mean_degC);
  v("sensor_orbital_amplitude_degC", o.sensor_orbital_amplitude_degC);
  v("sensor_seasonal_amplitude_degC", o.sensor_seasonal_amplitude_degC);
  v("electronics_mean_degC", o.electronics_mean_degC);
  v("electronics_orbital_amplitude_degC", o.electronics_orbital_amplitude_degC);
  v("electronics_seasonal_amplitude_degC", o.electronics_seasonal_amplitude_degC);
}
template <class V>
void walk_inst(V& v, auto& o) {
  v("cdsm_noise_nT", o.cdsm_noise_nT);
  v("vfm_noise_nT", o.vfm_noise_nT);
  v("vfm_euler_deg", o.vfm_euler_deg);
  v("gps_noise_m", o.gps_noise_m);
}
template <class V>
void walk_field(V& v, auto& o) {
  v("core_model", o.core_model);
  v("static_model", o.static_model);
  v("static_nmax", o.static_nmax);
  v("core_epoch", o.core_epoch);
  v("external_q1_nT", o.external_q1_nT);
  v("external_dst_coeffs", o.external_dst_coeffs);
  v("q1_induction", o.q1_induction);
  v("sq_amplitude_nT", o.sq_amplitude_nT);
  v("eej_amplitude_nT", o.eej_amplitude_nT);
}
template <class V>
void walk_idx(V& v, auto& o) {
  v("quiet_dst_nT", o.quiet_dst_nT);
  v("storm_interval_days", o.storm_interval_days);
  v("storm_min_dst_nT", o.storm_min_dst_nT);
  v("by_sigma_nT", o.by_sigma_nT);
}
template <class V>
void walk_hk(V& v, auto& o) {
  v("solar_array_current_A", o.solar_array_current_A);
  v("battery_charge_A", o.battery_charge_A);
  v("battery_discharge_A", o.battery_discharge_A);
  v("mtq_dipole_sigma_Am2", o.mtq_dipole_sigma_Am2);
}
template <class V>
void walk_faults(V& v, auto& o) {
  v("corrupt_per_day", o.corrupt_per_day);
  v("duplicate_per_day", o.duplicate_per_day);
  v("reorder_per_day", o.reorder_per_day);
  v("gaps_per_day", o.gaps_per_day);
  v("nan_per_day", o.nan_per_day);
  v("gap_min_s", o.gap_min_s);
  v("gap_max_s", o.gap_max_s);
}
template <class V>
void walk_swarm(V& v, auto& o) {
  v("enabled", o.enabled);
  v("spacecraft", o.spacecraft);
  v("inclination_deg", o.inclination_deg);
  v("altitude_km", o.altitude_km);
  v("raan_deg", o.raan_deg);
  v("interval_s", o.interval_s);
  v("noise_nT", o.noise_nT);
}

template <class F>
void sections(F&& f, auto& s) {
  f("orbit", s.orbit, [](auto& v, auto& o) { walk(v, o); });
  f("attitude", s.attitude, [](auto& v, auto& o) { walk_att(v, o); });
  f("fgm", s.fgm, [](auto& v, auto& o) { walk_fgm(v, o); });
  f("preflight", s.preflight, [](auto& v, auto& o) { walk_pre(v, o); });
  f("temperature", s.temperature, [](auto& v, auto& o) { walk_temp(v, o); });
  f("instruments", s.instruments, [](auto& v, auto& o) { walk_inst(v, o); });
  f("field", s.field, [](auto& v, auto& o) { walk_field(v, o); });
  f("indices", s.indices, [](auto& v, auto& o) { walk_idx(v, o); });
  f("hk", s.hk, [](auto& v, auto& o) { walk_hk(v, o); });
  f("faults", s.faults, [](auto& v, auto& o) { walk_faults(v, o); });
  f("swarm", s.swarm, [](auto& v, auto& o) { walk_swarm(v, o); });
}

}  // namespace

Scenario Scenario::from_json(const json& j) {
  if (!j.is_object()) throw ScenarioError("scenario must be a JSON object");
  Scenario s;
  std::set<std::string> known;
  sections(
      [&](const char* name, auto& section, auto&& walker) {
        known.insert(name);
        if (!j.contains(name)) return;
        try {
          config::Section r(j.at(name), std::string(name) + ".", "scenario");
          walker(r, section);
          r.done();
        } catch (const config::ConfigError& e) {
          throw ScenarioError(e.what());
        }
      },
      s);
  for (const auto& [k, v] : j.items()) {
    if (!known.count(k)) throw ScenarioError("unknown scenario key '" + k + "'");
  }
  return s;
}

Scenario Scenario::read(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ScenarioError(path + ": cannot open scenario file");
  try {
    return from_json(fgmcal::json_strict::parse(in));
  } catch (const json::parse_error& e) {
    throw ScenarioError(path + ": not valid JSON: " + e.what());
  } catch (const fgmcal::json_strict::DuplicateKey& e) {
    throw ScenarioError(path + ": " + e.what());
  } catch (const ScenarioError& e) {
    throw ScenarioError(path + ": " + e.what());
  }
}

json Scenario::to_json() const {
  json out = json::object();
  Scenario copy = *this;
  sections(
      [&](const char* name, auto& section, auto&& walker) {
        json sub = json::object();
        Writer w{&sub};
        walker(w, section);
        out[name] = sub;
      },
      copy);
  return out;
}

}  // namespace fgmcal::sim
