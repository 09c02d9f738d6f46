// Daily scalar calibration runs, the day record (written and read only here)
// and the stability of the parameters over the days (see daily.hpp).
#include "fgmcal/calib/daily.hpp"

#include <mutex>

#include "fgmcal/core/parallel.hpp"

#include <cmath>
#include <map>

namespace fgmcal::calib {

DayResult calibrate_day(const dataset::Dataset& d, const auxdata::Preflight& pre, const DailyOptions& o,
                        double day_mjd2000) {
  DayResult r;
  r.day_mjd2000 = std::floor(day_mjd2000);
  const double t0 = dataset::day_start_tai(r.day_mjd2000), t1 = dataset::day_start_tai(r.day_mjd2000 + 1.0);
  r.date = dataset::utc_date(t0);
  const auto pairs = pair_scalar(d, pre, t0, t1, o.scalar.hk_coupling, o.pairing, r.pairing);
  r.fit = calibrate_scalar(pairs, o.scalar);
  return r;
}

std::vector<DayResult> calibrate_days(const dataset::Dataset& d, const auxdata::Preflight& pre, const DailyOptions& o,
                                      std::optional<double> from, std::optional<double> to) {
  std::vector<DayResult> out;
  if (d.fgm.empty()) return out;
  const double first = std::floor(time::TaiTime::from_seconds(static_cast<std::int64_t>(d.fgm.front().t)).mjd2000_utc());
  const double last = std::floor(time::TaiTime::from_seconds(static_cast<std::int64_t>(d.fgm.back().t)).mjd2000_utc());
  std::vector<double> todo;
  for (double day = first; day <= last; day += 1.0) {
    if (from && day < std::floor(*from)) continue;
    if (to && day >= std::floor(*to)) continue;
    const double t0 = dataset::day_start_tai(day), t1 = dataset::day_start_tai(day + 1.0);
    if (dataset::lower_index(d.fgm, t0) == dataset::lower_index(d.fgm, t1)) continue;  // no FGM data that day
    todo.push_back(day);
  }
  out.resize(todo.size());
  std::mutex m;
  std::size_t done = 0;
  parallel::for_each_index(todo.size(), o.threads, [&](std::size_t i) {
    out[i] = calibrate_day(d, pre, o, todo[i]);
    if (!o.progress) return;
    std::lock_guard<std::mutex> lock(m);
    o.progress(++done, todo.size(), out[i].date);
  });
  return out;
}

namespace {
nlohmann::json arr3(const std::array<double, 3>& a) { return nlohmann::json::array({a[0], a[1], a[2]}); }
}  // namespace

nlohmann::json day_json(const DayResult& r, const ScalarOptions& o) {
  const ScalarResult& f = r.fit;
  nlohmann::json j;
  j["record_version"] = kDayRecordVersion;
  j["date"] = r.date;
  j["n_fgm"] = r.pairing.fgm;
  j["n_used"] = f.n_used;
  j["n_rejected"] = f.n_rejected;
  j["n_rejected_nonfinite"] = f.n_rejected_nonfinite;
  j["n_rejected_outliers"] = f.n_rejected_outliers;
  j["n_downweighted"] = f.n_downweighted;
  j["n_unpaired"] = r.pairing.unpaired;
  j["converged"] = f.converged;
  j["usable"] = f.usable;
  if (!f.usable) j["reason"] = f.reason;
  j["iterations"] = f.iterations;
  j["rms_nT"] = f.rms_nT;
  j["robust_sigma_nT"] = f.robust_sigma_nT;
  j["condition"] = f.condition;
  j["mean_temperature_sensor_degC"] = f.mean_t_sensor_degC;
  j["mean_temperature_electronics_degC"] = f.mean_t_electronics_degC;
  auto params = [&](const ScalarParameters& p, nlohmann::json& into) {
    into["offsets_nT"] = arr3(p.offsets_nT);
    into["sensitivities"] = arr3(p.sensitivities);
    into["nonorthogonality_deg"] = arr3(p.nonorthogonality_deg);
    if (o.time_shift) into["time_shift_s"] = p.time_shift_s;
    if (o.hk_coupling) into["hk_coupling_nT"] = p.hk_coupling_nT;
    if (o.temperature_terms) {
      into["temperature_terms"] = {{"scale_per_degC", arr3(p.scale_per_degC)},
                                   {"offset_nT_per_degC", arr3(p.offset_nT_per_degC)}};
    }
  };
  if (f.usable) {
    params(f.parameters, j);
    nlohmann::json sig;
    params(f.sigma, sig);
    j["sigma"] = sig;
  } else {
    // An unusable fit is never stored as numbers: its estimates are null beside the reason.
    for (const char* k : {"rms_nT", "robust_sigma_nT", "offsets_nT", "sensitivities", "nonorthogonality_deg", "sigma"})
      j[k] = nullptr;
  }
  j["options"] = {{"time_shift", o.time_shift}, {"hk_coupling", o.hk_coupling}, {"temperature_terms", o.temperature_terms},
                  {"huber_k", o.huber_k}};
  if (f.usable && f.covariance.size() > 0) {
    j["parameter_names"] = f.names;
    nlohmann::json corr = nlohmann::json::array();
    for (Eigen::Index i = 0; i < f.correlation.rows(); ++i) {
      nlohmann::json row = nlohmann::json::array();
      for (Eigen::Index k = 0; k < f.correlation.cols(); ++k) row.push_back(f.correlation(i, k));
      corr.push_back(row);
    }
    j["correlation"] = corr;
  }
  return j;
}

ParametersByDay parameters_by_day(const std::vector<DayResult>& days) {
  ParametersByDay m;
  for (const auto& d : days)
    if (d.fit.usable) m[static_cast<long>(std::floor(d.day_mjd2000))] = d.fit.parameters;
  return m;
}

namespace {
ScalarParameters read_parameters(const nlohmann::json& d) {
  ScalarParameters p;
  p.offsets_nT = d.at("offsets_nT").get<std::array<double, 3>>();
  p.sensitivities = d.at("sensitivities").get<std::array<double, 3>>();
  p.nonorthogonality_deg = d.at("nonorthogonality_deg").get<std::array<double, 3>>();
  if (d.contains("time_shift_s")) p.time_shift_s = d.at("time_shift_s").get<double>();
  if (d.contains("hk_coupling_nT")) p.hk_coupling_nT = d.at("hk_coupling_nT").get<decltype(p.hk_coupling_nT)>();
  if (d.contains("temperature_terms")) {
    p.scale_per_degC = d["temperature_terms"].at("scale_per_degC").get<std::array<double, 3>>();
    p.offset_nT_per_degC = d["temperature_terms"].at("offset_nT_per_degC").get<std::array<double, 3>>();
  }
  return p;
}
}  // namespace

DayRecord read_day_record(const nlohmann::json& d) {
  DayRecord r;
  r.date = d.value("date", std::string("?"));
  try {
    const int version = d.value("record_version", 1);  // records before versioning: version 1, same keys
    if (version > kDayRecordVersion) {
      throw std::runtime_error("record version " + std::to_string(version) + " is newer than this program's " +
                               std::to_string(kDayRecordVersion));
    }
    r.usable = d.at("usable").get<bool>();
    r.reason = d.value("reason", std::string());
    if (r.usable) r.rms_nT = d.at("rms_nT").get<double>();
    r.mean_t_sensor_degC = d.value("mean_temperature_sensor_degC", std::nan(""));
    r.mean_t_electronics_degC = d.value("mean_temperature_electronics_degC", std::nan(""));
    if (r.usable) {
      r.parameters = read_parameters(d);
      r.sigma = read_parameters(d.at("sigma"));
    }
  } catch (const std::exception& e) {
    throw std::runtime_error("scalar day record " + r.date + ": " + e.what());
  }
  return r;
}

ParametersByDay parameters_by_day(const nlohmann::json& j) {
  const nlohmann::json& days = j.is_array() ? j : j.at("days");
  ParametersByDay m;
  for (const auto& d : days) {
    const DayRecord r = read_day_record(d);
    if (!r.usable) continue;
    m[static_cast<long>(std::floor(time::TaiTime::parse_iso_utc(r.date).mjd2000_utc()))] = r.parameters;
  }
  return m;
}

nlohmann::json stability_json(const std::vector<DayResult>& days, const ScalarOptions& o) {
  std::vector<double> day, ts, te;
  std::map<std::string, std::vector<std::array<double, 3>>> series;
  for (const auto& d : days) {
    if (!d.fit.usable) continue;
    day.push_back(d.day_mjd2000);
    ts.push_back(d.fit.mean_t_sensor_degC);
    te.push_back(d.fit.mean_t_electronics_degC);
    const auto& p = d.fit.parameters;
    series["offsets_nT"].push_back(p.offsets_nT);
    series["sensitivities"].push_back(p.sensitivities);
    series["nonorthogonality_deg"].push_back(p.nonorthogonality_deg);
    if (o.temperature_terms) {
      series["scale_per_degC"].push_back(p.scale_per_degC);
      series["offset_nT_per_degC"].push_back(p.offset_nT_per_degC);
    }
  }
  nlohmann::json j;
  j["n_days"] = day.size();
  for (const auto& [name, v] : series) {
    nlohmann::json g;
    for (int i = 0; i < 3; ++i) {
      std::vector<double> y;
      for (const auto& a : v) y.push_back(a[i]);
      const Trend t = trend(day, y, ts, te);
      g["mean"].push_back(t.mean);
      g["slope_per_day"].push_back(t.slope_per_day);
      g["slope_sigma_per_day"].push_back(t.slope_sigma);
      g["std_about_trend"].push_back(t.std_about_trend);
      g["correlation_t_sensor"].push_back(t.corr_t_sensor);
      g["correlation_t_electronics"].push_back(t.corr_t_electronics);
    }
    j[name] = g;
  }
  if (o.time_shift) {
    std::vector<double> y;
    for (const auto& d : days)
      if (d.fit.usable) y.push_back(d.fit.parameters.time_shift_s);
    const Trend t = trend(day, y, ts, te);
    j["time_shift_s"] = {{"mean", t.mean}, {"slope_per_day", t.slope_per_day}, {"std_about_trend", t.std_about_trend}};
  }
  return j;
}

}  // namespace fgmcal::calib
