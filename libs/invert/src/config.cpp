// The inversion configuration: strict JSON reading with validated ranges (see config.hpp).
#include "fgmcal/invert/config.hpp"

#include <fstream>

#include "fgmcal/config/section.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/core/json.hpp"

namespace fgmcal::invert {

using config::ConfigError;
using config::Section;
using nlohmann::json;

namespace {

double parse_date(const std::string& s, const char* key) {
  if (s.size() != 10 || s[4] != '-' || s[7] != '-') throw ConfigError(std::string("configuration key '") + key + "' must be a date YYYY-MM-DD");
  try {
    return time::TaiTime::parse_iso_utc(s).mjd2000_utc();
  } catch (const std::exception& e) {
    throw ConfigError(std::string("configuration key '") + key + "': " + e.what());
  }
}

void require(bool ok, const std::string& what) {
  if (!ok) throw ConfigError("configuration: " + what);
}

}  // namespace

double InversionConfig::from_mjd2000() const { return parse_date(start, "period.start"); }
double InversionConfig::to_mjd2000() const { return parse_date(end, "period.end"); }

InversionConfig InversionConfig::from_json(const json& j) {
  InversionConfig c;
  Section top(j, "");
  json period = json::object(), degrees = json::object(), selection = json::object(), solver = json::object(),
       histogram = json::object();
  top("name", c.name)("telemetry", c.telemetry)("preflight", c.preflight)("indices", c.indices)("swarm", c.swarm)(
      "period", period)("degrees", degrees)("selection", selection)("output", c.output)("q1_induction", c.q1_induction)(
      "euler_segment_days", c.euler_segment_days)("start_model", c.start_model)("start_field", c.start_field)("reference_models", c.reference_models)(
      "solver", solver)("histogram", histogram);
  top.done();
  {
    Section s(period, "period.");
    s("start", c.start)("end", c.end);
    s.done();
  }
  {
    Section s(degrees, "degrees.");
    s("internal", c.internal_degree)("external", c.external_degree);
    s.done();
  }
  {
    Section s(selection, "selection.");
    auto& v = c.selection;
    std::vector<double> mlt{v.mlt_window_h[0], v.mlt_window_h[1]};
    s("kp_max", v.kp_max)("mlt_window_h", mlt)("dst_abs_max_nT", v.dst_abs_max_nT)(
        "ddst_dt_abs_max_nT_per_h", v.ddst_dt_abs_max_nT_per_h)("imf_by_abs_max_nT", v.imf_by_abs_max_nT)(
        "min_spacing_s", v.min_spacing_s)("swarm_vector_abs_lat_min_deg", v.swarm_vector_abs_lat_min_deg)(
        "swarm_scalar_abs_mlat_min_deg", v.swarm_scalar_abs_mlat_min_deg)("mss1_abs_lat_max_deg", v.mss1_abs_lat_max_deg);
    s.done();
    require(mlt.size() == 2 && mlt[0] >= 0 && mlt[0] <= 24 && mlt[1] >= 0 && mlt[1] <= 24,
            "'selection.mlt_window_h' must be two hours in [0, 24], e.g. [21, 3]");
    v.mlt_window_h = {mlt[0], mlt[1]};
    require(v.kp_max >= 0 && v.dst_abs_max_nT > 0 && v.ddst_dt_abs_max_nT_per_h > 0 && v.imf_by_abs_max_nT > 0,
            "selection thresholds must be positive");
    require(v.min_spacing_s >= 0, "'selection.min_spacing_s' must not be negative");
  }
  {
    Section s(solver, "solver.");
    s("huber_k", c.solver.huber_k)("max_iterations", c.solver.max_iterations)("misfit_tolerance", c.solver.misfit_tolerance)(
        "threads", c.solver.threads);
    s.done();
    require(c.solver.huber_k > 0, "'solver.huber_k' must be positive");
    require(c.solver.max_iterations >= 1, "'solver.max_iterations' must be at least 1");
    require(c.solver.misfit_tolerance > 0, "'solver.misfit_tolerance' must be positive");
    require(c.solver.threads >= 0, "'solver.threads' must not be negative");
  }
  {
    Section s(histogram, "histogram.");
    s("bin_nT", c.histogram_bin_nT)("half_range_nT", c.histogram_half_range_nT);
    s.done();
    require(c.histogram_bin_nT > 0 && c.histogram_half_range_nT > c.histogram_bin_nT, "histogram bins must be positive");
  }
  require(!c.telemetry.empty(), "'telemetry' must list at least one file or folder");
  require(!c.preflight.empty(), "'preflight' is required");
  require(!c.indices.empty(), "'indices' is required");
  require(!c.output.empty(), "'output' is required");
  require(!c.start.empty() && !c.end.empty(), "'period.start' and 'period.end' are required");
  require(parse_date(c.end, "period.end") > parse_date(c.start, "period.start"), "'period.end' must be after 'period.start'");
  require(c.internal_degree >= 1 && c.internal_degree <= 60, "'degrees.internal' must be in 1..60");
  require(c.external_degree >= 0 && c.external_degree <= 10, "'degrees.external' must be in 0..10");
  require(c.euler_segment_days >= 0, "'euler_segment_days' must not be negative");
  require(!c.start_model.empty(), "'start_model' must list the model files of the starting field");
  require(c.start_field == "model" || c.start_field == "zero", "'start_field' must be \"model\" or \"zero\"");
  c.solver.internal_degree = c.internal_degree;
  c.solver.external_degree = c.external_degree;
  c.solver.q1_induction = c.q1_induction;
  return c;
}

InversionConfig InversionConfig::read(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the configuration");
  json j;
  try {
    j = fgmcal::json_strict::parse(in);
  } catch (const json::parse_error& e) {
    throw ConfigError(path + ": not valid JSON: " + e.what());
  } catch (const fgmcal::json_strict::DuplicateKey& e) {
    throw ConfigError(path + ": " + e.what());
  }
  try {
    return from_json(j);
  } catch (const ConfigError& e) {
    throw ConfigError(path + ": " + e.what());
  }
}

void InversionConfig::rewrite_paths(const std::function<std::string(const std::string&)>& data,
                                    const std::function<std::string(const std::string&)>& model) {
  for (auto& p : telemetry) p = data(p);
  for (auto& p : swarm) p = data(p);
  preflight = data(preflight);
  indices = data(indices);
  output = data(output);
  for (auto& p : start_model) p = model(p);
  for (auto& [k, v] : reference_models)
    for (auto& p : v) p = model(p);
}

}  // namespace fgmcal::invert
