// Writers of the inversion products, and the report as JSON (see run.hpp).
#include "outputs.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "fgmcal/core/files.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/io.hpp"

namespace fgmcal::invert {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kDeg = frames::kDegToRad;
constexpr double kArcsecPerRad = frames::kRadToDeg * 3600.0;

std::string in(const InversionConfig& c, const char* name) { return (fs::path(c.output) / name).string(); }

// Tables are built in memory and written whole (write_atomic), so a reader
// never sees half a file.
void write_residuals(const GatheredData& g, const Solution& s, const std::string& path) {
  std::ostringstream rc;
  rc << "kind,mjd2000,latitude_deg,longitude_deg,radius_km,res_N_or_F_nT,res_E_nT,res_C_nT\n";
  for (std::size_t i = 0; i < g.obs.size(); ++i) {
    const auto& ob = g.obs[i];
    const auto& r = s.residuals[i];
    const char* kind = ob.kind == Kind::mss1_vector ? "MSS-1" : ob.kind == Kind::swarm_vector ? "Swarm" : "Swarm_F";
    char line[256];
    std::snprintf(line, sizeof line, "%s,%.8f,%.5f,%.5f,%.4f,%.4f,%.4f,%.4f\n", kind, ob.mjd2000, 90.0 - ob.theta / kDeg,
                  ob.phi / kDeg, ob.r_km, r[0], r[1], r[2]);
    rc << line;
  }
  files::write_atomic(path, rc.str());
}

void write_parameters(const Solution& s, const std::string& path) {
  const Layout& L = s.layout;
  std::ostringstream pc;
  pc << "parameter,value,sigma,sigma_correlated,value_unit,sigma_unit\n";
  for (int k = 0; k < L.size(); ++k) {
    const bool angle = k >= L.euler_at(0);
    const double f = angle ? kArcsecPerRad : 1.0;
    const char* unit = angle ? "deg" : (k >= L.dst_at() ? "nT/nT" : "nT");
    char line[200];
    std::snprintf(line, sizeof line, "%s,%.10g,%.6g,%.6g,%s,%s\n", parameter_name(L, k).c_str(),
                  angle ? s.parameters[k] / kDeg : s.parameters[k], s.sigma[k] * f, s.sigma_correlated[k] * f, unit,
                  angle ? "arcsec" : unit);
    pc << line;
  }
  files::write_atomic(path, pc.str());
}

// Figure 7 of the paper: the spectra and the degree correlation.
void write_spectrum(const InversionConfig& c, const Report& r, const std::string& path) {
  std::ostringstream sc;
  sc << "n,R_n_nT2";
  for (const auto& [label, files] : c.reference_models) sc << ",R_n_" << label << "_nT2";
  for (const auto& [label, files] : c.reference_models) sc << ",rho_" << label;
  sc << "\n";
  char b[64];
  for (const auto& row : r.spectrum) {
    std::snprintf(b, sizeof b, "%d,%.8g", row.n, row.r_n);
    sc << b;
    for (const auto& [label, files] : c.reference_models) {
      const auto it = row.r_n_reference.find(label);
      if (it != row.r_n_reference.end()) std::snprintf(b, sizeof b, ",%.8g", it->second);
      sc << (it != row.r_n_reference.end() ? std::string(b) : std::string(","));
    }
    for (const auto& [label, files] : c.reference_models) {
      const auto it = row.correlation.find(label);
      if (it != row.correlation.end()) std::snprintf(b, sizeof b, ",%.10f", it->second);
      sc << (it != row.correlation.end() ? std::string(b) : std::string(","));
    }
    sc << "\n";
  }
  files::write_atomic(path, sc.str());
}

// Figure 6 of the paper: the residual histograms.
void write_histograms(const Report& r, const std::string& path) {
  std::ostringstream hc;
  hc << "data,component,bin_from_nT,bin_to_nT,count\n";
  for (const auto& [sat, comps] : r.misfit) {
    for (const auto& [comp, acc] : comps) {
      const auto& h = acc.histogram();
      for (std::size_t k = 0; k < h.counts.size(); ++k) {
        char b[160];
        std::snprintf(b, sizeof b, "%s,%s,%.4f,%.4f,%zu\n", sat.c_str(), comp.c_str(), h.bin_min + k * h.bin_width,
                      h.bin_min + (k + 1) * h.bin_width, h.counts[k]);
        hc << b;
      }
    }
  }
  files::write_atomic(path, hc.str());
}

json coefficients_json(const std::vector<Coefficient>& v, const char* value, const char* sigma, const char* corr) {
  json a = json::array();
  for (const auto& x : v) a.push_back({{"name", x.name}, {value, x.value}, {sigma, x.sigma}, {corr, x.sigma_correlated}});
  return a;
}

json counts_json(const Mss1Counts& m) {
  const auto& st = m.geometry;
  return {{"fgm_samples", st.fgm},        {"decimated", st.decimated},
          {"built", st.built},            {"no_scalar", st.no_scalar},
          {"no_attitude", st.no_attitude}, {"no_position", st.no_position},
          {"rejected", m.rejected},       {"latitude_cut", m.latitude_cut},
          {"used", m.used},               {"scalar_days", m.scalar_days},
          {"scalar_days_usable", m.scalar_days_usable}, {"late_packets", m.late_packets},
          {"packets_rejected_by_reader", m.packets_rejected_by_reader}};
}

json counts_json(const SwarmCounts& s) {
  return {{"records_read", s.records_read}, {"in_period", s.in_period},     {"decimated", s.decimated},
          {"rejected", s.rejected},         {"vector_used", s.vector_used}, {"scalar_used", s.scalar_used},
          {"no_value", s.no_value}};
}

}  // namespace

