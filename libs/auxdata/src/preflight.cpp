// The pre-flight file of ICD §6: strict reading and the temperature correction.
#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/core/json.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

namespace fgmcal::auxdata {
namespace {

using nlohmann::json;

void check_keys(const json& j, const std::set<std::string>& keys, const std::string& where) {
  if (!j.is_object()) throw PreflightError(where + ": expected a JSON object");
  for (const auto& [k, v] : j.items()) {
    if (!keys.count(k)) throw PreflightError(where + ": unknown key '" + k + "'");
  }
  for (const auto& k : keys) {
    if (!j.contains(k)) throw PreflightError(where + ": missing key '" + k + "'");
  }
}

double number(const json& j, const std::string& key, const std::string& where) {
  const json& v = j.at(key);
  if (!v.is_number()) throw PreflightError(where + ": key '" + key + "' must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw PreflightError(where + ": key '" + key + "' is not finite");
  return d;
}

}  // namespace

Preflight Preflight::from_json(const json& j, const std::string& source) {
  check_keys(j,
             {"format", "instrument", "reference_temperature_sensor_degC", "reference_temperature_electronics_degC",
              "axes", "vfm_euler_deg"},
             source);
  if (!j.at("format").is_string() || j.at("format").get<std::string>() != kPreflightFormat) {
    throw PreflightError(source + ": key 'format' must be \"" + std::string(kPreflightFormat) + "\"");
  }
  Preflight p;
  if (!j.at("instrument").is_string()) throw PreflightError(source + ": key 'instrument' must be a string");
  p.instrument = j.at("instrument").get<std::string>();
  p.reference_temperature_sensor_degC = number(j, "reference_temperature_sensor_degC", source);
  p.reference_temperature_electronics_degC = number(j, "reference_temperature_electronics_degC", source);
  const json& axes = j.at("axes");
  if (!axes.is_array() || axes.size() != 3) throw PreflightError(source + ": key 'axes' must be an array of 3 objects");
  for (int i = 0; i < 3; ++i) {
    const std::string where = source + ": axes[" + std::to_string(i) + "]";
    const json& a = axes[static_cast<std::size_t>(i)];
    check_keys(a,
               {"sensitivity", "offset_nT", "ks_sensor_per_degC", "ks_electronics_per_degC", "ko_sensor_nT_per_degC",
                "ko_electronics_nT_per_degC"},
               where);
    PreflightAxis& x = p.axes[i];
    x.sensitivity = number(a, "sensitivity", where);
    if (!(x.sensitivity > 0.0)) throw PreflightError(where + ": key 'sensitivity' must be positive");
    x.offset_nT = number(a, "offset_nT", where);
    x.ks_sensor_per_degC = number(a, "ks_sensor_per_degC", where);
    x.ks_electronics_per_degC = number(a, "ks_electronics_per_degC", where);
    x.ko_sensor_nT_per_degC = number(a, "ko_sensor_nT_per_degC", where);
    x.ko_electronics_nT_per_degC = number(a, "ko_electronics_nT_per_degC", where);
  }
  const json& e = j.at("vfm_euler_deg");
  if (!e.is_array() || e.size() != 3) throw PreflightError(source + ": key 'vfm_euler_deg' must be 3 numbers");
  for (int i = 0; i < 3; ++i) {
    if (!e[static_cast<std::size_t>(i)].is_number()) {
      throw PreflightError(source + ": key 'vfm_euler_deg' must be 3 numbers");
    }
    p.vfm_euler_deg[i] = e[static_cast<std::size_t>(i)].get<double>();
  }
  return p;
}

Preflight Preflight::read(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw PreflightError(path + ": cannot open pre-flight file");
  json j;
  try {
    j = fgmcal::json_strict::parse(in);
  } catch (const json::parse_error& e) {
    throw PreflightError(path + ": not valid JSON: " + e.what());
  } catch (const fgmcal::json_strict::DuplicateKey& e) {
    throw PreflightError(path + ": " + e.what());
  }
  return from_json(j, path);
}

json Preflight::to_json() const {
  json axes = json::array();
  for (const auto& a : this->axes) {
    axes.push_back({{"sensitivity", a.sensitivity},
                    {"offset_nT", a.offset_nT},
                    {"ks_sensor_per_degC", a.ks_sensor_per_degC},
                    {"ks_electronics_per_degC", a.ks_electronics_per_degC},
                    {"ko_sensor_nT_per_degC", a.ko_sensor_nT_per_degC},
                    {"ko_electronics_nT_per_degC", a.ko_electronics_nT_per_degC}});
  }
  return {{"format", kPreflightFormat},
          {"instrument", instrument},
          {"reference_temperature_sensor_degC", reference_temperature_sensor_degC},
          {"reference_temperature_electronics_degC", reference_temperature_electronics_degC},
          {"axes", axes},
          {"vfm_euler_deg", vfm_euler_deg}};
}

void Preflight::write(const std::string& path) const {
  std::ofstream out(path);
  if (!out) throw PreflightError(path + ": cannot write");
  out << to_json().dump(2) << "\n";
}

double Preflight::sensitivity(int i, double ts, double te) const {
  const auto& a = axes[i];
  return a.sensitivity + a.ks_sensor_per_degC * (ts - reference_temperature_sensor_degC) +
         a.ks_electronics_per_degC * (te - reference_temperature_electronics_degC);
}

double Preflight::offset_nT(int i, double ts, double te) const {
  const auto& a = axes[i];
  return a.offset_nT + a.ko_sensor_nT_per_degC * (ts - reference_temperature_sensor_degC) +
         a.ko_electronics_nT_per_degC * (te - reference_temperature_electronics_degC);
}

std::array<double, 3> Preflight::apply(const std::array<double, 3>& f, double ts, double te) const {
  std::array<double, 3> out{};
  for (int i = 0; i < 3; ++i) out[i] = (f[i] - offset_nT(i, ts, te)) / sensitivity(i, ts, te);
  return out;
}

std::array<double, 3> Preflight::unapply(const std::array<double, 3>& f, double ts, double te) const {
  std::array<double, 3> out{};
  for (int i = 0; i < 3; ++i) out[i] = f[i] * sensitivity(i, ts, te) + offset_nT(i, ts, te);
  return out;
}

}  // namespace fgmcal::auxdata
