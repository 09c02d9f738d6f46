#include "fgmcal/invert/run.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include "fgmcal/auxdata/indices.hpp"
#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/auxdata/swarm.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/config/section.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/euler/euler.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/geomag/io.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::invert {

namespace fs = std::filesystem;
using nlohmann::json;
using config::ConfigError;
using config::Section;

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr double kArcsecPerRad = 180.0 * 3600.0 / 3.14159265358979323846;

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

euler::Selection selection_of(const SelectionConfig& s) {
  euler::Selection e;
  e.kp_max = s.kp_max;
  e.kp_strict = false;
  e.dst_abs_max_nT = s.dst_abs_max_nT;
  e.dst_inclusive = true;
  e.ddst_dt_abs_max_nT_per_h = s.ddst_dt_abs_max_nT_per_h;
  e.imf_by_abs_max_nT = s.imf_by_abs_max_nT;
  e.mlt_window_h = s.mlt_window_h;
  return e;
}

std::vector<std::string> csv_files(const std::vector<std::string>& paths) {
  std::vector<std::string> out;
  for (const auto& p : paths) {
    if (fs::is_directory(p)) {
      std::vector<std::string> in;
      for (const auto& e : fs::directory_iterator(p))
        if (e.is_regular_file() && e.path().extension() == ".csv") in.push_back(e.path().string());
      std::sort(in.begin(), in.end());
      out.insert(out.end(), in.begin(), in.end());
    } else if (fs::exists(p)) {
      out.push_back(p);
    } else {
      throw std::runtime_error(p + ": no such Swarm file or folder");
    }
  }
  return out;
}

}  // namespace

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
    j = json::parse(in);
  } catch (const json::parse_error& e) {
    throw ConfigError(path + ": not valid JSON: " + e.what());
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

GatheredData gather(const InversionConfig& c) {
  GatheredData g;
  g.from_mjd2000 = parse_date(c.start, "period.start");
  g.to_mjd2000 = parse_date(c.end, "period.end");
  g.epoch_mjd2000 = 0.5 * (g.from_mjd2000 + g.to_mjd2000);
  const int sets = c.euler_segment_days > 0 ? static_cast<int>(std::ceil((g.to_mjd2000 - g.from_mjd2000) / c.euler_segment_days - 1e-9)) : 1;
  for (int s = 0; s < sets; ++s) g.set_start_mjd2000.push_back(g.from_mjd2000 + s * c.euler_segment_days);
  auto set_of = [&](double mjd) {
    if (sets == 1) return 0;
    return std::clamp(static_cast<int>(std::floor((mjd - g.from_mjd2000) / c.euler_segment_days)), 0, sets - 1);
  };

  auxdata::GeomagneticIndices idx;
  for (const auto& r : idx.add_folder(c.indices))
    for (const auto& p : r.problems) g.warnings.push_back(p);
  const auxdata::Preflight pre = auxdata::Preflight::read(c.preflight);
  const geomag::FieldModel start = geomag::FieldModel::load(c.start_model);
  {
    geomag::EvalOptions eo;
    eo.nmax = c.internal_degree;
    eo.extrapolate = true;
    g.start_internal = start.coefficients(geomag::Source::internal, g.epoch_mjd2000, eo);
  }
  const euler::Selection sel = selection_of(c.selection);

  // ---- MSS-1, one UTC day at a time as the packets stream in (memory: about a day of
  // telemetry): scalar calibration of the day, geometry with decimation, selection.
  json mss;
  std::vector<std::vector<Eigen::Vector3d>> wa(sets), wb(sets);
  {
    euler::GeometryOptions go;
    go.min_spacing_s = c.selection.min_spacing_s;
    go.model_nmax = start.nmax(geomag::Source::internal);
    euler::GeometryStats st;
    std::map<std::string, std::size_t> rejected;
    std::size_t lat_cut = 0, used = 0, days_fitted = 0, usable_days = 0, late = 0;
    const double lo = dataset::day_start_tai(g.from_mjd2000), hi = dataset::day_start_tai(g.to_mjd2000);
    constexpr double kMargin = 300.0;  // [s] kept across a day boundary (interpolation, late packets)
    dataset::Dataset d;
    double next_day = std::floor(g.from_mjd2000), horizon = lo, latest = -1e300;
    auto process_day = [&](double day) {
      const double t0 = dataset::day_start_tai(day), t1 = dataset::day_start_tai(day + 1.0);
      d.sort();
      if (dataset::lower_index(d.fgm, t0) != dataset::lower_index(d.fgm, t1)) {
        const calib::DayResult dr = calib::calibrate_day(d, pre, {}, day);
        ++days_fitted;
        if (dr.fit.usable) {
          ++usable_days;
          const euler::ScalarByDay scalar{{static_cast<long>(std::floor(day)), dr.fit.parameters}};
          euler::GeometryStats ds;
          auto samples = euler::build_samples(d, scalar, pre, start, idx, t0, t1, go, ds);
          st += ds;
          for (const auto& [k, v] : euler::apply_selection(samples, sel)) rejected[k] += v;
          for (const auto& s : samples) {
            if (s.flags != 0) continue;
            const frames::Spherical sp = frames::spherical_from_cartesian(s.r_itrf_m);
            if (std::abs(90.0 - sp.theta / kDeg) > c.selection.mss1_abs_lat_max_deg) {
              ++lat_cut;
              continue;
            }
            Observation ob;
            ob.kind = Kind::mss1_vector;
            ob.mjd2000 = s.mjd2000;
            ob.r_km = sp.r / 1000.0;
            ob.theta = sp.theta;
            ob.phi = sp.phi;
            ob.dst = s.dst;
            ob.value = s.b_fgm;
            ob.nec_from_asc = frames::dcm_nec_from_itrf(sp) * s.dcm_asc_itrf.transpose();
            ob.segment = set_of(s.mjd2000);
            wa[ob.segment].push_back(s.dcm_asc_itrf * s.b_model_itrf);
            wb[ob.segment].push_back(s.b_fgm);
            g.obs.push_back(ob);
            ++used;
          }
        } else {
          g.warnings.push_back(dr.date + ": no usable scalar calibration (" + dr.fit.reason + "); the day's FGM data are not used");
        }
      }
      // Keep only the end of the day for the next one.
      auto prune = [&](auto& v) { v.erase(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(dataset::lower_index(v, t1 - kMargin))); };
      prune(d.fgm);
      prune(d.cdsm);
      prune(d.asc);
      prune(d.gps);
      prune(d.vfm);
      prune(d.hk);
      horizon = t1;
    };
    telemetry::PacketReader reader({}, [&](const telemetry::Packet& p) {
      const double t = static_cast<double>(p.time.coarse) + p.time.fine / 65536.0;
      if (t < lo || t >= hi) return;
      if (t < horizon - kMargin) {
        ++late;  // a day already processed
        return;
      }
      d.add(p);
      latest = std::max(latest, t);
    });
    auto drain = [&](bool all) {
      while (next_day < std::floor(g.to_mjd2000) + 0.5 &&
             (all || latest > dataset::day_start_tai(next_day + 1.0) + kMargin)) {
        process_day(next_day);
        next_day += 1.0;
      }
    };
    telemetry::read_paths(c.telemetry, reader, [&] { drain(false); });
    drain(true);
    if (late > 0) {
      g.warnings.push_back(std::to_string(late) + " packets arrived after their day had been processed (telemetry files out of time order) and were not used");
    }
    mss = {{"fgm_samples", st.fgm},   {"decimated", st.decimated}, {"built", st.built},
           {"no_scalar", st.no_scalar}, {"no_attitude", st.no_attitude}, {"no_position", st.no_position},
           {"rejected", rejected},    {"latitude_cut", lat_cut},   {"used", used},
           {"scalar_days", days_fitted}, {"scalar_days_usable", usable_days}, {"late_packets", late},
           {"packets_rejected_by_reader", reader.stats().rejected.total()}};
  }
  for (int s = 0; s < sets; ++s) {
    if (wa[s].size() < 3) {
      throw std::runtime_error("Euler-angle set " + std::to_string(s) + " (from " +
                               time::TaiTime::from_mjd2000_utc(g.set_start_mjd2000[s]).iso_utc(0) +
                               ") has no selected MSS-1 data");
    }
    g.start_euler_rad.push_back(rotation::euler323_from_dcm(euler::wahba(wa[s], wb[s])));
  }

  // ---- Swarm: period, decimation per spacecraft, geometry, selection.
  json sw;
  {
    std::vector<auxdata::SwarmRecord> recs;
    std::size_t read = 0;
    for (const auto& f : csv_files(c.swarm)) {
      auto r = auxdata::read_vires_csv(f);
      read += r.size();
      for (auto& x : r)
        if (x.mjd2000 >= g.from_mjd2000 && x.mjd2000 < g.to_mjd2000) recs.push_back(std::move(x));
    }
    std::stable_sort(recs.begin(), recs.end(), [](const auto& a, const auto& b) {
      return a.spacecraft != b.spacecraft ? a.spacecraft < b.spacecraft : a.mjd2000 < b.mjd2000;
    });
    const std::size_t in_period = recs.size();
    std::vector<auxdata::SwarmRecord> kept;
    for (const auto& r : recs) {
      if (!kept.empty() && kept.back().spacecraft == r.spacecraft &&
          (r.mjd2000 - kept.back().mjd2000) * 86400.0 < c.selection.min_spacing_s - 1e-3)
        continue;
      kept.push_back(r);
    }
    // Dipole of the starting model (MLT, magnetic latitude), as for MSS-1.
    const auto c0 = start.coefficients(geomag::Source::internal, g.from_mjd2000, {1, 1, true});
    const Eigen::Vector3d dipole = frames::dipole_axis(c0[0], c0[1], c0[2]);
    frames::CrfToItrf c2t;
    frames::SunDirection sun;
    std::vector<euler::VectorSample> vs(kept.size());
    for (std::size_t i = 0; i < kept.size(); ++i) {
      const auto& r = kept[i];
      const time::TaiTime t = time::TaiTime::from_mjd2000_utc(r.mjd2000);
      const frames::Spherical sp{r.radius_m, (90.0 - r.latitude_deg) * kDeg, r.longitude_deg * kDeg};
      const Eigen::Vector3d x = frames::cartesian_from_spherical(sp);
      const Eigen::Vector3d s_itrf = c2t(t) * sun(t);
      auto& v = vs[i];
      v.mjd2000 = r.mjd2000;
      v.r_itrf_m = x;
      v.mlt_h = frames::magnetic_local_time_h(x, s_itrf, dipole);
      v.mlat_deg = frames::dipole_latitude(x, dipole) / kDeg;
      v.kp = idx.kp(r.mjd2000);
      v.dst = idx.dst(r.mjd2000);
      v.ddst_dt = idx.ddst_dt(r.mjd2000);
      v.imf_by = idx.imf_by(r.mjd2000);
    }
    const auto rejected = euler::apply_selection(vs, sel);
    std::size_t nvec = 0, nsca = 0, invalid = 0;
    for (std::size_t i = 0; i < kept.size(); ++i) {
      if (vs[i].flags != 0) continue;
      const auto& r = kept[i];
      Observation ob;
      ob.mjd2000 = r.mjd2000;
      ob.r_km = r.radius_m / 1000.0;
      ob.theta = (90.0 - r.latitude_deg) * kDeg;
      ob.phi = r.longitude_deg * kDeg;
      ob.dst = vs[i].dst;
      bool any = false;
      const bool finite_b = std::isfinite(r.b_nec_nT[0]) && std::isfinite(r.b_nec_nT[1]) && std::isfinite(r.b_nec_nT[2]);
      if (std::abs(r.latitude_deg) >= c.selection.swarm_vector_abs_lat_min_deg && finite_b) {
        ob.kind = Kind::swarm_vector;
        ob.value = Eigen::Vector3d(r.b_nec_nT[0], r.b_nec_nT[1], r.b_nec_nT[2]);
        g.obs.push_back(ob);
        ++nvec;
        any = true;
      }
      if (std::abs(vs[i].mlat_deg) >= c.selection.swarm_scalar_abs_mlat_min_deg && std::isfinite(r.f_nT)) {
        ob.kind = Kind::swarm_scalar;
        ob.value = Eigen::Vector3d(r.f_nT, 0.0, 0.0);
        g.obs.push_back(ob);
        ++nsca;
        any = true;
      }
      if (!any && !finite_b && !std::isfinite(r.f_nT)) ++invalid;
    }
    sw = {{"records_read", read}, {"in_period", in_period}, {"decimated", in_period - kept.size()},
          {"rejected", rejected}, {"vector_used", nvec}, {"scalar_used", nsca}, {"no_value", invalid}};
  }
  g.report = {{"MSS-1", mss}, {"Swarm", sw}};
  return g;
}

namespace {

struct Stats {
  std::size_t n = 0;
  double sum = 0, sum2 = 0;
  std::vector<std::size_t> hist;
  std::size_t below = 0, above = 0;
};

json stats_json(const Stats& s, double bin, double half) {
  json j;
  const double n = static_cast<double>(s.n);
  j["n"] = s.n;
  j["mean"] = s.n ? s.sum / n : 0.0;
  j["rms"] = s.n ? std::sqrt(s.sum2 / n) : 0.0;
  j["std"] = s.n > 1 ? std::sqrt(std::max(0.0, (s.sum2 - s.sum * s.sum / n) / (n - 1))) : 0.0;
  j["histogram"] = {{"bin_min_nT", -half}, {"bin_width_nT", bin}, {"counts", s.hist}, {"below", s.below}, {"above", s.above}};
  return j;
}

}  // namespace

json run(const InversionConfig& c) {
  GatheredData g = gather(c);
  SolverOptions so = c.solver;
  so.euler_sets = static_cast<int>(g.start_euler_rad.size());
  Start st;
  if (c.start_field == "model") st.internal = g.start_internal;
  st.euler_rad = g.start_euler_rad;
  const Solution s = solve(g.obs, so, st);
  const Layout& L = s.layout;

  fs::create_directories(c.output);
  // ---- The internal model as SHC.
  std::vector<double> gh(s.parameters.data(), s.parameters.data() + L.ni);
  const double epoch_year = time::decimal_year_365_25_from_mjd2000(g.epoch_mjd2000);
  const std::string shc = (fs::path(c.output) / "model.shc").string();
  {
    char head[512];
    std::snprintf(head, sizeof head,
                  "%s: internal field of the joint inversion (fgmcal invert)\n"
                  "data %s to %s (end exclusive), epoch %.6f (2000 + MJD2000/365.25)\n"
                  "internal degree %d, external degree %d, Dst terms with Q1 = %.3f; Schmidt semi-normalised, a = 6371.2 km",
                  c.name.c_str(), c.start.c_str(), c.end.c_str(), epoch_year, c.internal_degree, c.external_degree,
                  c.q1_induction);
    geomag::write_shc(shc, gh, 1, c.internal_degree, epoch_year, head);
  }

  // ---- Misfit statistics per satellite and component (B_r = −C, B_θ = −N, B_φ = E).
  const double bin = c.histogram_bin_nT, half = c.histogram_half_range_nT;
  const int nbins = static_cast<int>(std::lround(2 * half / bin));
  std::map<std::string, Stats> stats;
  auto add = [&](const std::string& key, double v) {
    auto& x = stats[key];
    if (x.hist.empty()) x.hist.assign(nbins, 0);
    ++x.n;
    x.sum += v;
    x.sum2 += v * v;
    const auto b = static_cast<long>(std::floor((v + half) / bin));
    if (b < 0) ++x.below;
    else if (b >= nbins) ++x.above;
    else ++x.hist[b];
  };
  std::size_t n_mss = 0, n_vec = 0, n_sca = 0;
  const std::string csv = (fs::path(c.output) / "residuals.csv").string();
  std::ofstream rc(csv);
  rc << "kind,mjd2000,latitude_deg,longitude_deg,radius_km,res_N_or_F_nT,res_E_nT,res_C_nT\n";
  for (std::size_t i = 0; i < g.obs.size(); ++i) {
    const auto& ob = g.obs[i];
    const auto& r = s.residuals[i];
    const char* kind = ob.kind == Kind::mss1_vector ? "MSS-1" : ob.kind == Kind::swarm_vector ? "Swarm" : "Swarm_F";
    char line[256];
    std::snprintf(line, sizeof line, "%s,%.8f,%.5f,%.5f,%.4f,%.4f,%.4f,%.4f\n", kind, ob.mjd2000, 90.0 - ob.theta / kDeg,
                  ob.phi / kDeg, ob.r_km, r[0], r[1], r[2]);
    rc << line;
    if (ob.kind == Kind::swarm_scalar) {
      add("Swarm/F_polar", r[0]);
      ++n_sca;
      continue;
    }
    const std::string sat = ob.kind == Kind::mss1_vector ? "MSS-1" : "Swarm";
    (ob.kind == Kind::mss1_vector ? n_mss : n_vec)++;
    add(sat + "/B_r", -r[2]);
    add(sat + "/B_theta", -r[0]);
    add(sat + "/B_phi", r[1]);
  }
  if (!rc) throw std::runtime_error(csv + ": write failed");
  json misfit = {{"Swarm", json::object()}, {"MSS-1", json::object()}};
  for (const char* k : {"Swarm/F_polar", "Swarm/B_r", "Swarm/B_theta", "Swarm/B_phi", "MSS-1/B_r", "MSS-1/B_theta", "MSS-1/B_phi"}) {
    const std::string key(k);
    const auto slash = key.find('/');
    misfit[key.substr(0, slash)][key.substr(slash + 1)] = stats_json(stats[key], bin, half);
  }

  // ---- Angles (one set, or per segment with their inverse-variance mean).
  json sets = json::array();
  std::array<double, 3> wsum{}, wval{}, fsum{};
  for (int k = 0; k < L.sets; ++k) {
    std::array<double, 3> e{}, sg{}, sf{};
    for (int a = 0; a < 3; ++a) {
      e[a] = s.parameters[L.euler_at(k) + a];
      sg[a] = s.sigma[L.euler_at(k) + a] * kArcsecPerRad;
      sf[a] = s.sigma_correlated[L.euler_at(k) + a] * kArcsecPerRad;
    }
    const auto canon = rotation::euler323_from_dcm(rotation::dcm_from_euler323(e));
    std::array<double, 3> deg{};
    for (int a = 0; a < 3; ++a) {
      deg[a] = canon[a] / kDeg;
      const double w = 1.0 / std::max(1e-12, sg[a] * sg[a]);
      wsum[a] += w;
      wval[a] += w * deg[a];
      fsum[a] += 1.0 / std::max(1e-24, sf[a] * sf[a]);
    }
    const double end = k + 1 < L.sets ? g.set_start_mjd2000[k + 1] : g.to_mjd2000;
    sets.push_back({{"start_utc", time::TaiTime::from_mjd2000_utc(g.set_start_mjd2000[k]).iso_utc(0)},
                    {"end_utc", time::TaiTime::from_mjd2000_utc(end).iso_utc(0)},
                    {"euler_deg", deg},
                    {"sigma_arcsec", sg},
                    {"sigma_correlated_arcsec", sf}});
  }
  std::array<double, 3> euler_deg{}, sigma_arcsec{}, sigma_correlated{};
  for (int a = 0; a < 3; ++a) {
    euler_deg[a] = wval[a] / wsum[a];
    sigma_arcsec[a] = 1.0 / std::sqrt(wsum[a]);
    sigma_correlated[a] = 1.0 / std::sqrt(fsum[a]);
  }

  // ---- Spectra at the Earth's surface next to the reference models, degree correlation.
  json spectrum = json::array();
  const auto rn = geomag::lowes_mauersberger(gh, c.internal_degree, geomag::kReferenceRadiusKm);
  std::map<std::string, std::vector<double>> ref_rn, ref_gh;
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
    ref_gh[label] = cf;
    ref_nmax[label] = nm;
  }
  json correlation = json::object();
  for (const auto& [label, cf] : ref_gh) {
    const auto rho = geomag::degree_correlation(gh, cf, ref_nmax[label]);
    correlation[label] = rho;
  }
  for (int n = 1; n <= c.internal_degree; ++n) {
    json row = {{"n", n}, {"R_n", rn[n - 1]}};
    for (const auto& [label, v] : ref_rn) row["R_n_" + label] = n <= ref_nmax[label] ? json(v[n - 1]) : json(nullptr);
    for (const auto& [label, v] : ref_gh) {
      if (n <= ref_nmax[label]) row["rho_" + label] = correlation[label][n - 1];
    }
    spectrum.push_back(row);
  }

  // ---- External and Dst-driven coefficients, all parameters with σ.
  json external = json::array(), dst = json::array();
  for (int k = 0; k < L.ne; ++k)
    external.push_back({{"name", parameter_name(L, L.external_at() + k)}, {"value_nT", s.parameters[L.external_at() + k]},
                        {"sigma_nT", s.sigma[L.external_at() + k]},
                        {"sigma_correlated_nT", s.sigma_correlated[L.external_at() + k]}});
  for (int k = 0; k < L.nd; ++k)
    dst.push_back({{"name", parameter_name(L, L.dst_at() + k)}, {"value", s.parameters[L.dst_at() + k]},
                   {"sigma", s.sigma[L.dst_at() + k]}, {"sigma_correlated", s.sigma_correlated[L.dst_at() + k]}});
  {
    std::ofstream pc((fs::path(c.output) / "parameters.csv").string());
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
  }
  json class_sigma = json::object();
  json tau = json::object();
  for (int k = 0; k < kClassCount; ++k) {
    class_sigma[class_name(k)] = s.class_sigma[k];
    tau[class_name(k)] = s.correlation_time[k];
  }

  json out;
  out["name"] = c.name;
  out["converged"] = s.converged;
  out["iterations"] = s.iterations;
  out["euler_deg"] = euler_deg;
  out["sigma_arcsec"] = sigma_arcsec;
  out["sigma_correlated_arcsec"] = sigma_correlated;
  out["euler_sets"] = sets;
  out["start_euler_deg"] = json::array();
  for (const auto& e : g.start_euler_rad) out["start_euler_deg"].push_back({e[0] / kDeg, e[1] / kDeg, e[2] / kDeg});
  out["n_data"] = {{"mss1_vector", n_mss}, {"swarm_vector", n_vec}, {"swarm_scalar", n_sca},
                   {"values", s.n_data}, {"parameters", L.size()}, {"downweighted", s.n_downweighted}};
  out["misfit"] = misfit;
  out["robust_sigma_nT"] = class_sigma;
  out["correlation_time_samples"] = tau;
  out["misfit_scale"] = s.misfit_scale;
  out["misfit_history"] = s.misfit_history;
  out["condition_number"] = s.condition;
  out["shc_file"] = shc;
  out["residuals_file"] = csv;
  out["parameters_file"] = (fs::path(c.output) / "parameters.csv").string();
  out["epoch"] = {{"mjd2000", g.epoch_mjd2000}, {"decimal_year", epoch_year},
                  {"utc", time::TaiTime::from_mjd2000_utc(g.epoch_mjd2000).iso_utc(0)}};
  out["period"] = {{"start", c.start}, {"end", c.end}};
  out["degrees"] = {{"internal", c.internal_degree}, {"external", c.external_degree}};
  out["q1_induction"] = c.q1_induction;
  out["external_nT"] = external;
  out["dst_coefficients"] = dst;
  out["spectrum"] = spectrum;
  out["degree_correlation"] = correlation;
  out["selection"] = g.report;
  out["warnings"] = g.warnings;
  // Tables for figures: the spectra (Figure 7) and the residual histograms (Figure 6).
  {
    std::ofstream sc((fs::path(c.output) / "spectrum.csv").string());
    sc << "n,R_n_nT2";
    for (const auto& [label, v] : ref_rn) sc << ",R_n_" << label << "_nT2";
    for (const auto& [label, v] : ref_gh) sc << ",rho_" << label;
    sc << "\n";
    for (int n = 1; n <= c.internal_degree; ++n) {
      char b[64];
      std::snprintf(b, sizeof b, "%d,%.8g", n, rn[n - 1]);
      sc << b;
      for (const auto& [label, v] : ref_rn) {
        std::snprintf(b, sizeof b, ",%.8g", v[n - 1]);
        sc << (n <= ref_nmax[label] ? std::string(b) : std::string(","));
      }
      for (const auto& [label, v] : ref_gh) {
        std::snprintf(b, sizeof b, ",%.10f", n <= ref_nmax[label] ? correlation[label][n - 1].get<double>() : 0.0);
        sc << (n <= ref_nmax[label] ? std::string(b) : std::string(","));
      }
      sc << "\n";
    }
    std::ofstream hc((fs::path(c.output) / "histograms.csv").string());
    hc << "data,component,bin_from_nT,bin_to_nT,count\n";
    for (const auto& [sat, comps] : misfit.items()) {
      for (const auto& [comp, st] : comps.items()) {
        const auto& h = st["histogram"];
        const auto& counts = h["counts"];
        for (std::size_t k = 0; k < counts.size(); ++k) {
          char b[160];
          std::snprintf(b, sizeof b, "%s,%s,%.4f,%.4f,%zu\n", sat.c_str(), comp.c_str(), -half + k * bin, -half + (k + 1) * bin,
                        counts[k].get<std::size_t>());
          hc << b;
        }
      }
    }
  }
  out["spectrum_file"] = (fs::path(c.output) / "spectrum.csv").string();
  out["histograms_file"] = (fs::path(c.output) / "histograms.csv").string();
  std::ofstream((fs::path(c.output) / "result.json").string()) << out.dump(1) << "\n";
  return out;
}

}  // namespace fgmcal::invert