json to_json(const Report& r) {
  json out;
  out["name"] = r.name;
  out["converged"] = r.converged;
  out["iterations"] = r.iterations;
  out["euler_deg"] = r.euler_deg;
  out["sigma_arcsec"] = r.sigma_arcsec;
  out["sigma_correlated_arcsec"] = r.sigma_correlated_arcsec;
  out["euler_sets"] = json::array();
  for (const auto& s : r.sets) {
    out["euler_sets"].push_back({{"start_utc", s.start_utc},
                                 {"end_utc", s.end_utc},
                                 {"euler_deg", s.euler_deg},
                                 {"sigma_arcsec", s.sigma_arcsec},
                                 {"sigma_correlated_arcsec", s.sigma_correlated_arcsec}});
  }
  out["start_euler_deg"] = r.start_euler_deg;
  out["n_data"] = {{"mss1_vector", r.n_mss1_vector}, {"swarm_vector", r.n_swarm_vector}, {"swarm_scalar", r.n_swarm_scalar},
                   {"values", r.n_values},           {"parameters", r.n_parameters},     {"downweighted", r.n_downweighted}};
  json misfit = json::object();
  for (const auto& [sat, comps] : r.misfit)
    for (const auto& [comp, acc] : comps) misfit[sat][comp] = robust::to_json(acc);
  out["misfit"] = misfit;
  json class_sigma = json::object(), tau = json::object();
  for (int k = 0; k < kClassCount; ++k) {
    class_sigma[class_name(k)] = r.class_sigma[k];
    tau[class_name(k)] = r.correlation_time[k];
  }
  out["robust_sigma_nT"] = class_sigma;
  out["correlation_time_samples"] = tau;
  out["misfit_scale"] = r.misfit_scale;
  out["misfit_history"] = r.misfit_history;
  out["condition_number"] = r.condition;
  out["shc_file"] = r.shc_file ? json(*r.shc_file) : json(nullptr);
  out["residuals_file"] = r.residuals_file;
  out["parameters_file"] = r.parameters_file;
  out["spectrum_file"] = r.spectrum_file;
  out["histograms_file"] = r.histograms_file;
  out["epoch"] = {{"mjd2000", r.epoch_mjd2000},
                  {"decimal_year", r.epoch_decimal_year},
                  {"utc", time::TaiTime::from_mjd2000_utc(r.epoch_mjd2000).iso_utc(0)}};
  out["period"] = {{"start", r.period_start}, {"end", r.period_end}};
  out["data_period"] = {{"first", r.data_first}, {"last", r.data_last}};  // what the data cover (inclusive)
  out["degrees"] = {{"internal", r.internal_degree}, {"external", r.external_degree}};
  out["q1_induction"] = r.q1_induction;
  out["external_nT"] = coefficients_json(r.external, "value_nT", "sigma_nT", "sigma_correlated_nT");
  out["dst_coefficients"] = coefficients_json(r.dst, "value", "sigma", "sigma_correlated");
  json spectrum = json::array();
  for (const auto& row : r.spectrum) {
    json j = {{"n", row.n}, {"R_n", row.r_n}};
    for (const auto& [label, v] : r.degree_correlation) {
      const auto it = row.r_n_reference.find(label);
      j["R_n_" + label] = it != row.r_n_reference.end() ? json(it->second) : json(nullptr);
      if (row.correlation.contains(label)) j["rho_" + label] = row.correlation.at(label);
    }
    spectrum.push_back(j);
  }
  out["spectrum"] = spectrum;
  out["degree_correlation"] = r.degree_correlation;
  out["selection"] = {{"MSS-1", counts_json(r.mss1)}, {"Swarm", counts_json(r.swarm)}};
  out["warnings"] = r.warnings;
  return out;
}

void write_outputs(const InversionConfig& c, const GatheredData& g, const Solution& s, const std::vector<double>& gh,
                   Report& r) {
  fs::create_directories(c.output);
  const std::string shc = in(c, "model.shc");
  if (s.converged) {
    char head[512];
    std::snprintf(head, sizeof head,
                  "%s: internal field of the joint inversion (fgmcal invert)\n"
                  "data %s to %s (end exclusive), epoch %.6f (2000 + MJD2000/365.25)\n"
                  "internal degree %d, external degree %d, Dst terms with Q1 = %.3f; Schmidt semi-normalised, a = %.1f km",
                  c.name.c_str(), c.start.c_str(), c.end.c_str(), r.epoch_decimal_year, c.internal_degree,
                  c.external_degree, c.q1_induction, geomag::kReferenceRadiusKm);
    geomag::write_shc(shc, gh, 1, c.internal_degree, r.epoch_decimal_year, head);
    r.shc_file = shc;
  } else {
    std::error_code ec;
    fs::remove(shc, ec);  // a model of an earlier run in this folder must not pass for this one's
  }
  r.residuals_file = in(c, "residuals.csv");
  r.parameters_file = in(c, "parameters.csv");
  r.spectrum_file = in(c, "spectrum.csv");
  r.histograms_file = in(c, "histograms.csv");
  write_residuals(g, s, r.residuals_file);
  write_parameters(s, r.parameters_file);
  write_spectrum(c, r, r.spectrum_file);
  write_histograms(r, r.histograms_file);
  files::write_atomic(in(c, "result.json"), to_json(r).dump(1) + "\n");
}

}  // namespace fgmcal::invert
