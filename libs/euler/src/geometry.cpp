// The geometry chain: calibrated FGM samples with attitude, position, model
// field, indices and the quantities the selection needs.
#include <Eigen/Geometry>
#include <algorithm>
#include <climits>
#include <cmath>
#include <optional>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/memory.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/euler/day_geometry.hpp"
#include "fgmcal/euler/euler.hpp"

namespace fgmcal::euler {
std::vector<VectorSample> build_samples(const dataset::Dataset& d, const ScalarByDay& scalar,
                                        const auxdata::Preflight& pre, const geomag::FieldModel& model,
                                        const auxdata::GeomagneticIndices& idx, double t_from, double t_to,
                                        const GeometryOptions& o, GeometryStats& st) {
  std::vector<VectorSample> out;
  // At most one sample per FGM sample of the period: sized once (a 1 Hz day: 23 MB).
  memory::reserve(out, dataset::lower_index(d.fgm, t_to) - dataset::lower_index(d.fgm, t_from));
  const double att_gap = o.max_attitude_gap_s > 0 ? o.max_attitude_gap_s : 1.5 * dataset::cadence(d.asc);
  const double pos_gap = o.max_position_gap_s > 0 ? o.max_position_gap_s : 1.5 * dataset::cadence(d.gps);
  const double hk_age = 1.5 * dataset::cadence(d.hk);
  std::size_t iv = dataset::lower_index(d.vfm, t_from - 60.0), ih = dataset::lower_index(d.hk, t_from - 60.0);
  long cached_day = LONG_MIN;
  const calib::ScalarParameters* sp = nullptr;
  // Centred dipole of the reference model (for MLT and magnetic latitude) at the start of the period.
  Vec3 dipole = Vec3::UnitZ();
  const std::size_t first = dataset::lower_index(d.fgm, t_from);
  if (first < d.fgm.size()) {
    const auto w0 = static_cast<std::int64_t>(std::floor(d.fgm[first].t));
    const double m0 = time::TaiTime::from_seconds(w0).mjd2000_utc();
    geomag::EvalOptions lenient;
    lenient.extrapolate = true;
    const auto c = model.coefficients(geomag::Source::internal, m0, lenient);
    if (c.size() >= 3) dipole = frames::dipole_axis(c[0], c[1], c[2]);
  }
  const time::Mjd2000Of mjd2000_of(t_from, t_to);
  // The geometry rows of each UTC day in the period, with that day's δ: from the day cache
  // when the period is one whole day and a cache file is given, else computed in memory.
  std::optional<DayGeometry> geo;
  std::optional<DayGeometry::Cursor> cur;
  std::size_t day_out0 = 0;  // the day's first sample in out
  auto close_day = [&] {
    if (!geo) return;
    if (geo->spec().sparse && out.size() > day_out0) {
      // Rows without the model field: synthesised exactly at the samples kept, all at once.
      std::vector<geomag::FieldPoint> pts;
      std::vector<double> ts;
      pts.reserve(out.size() - day_out0);
      ts.reserve(out.size() - day_out0);
      for (std::size_t j = day_out0; j < out.size(); ++j) {
        const frames::Spherical p = frames::spherical_from_cartesian(out[j].r_itrf_m);
        pts.push_back({out[j].mjd2000, p.r / 1000.0, p.theta, p.phi});
        ts.push_back(out[j].t);
      }
      std::vector<std::array<double, 3>> bm(pts.size());
      geomag::EvalOptions eo;
      eo.nmax = o.model_nmax;
      model.evaluate_along_track(pts, ts, bm, 0.0, eo);  // node spacing 0: exact at every point
      for (std::size_t j = day_out0; j < out.size(); ++j)
        out[j].b_model_itrf = Vec3(bm[j - day_out0][0], bm[j - day_out0][1], bm[j - day_out0][2]);
    }
    if (geo->cached()) {
      ++st.cache_read;
    } else if (!geo->key().empty()) {
      const std::string why = geo->commit();
      if (why.empty()) ++st.cache_written; else st.cache_problems.push_back(why);
    }
    cur.reset();
    geo.reset();
  };
  frames::SunDirection sun;
  bool have_prev = false;  // the previous built sample (for the equator crossings)
  double prev_z = 0.0, prev_t = 0.0;
  for (std::size_t i = first; i < d.fgm.size() && d.fgm[i].t < t_to; ++i) {
    const dataset::FgmSample& f = d.fgm[i];
    ++st.fgm;
    if (o.min_spacing_s > 0.0 && have_prev && f.t < prev_t + o.min_spacing_s - 1e-6) {  // from the last sample built
      ++st.decimated;
      continue;
    }
    const double mjd = mjd2000_of(f.t);
    const long day = static_cast<long>(std::floor(mjd));
    if (day != cached_day) {
      close_day();
      const auto it = scalar.find(day);
      sp = it == scalar.end() ? nullptr : &it->second;
      cached_day = day;
      if (sp) {
        const double d0 = dataset::day_start_tai(static_cast<double>(day)), d1 = dataset::day_start_tai(static_cast<double>(day + 1));
        const double a = std::max(t_from, d0), b = std::min(t_to, d1);
        DayGeometry::Spec g;
        g.data = &d;
        g.i0 = dataset::lower_index(d.fgm, a);
        g.i1 = dataset::lower_index(d.fgm, b);
        g.t_from = a;
        g.t_to = b;
        g.time_shift_s = sp->time_shift_s;
        g.model = &model;
        g.model_nmax = o.model_nmax;
        g.node_spacing_s = o.model_node_spacing_s;
        g.model_id = o.model_id;
        if (o.cache_file && t_from == d0 && t_to == d1) g.file = o.cache_file(dataset::utc_date(d0));
        // Decimated (e.g. the inversion's 30 s): only the rows built, the model exactly at each.
        g.sparse = o.min_spacing_s > 0.0 && g.file.empty();
        geo.emplace(std::move(g));
        cur.emplace(*geo);
        day_out0 = out.size();
      }
    }
    if (!sp) {
      ++st.no_scalar;
      continue;
    }
    const std::array<double, 5>* hk = nullptr;
    if (calib::uses_hk_coupling(*sp)) {
      while (ih + 1 < d.hk.size() && d.hk[ih + 1].t <= f.t + 1e-6) ++ih;
      if (d.hk.empty() || d.hk[ih].t > f.t + 1e-6 || f.t - d.hk[ih].t > hk_age) {
        ++st.no_scalar;
        continue;
      }
      hk = &d.hk[ih].values;
    }
    // Attitude and position at t + δ: at a sample's tag, or interpolated across a gap short enough.
    const GeometryRow& g = cur->row(i);
    if (!g.has_attitude() || g.attitude_gap_s > att_gap) {
      ++st.no_attitude;
      continue;
    }
    if (!g.has_position() || g.position_gap_s > pos_gap) {
      ++st.no_position;
      continue;
    }
    const Mat3 C = rotation::dcm_from_quaternion({g.q_crf_itrf[0], g.q_crf_itrf[1], g.q_crf_itrf[2], g.q_crf_itrf[3]});
    const Vec3 r(g.r_itrf_m[0], g.r_itrf_m[1], g.r_itrf_m[2]);
    const auto whole = static_cast<std::int64_t>(std::floor(f.t));
    const time::TaiTime te = time::TaiTime::from_seconds(whole, f.t - static_cast<double>(whole)).plus_seconds(sp->time_shift_s);
    const Vec3 sun_itrf = C * sun(te);
    VectorSample s;
    s.t = f.t;
    s.mjd2000 = mjd;
    s.b_fgm = calib::calibrated_field(*sp, pre.apply(f.f_raw_nT, f.t_sensor_degC, f.t_electronics_degC),
                        f.t_sensor_degC - pre.reference_temperature_sensor_degC, hk);
    s.dcm_asc_itrf = rotation::dcm_from_quaternion({g.q_crf_asc[0], g.q_crf_asc[1], g.q_crf_asc[2], g.q_crf_asc[3]}) * C.transpose();
    s.r_itrf_m = r;
    s.b_model_itrf = Vec3(g.b_model_itrf[0], g.b_model_itrf[1], g.b_model_itrf[2]);
    s.lt_h = frames::local_time_h(r, sun_itrf);
    s.mlt_h = frames::magnetic_local_time_h(r, sun_itrf, dipole);
    s.mlat_deg = frames::dipole_latitude(r, dipole) * frames::kRadToDeg;
    s.sza_deg = std::acos(std::clamp(r.normalized().dot(sun_itrf), -1.0, 1.0)) * frames::kRadToDeg;
    s.kp = idx.kp(mjd);
    s.dst = idx.dst(mjd);
    s.ddst_dt = idx.ddst_dt(mjd);
    s.imf_by = idx.imf_by(mjd);
    if (have_prev && prev_z < 0.0 && r.z() >= 0.0 && f.t - prev_t < 120.0) st.ascending.push_back({f.t, s.lt_h, s.mlt_h});
    have_prev = true;
    prev_z = r.z();
    prev_t = f.t;
    ++st.built;
    if (o.keep_selected) {
      s.flags = selection_flags(*o.keep_selected, s.kp, s.dst, s.ddst_dt, s.imf_by, s.mlt_h, s.mlat_deg, s.sza_deg);
      if (s.flags != 0) {
        ++st.unselected;
        for (Criterion c : {kKp, kDst, kDstRate, kImfBy, kMlt, kIndexMissing, kLatitude, kSza})
          if (s.flags & c) ++st.unselected_by[criterion_name(c)];
        continue;
      }
    }
    while (iv < d.vfm.size() && d.vfm[iv].t < f.t - 1e-6) ++iv;
    if (iv < d.vfm.size() && std::abs(d.vfm[iv].t - f.t) < 1e-6) {
      s.b_vfm = Vec3(d.vfm[iv].b_vfm_nT[0], d.vfm[iv].b_vfm_nT[1], d.vfm[iv].b_vfm_nT[2]);
    }
    out.push_back(std::move(s));
  }
  close_day();
  return out;
}

}  // namespace fgmcal::euler
