// `fgmcal invert` end to end: gather, solve, and the typed report (see run.hpp).
// The products are written by outputs.cpp.
#include "fgmcal/invert/run.hpp"

#include <algorithm>
#include <cmath>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/geomag/model.hpp"
#include "outputs.hpp"

namespace fgmcal::invert {

namespace {

constexpr double kDeg = frames::kDegToRad;
constexpr double kArcsecPerRad = frames::kRadToDeg * 3600.0;

std::string iso(double mjd2000) { return time::TaiTime::from_mjd2000_utc(mjd2000).iso_utc(0); }

// Residual statistics per satellite and component (B_r = −C, B_θ = −N, B_φ = E).
void add_misfit(const InversionConfig& c, const GatheredData& g, const Solution& s, Report& r) {
  const double bin = c.histogram_bin_nT, half = c.histogram_half_range_nT;
  const int nbins = static_cast<int>(std::lround(2 * half / bin));
  const robust::Accumulator empty(-half, bin, nbins);
  for (const char* sat : {"Swarm", "MSS-1"})
    for (const char* comp : {"B_r", "B_theta", "B_phi"}) r.misfit[sat].emplace(comp, empty);
  r.misfit["Swarm"].emplace("F_polar", empty);
  for (std::size_t i = 0; i < g.obs.size(); ++i) {
    const auto& ob = g.obs[i];
    const auto& res = s.residuals[i];
    if (ob.kind == Kind::swarm_scalar) {
      r.misfit["Swarm"].at("F_polar").add(res[0]);
      ++r.n_swarm_scalar;
      continue;
    }
    const bool mss = ob.kind == Kind::mss1_vector;
    (mss ? r.n_mss1_vector : r.n_swarm_vector)++;
    auto& m = r.misfit[mss ? "MSS-1" : "Swarm"];
    m.at("B_r").add(-res[2]);
    m.at("B_theta").add(-res[0]);
    m.at("B_phi").add(res[1]);
  }
}

// The angles of each set, and of the run (one set, or the inverse-variance mean of the sets).
void add_angles(const GatheredData& g, const Solution& s, Report& r) {
  const Layout& L = s.layout;
  std::array<double, 3> wsum{}, wval{}, fsum{};
  for (int k = 0; k < L.sets; ++k) {
    AngleSet set;
    std::array<double, 3> e{};
    for (int a = 0; a < 3; ++a) {
      e[a] = s.parameters[L.euler_at(k) + a];
      set.sigma_arcsec[a] = s.sigma[L.euler_at(k) + a] * kArcsecPerRad;
      set.sigma_correlated_arcsec[a] = s.sigma_correlated[L.euler_at(k) + a] * kArcsecPerRad;
    }
    const auto canon = rotation::euler323_from_dcm(rotation::dcm_from_euler323(e));
    for (int a = 0; a < 3; ++a) {
      set.euler_deg[a] = canon[a] / kDeg;
      const double w = 1.0 / std::max(1e-12, set.sigma_arcsec[a] * set.sigma_arcsec[a]);
      wsum[a] += w;
      wval[a] += w * set.euler_deg[a];
      fsum[a] += 1.0 / std::max(1e-24, set.sigma_correlated_arcsec[a] * set.sigma_correlated_arcsec[a]);
    }
    set.start_utc = iso(g.set_start_mjd2000[k]);
    set.end_utc = iso(k + 1 < L.sets ? g.set_start_mjd2000[k + 1] : g.to_mjd2000);
    r.sets.push_back(set);
  }
  for (int a = 0; a < 3; ++a) {
    r.euler_deg[a] = wval[a] / wsum[a];
    r.sigma_arcsec[a] = 1.0 / std::sqrt(wsum[a]);
    r.sigma_correlated_arcsec[a] = 1.0 / std::sqrt(fsum[a]);
  }
  for (const auto& e : g.start_euler_rad) r.start_euler_deg.push_back({e[0] / kDeg, e[1] / kDeg, e[2] / kDeg});
}

// Spectra at the Earth's surface next to the reference models, and the degree correlation.
void add_spectra(const InversionConfig& c, const GatheredData& g, const std::vector<double>& gh, Report& r) {
  const auto rn = geomag::lowes_mauersberger(gh, c.internal_degree, geomag::kReferenceRadiusKm);
  std::map<std::string, std::vector<double>> ref_rn;
  std::map<std::string, int> ref_nmax;
  for (const auto& [label, files] : c.reference_models) {
    const geomag::FieldModel m = geomag::FieldModel::load(files);
    geomag::EvalOptions eo;
    eo.nmax = c.internal_degree;
    eo.extrapolate = true;
    auto cf = m.coefficients(geomag::Source::internal, g.epoch_mjd2000, eo);
    const int nm = std::min(c.internal_degree, m.nmax(geomag::Source::internal));
    cf.resize(geomag::coefficient_count(c.internal_degree), 0.0);
    ref_rn[label] = geomag::lowes_mauersberger(cf, nm, geomag::kReferenceRadiusKm);
    ref_nmax[label] = nm;
    r.degree_correlation[label] = geomag::degree_correlation(gh, cf, nm);
  }
  for (int n = 1; n <= c.internal_degree; ++n) {
    SpectrumRow row;
    row.n = n;
    row.r_n = rn[n - 1];
    for (const auto& [label, v] : ref_rn) {
      if (n > ref_nmax[label]) continue;
      row.r_n_reference[label] = v[n - 1];
      row.correlation[label] = r.degree_correlation[label][n - 1];
    }
    r.spectrum.push_back(row);
  }
}

}  // namespace

Report run(const InversionConfig& c) {
  GatheredData g = gather(c);
  SolverOptions so = c.solver;
  so.euler_sets = static_cast<int>(g.start_euler_rad.size());
  Start st;
  if (c.start_field == "model") st.internal = g.start_internal;
  st.euler_rad = g.start_euler_rad;
  const Solution s = solve(g.obs, so, st);
  const Layout& L = s.layout;

  Report r;
  r.name = c.name;
  r.converged = s.converged;
  r.iterations = s.iterations;
  r.n_values = s.n_data;
  r.n_parameters = L.size();
  r.n_downweighted = s.n_downweighted;
  r.class_sigma = s.class_sigma;
  r.correlation_time = s.correlation_time;
  r.misfit_scale = s.misfit_scale;
  r.misfit_history = s.misfit_history;
  r.condition = s.condition;
  r.epoch_mjd2000 = g.epoch_mjd2000;
  r.epoch_decimal_year = time::decimal_year_365_25_from_mjd2000(g.epoch_mjd2000);
  r.period_start = c.start;
  r.period_end = c.end;
  if (!g.obs.empty()) {
    const auto [lo, hi] = std::minmax_element(g.obs.begin(), g.obs.end(),
                                              [](const auto& x, const auto& y) { return x.mjd2000 < y.mjd2000; });
    r.data_first = time::TaiTime::from_mjd2000_utc(lo->mjd2000).iso_utc(0).substr(0, 10);
    r.data_last = time::TaiTime::from_mjd2000_utc(hi->mjd2000).iso_utc(0).substr(0, 10);
  }
  r.internal_degree = c.internal_degree;
  r.external_degree = c.external_degree;
  r.q1_induction = c.q1_induction;
  r.mss1 = g.mss1;
  r.swarm = g.swarm;
  r.warnings = g.warnings;
  add_misfit(c, g, s, r);
  add_angles(g, s, r);
  const std::vector<double> gh(s.parameters.data(), s.parameters.data() + L.ni);
  add_spectra(c, g, gh, r);
  auto coefficients = [&](int from, int count) {
    std::vector<Coefficient> v;
    for (int i = from; i < from + count; ++i) v.push_back({parameter_name(L, i), s.parameters[i], s.sigma[i], s.sigma_correlated[i]});
    return v;
  };
  r.external = coefficients(L.external_at(), L.ne);
  r.dst = coefficients(L.dst_at(), L.nd);
  if (!s.converged) {
    r.warnings.push_back("the fit did not converge in " + std::to_string(s.iterations) +
                         " iterations: no model file is written, and the numbers are those of the last iteration");
  }
  write_outputs(c, g, s, gh, r);
  return r;
}

}  // namespace fgmcal::invert
