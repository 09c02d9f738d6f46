// `fgmcal invert` end to end: gather the data, solve, and the typed report of
// the run with its products in the output folder (model.shc when the fit
// converged, result.json, parameters.csv, residuals.csv, spectrum.csv,
// histograms.csv). JSON is made only at the edge, by to_json(Report).
#pragma once

#include <array>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "fgmcal/invert/config.hpp"
#include "fgmcal/invert/gather.hpp"
#include "fgmcal/invert/inversion.hpp"
#include "fgmcal/robust/stats.hpp"

namespace fgmcal::invert {

/// One Euler-angle set of the run.
struct AngleSet {
  std::string start_utc, end_utc;
  std::array<double, 3> euler_deg{}, sigma_arcsec{}, sigma_correlated_arcsec{};
};

/// A field parameter with its σ.
struct Coefficient {
  std::string name;
  double value = 0.0, sigma = 0.0, sigma_correlated = 0.0;
};

/// Lowes–Mauersberger spectrum at the Earth's surface, next to each reference model's.
struct SpectrumRow {
  int n = 0;
  double r_n = 0.0;                             ///< [nT²] of the estimated model
  std::map<std::string, double> r_n_reference;  ///< per reference label (degrees it has)
  std::map<std::string, double> correlation;    ///< degree correlation with each reference
};

struct Report {
  std::string name;
  bool converged = false;
  int iterations = 0;
  /// Angles of the whole run: the one set, or the inverse-variance mean of the sets.
  std::array<double, 3> euler_deg{}, sigma_arcsec{}, sigma_correlated_arcsec{};
  std::vector<AngleSet> sets;
  std::vector<std::array<double, 3>> start_euler_deg;
  std::size_t n_mss1_vector = 0, n_swarm_vector = 0, n_swarm_scalar = 0, n_values = 0, n_downweighted = 0;
  int n_parameters = 0;
  /// Residual statistics per satellite ("Swarm", "MSS-1") and component (B_r, B_theta, B_phi, F_polar).
  std::map<std::string, std::map<std::string, robust::Accumulator>> misfit;
  std::array<double, kClassCount> class_sigma{}, correlation_time{};
  double misfit_scale = 0.0, condition = 0.0;
  std::vector<double> misfit_history;
  std::optional<std::string> shc_file;  ///< absent when the fit did not converge (no model written)
  std::string residuals_file, parameters_file, spectrum_file, histograms_file;
  double epoch_mjd2000 = 0.0, epoch_decimal_year = 0.0;
  std::string period_start, period_end;  ///< as configured (end exclusive)
  std::string data_first, data_last;     ///< UTC days of the first and the last datum used (inclusive)
  int internal_degree = 0, external_degree = 0;
  double q1_induction = 0.0;
  std::vector<Coefficient> external, dst;
  std::vector<SpectrumRow> spectrum;
  std::map<std::string, std::vector<double>> degree_correlation;
  Mss1Counts mss1;
  SwarmCounts swarm;
  std::vector<std::string> warnings;
};

/// Runs the whole inversion, writes the products into c.output and returns the report.
Report run(const InversionConfig& c);

/// The report as `fgmcal invert --json` prints it and result.json holds it.
nlohmann::json to_json(const Report& r);

}  // namespace fgmcal::invert
