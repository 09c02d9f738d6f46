// Data gathering of the joint inversion (see gather.hpp).
#include "fgmcal/invert/gather.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "fgmcal/auxdata/indices.hpp"
#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/auxdata/swarm.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::invert {

namespace fs = std::filesystem;
using frames::kDegToRad;
constexpr double kDeg = kDegToRad;

namespace {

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

// MSS-1, one UTC day at a time as the packets stream in (memory: about a day of
// telemetry): scalar calibration of the day, geometry with decimation, selection,
// the latitude cut; then the closed-form angles of each set.
void gather_mss1(const InversionConfig& c, const auxdata::Preflight& pre, const geomag::FieldModel& start,
                 const auxdata::GeomagneticIndices& idx, const euler::Selection& sel, GatheredData& g) {
  const int sets = static_cast<int>(g.set_start_mjd2000.size());
  auto set_of = [&](double mjd) {
    if (sets == 1) return 0;
    return std::clamp(static_cast<int>(std::floor((mjd - g.from_mjd2000) / c.euler_segment_days)), 0, sets - 1);
  };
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
    g.mss1 = {st, rejected, lat_cut, used, days_fitted, usable_days, late, reader.stats().rejected.total()};
  }
  for (int s = 0; s < sets; ++s) {
    if (wa[s].size() < 3) {
      throw std::runtime_error("Euler-angle set " + std::to_string(s) + " (from " +
                               time::TaiTime::from_mjd2000_utc(g.set_start_mjd2000[s]).iso_utc(0) +
                               ") has no selected MSS-1 data");
    }
    g.start_euler_rad.push_back(rotation::euler323_from_dcm(euler::wahba(wa[s], wb[s])));
  }

}

// Swarm: period, decimation per spacecraft, geometry, selection; vector data at high
// latitude, scalar data at high dipole latitude.
void gather_swarm(const InversionConfig& c, const geomag::FieldModel& start, const auxdata::GeomagneticIndices& idx,
                  const euler::Selection& sel, GatheredData& g) {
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
    g.swarm = {read, in_period, in_period - kept.size(), rejected, nvec, nsca, invalid};
  }
}


}  // namespace

GatheredData gather(const InversionConfig& c) {
  GatheredData g;
  g.from_mjd2000 = c.from_mjd2000();
  g.to_mjd2000 = c.to_mjd2000();
  g.epoch_mjd2000 = 0.5 * (g.from_mjd2000 + g.to_mjd2000);
  const int sets = c.euler_segment_days > 0 ? static_cast<int>(std::ceil((g.to_mjd2000 - g.from_mjd2000) / c.euler_segment_days - 1e-9)) : 1;
  for (int s = 0; s < sets; ++s) g.set_start_mjd2000.push_back(g.from_mjd2000 + s * c.euler_segment_days);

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
  gather_mss1(c, pre, start, idx, sel, g);
  gather_swarm(c, start, idx, sel, g);
  return g;
}


}  // namespace fgmcal::invert
