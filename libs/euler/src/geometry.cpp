// The geometry chain: calibrated FGM samples with attitude, position, model
// field, indices and the quantities the selection needs.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/memory.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/euler/euler.hpp"

namespace fgmcal::euler {
namespace {


}  // namespace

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
  frames::CrfToItrf c2t;
  frames::SunDirection sun;
  std::size_t ia = dataset::lower_index(d.asc, t_from - 60.0), ig = dataset::lower_index(d.gps, t_from - 60.0);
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
  for (std::size_t i = dataset::lower_index(d.fgm, t_from); i < d.fgm.size() && d.fgm[i].t < t_to; ++i) {
    const dataset::FgmSample& f = d.fgm[i];
    ++st.fgm;
    if (o.min_spacing_s > 0.0 && !out.empty() && f.t < out.back().t + o.min_spacing_s - 1e-6) {
      ++st.decimated;
      continue;
    }
    const auto whole = static_cast<std::int64_t>(std::floor(f.t));
    const time::TaiTime tag = time::TaiTime::from_seconds(whole, f.t - static_cast<double>(whole));
    const double mjd = mjd2000_of(f.t);
    const long day = static_cast<long>(std::floor(mjd));
    if (day != cached_day) {
      const auto it = scalar.find(day);
      sp = it == scalar.end() ? nullptr : &it->second;
      cached_day = day;
    }
    if (!sp) {
      ++st.no_scalar;
      continue;
    }
    // The FGM samples the field δ after its tag: geometry at t + δ.
    const double t = f.t + sp->time_shift_s;
    const std::array<double, 5>* hk = nullptr;
    if (calib::uses_hk_coupling(*sp)) {
      while (ih + 1 < d.hk.size() && d.hk[ih + 1].t <= f.t + 1e-6) ++ih;
      if (d.hk.empty() || d.hk[ih].t > f.t + 1e-6 || f.t - d.hk[ih].t > hk_age) {
        ++st.no_scalar;
        continue;
      }
      hk = &d.hk[ih].values;
    }
    // Attitude: the same tag, or slerp between neighbours close enough.
    while (ia + 1 < d.asc.size() && d.asc[ia + 1].t <= t + 1e-6) ++ia;
    if (d.asc.empty() || d.asc[ia].t > t + 1e-6) {
      ++st.no_attitude;
      continue;
    }
    rotation::Quaternion q{d.asc[ia].q[0], d.asc[ia].q[1], d.asc[ia].q[2], d.asc[ia].q[3]};
    if (std::abs(d.asc[ia].t - t) > 1e-6) {
      if (ia + 1 >= d.asc.size() || d.asc[ia + 1].t - d.asc[ia].t > att_gap) {
        ++st.no_attitude;
        continue;
      }
      const auto& n = d.asc[ia + 1];
      q = rotation::slerp(q, {n.q[0], n.q[1], n.q[2], n.q[3]}, (t - d.asc[ia].t) / (n.t - d.asc[ia].t));
    }
    // Position: the same tag, or cubic Hermite with the GPS velocities.
    while (ig + 1 < d.gps.size() && d.gps[ig + 1].t <= t + 1e-6) ++ig;
    if (d.gps.empty() || d.gps[ig].t > t + 1e-6) {
      ++st.no_position;
      continue;
    }
    const auto& g0 = d.gps[ig];
    Vec3 r(g0.r_itrf_m[0], g0.r_itrf_m[1], g0.r_itrf_m[2]);
    if (std::abs(g0.t - t) > 1e-6) {
      if (ig + 1 >= d.gps.size() || d.gps[ig + 1].t - g0.t > pos_gap) {
        ++st.no_position;
        continue;
      }
      const auto& g1 = d.gps[ig + 1];
      const double h = g1.t - g0.t, u = (t - g0.t) / h, u2 = u * u, u3 = u2 * u;
      const Vec3 p0(g0.r_itrf_m[0], g0.r_itrf_m[1], g0.r_itrf_m[2]), p1(g1.r_itrf_m[0], g1.r_itrf_m[1], g1.r_itrf_m[2]);
      const Vec3 v0(g0.v_itrf_m_s[0], g0.v_itrf_m_s[1], g0.v_itrf_m_s[2]), v1(g1.v_itrf_m_s[0], g1.v_itrf_m_s[1], g1.v_itrf_m_s[2]);
      r = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * h * v0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * h * v1;
    }
    const time::TaiTime te = tag.plus_seconds(sp->time_shift_s);
    const Mat3 C = c2t(te);
    VectorSample s;
    s.t = f.t;
    s.mjd2000 = mjd;
    s.b_fgm = calib::calibrated_field(*sp, pre.apply(f.f_raw_nT, f.t_sensor_degC, f.t_electronics_degC),
                        f.t_sensor_degC - pre.reference_temperature_sensor_degC, hk);
    s.dcm_asc_itrf = rotation::dcm_from_quaternion(q) * C.transpose();
    s.r_itrf_m = r;
    const Vec3 sun_itrf = C * sun(te);
    s.lt_h = frames::local_time_h(r, sun_itrf);
    s.mlt_h = frames::magnetic_local_time_h(r, sun_itrf, dipole);
    s.mlat_deg = frames::dipole_latitude(r, dipole) * frames::kRadToDeg;
    s.sza_deg = std::acos(std::clamp(r.normalized().dot(sun_itrf), -1.0, 1.0)) * frames::kRadToDeg;
    s.kp = idx.kp(mjd);
    s.dst = idx.dst(mjd);
    s.ddst_dt = idx.ddst_dt(mjd);
    s.imf_by = idx.imf_by(mjd);
    while (iv < d.vfm.size() && d.vfm[iv].t < f.t - 1e-6) ++iv;
    if (iv < d.vfm.size() && std::abs(d.vfm[iv].t - f.t) < 1e-6) {
      s.b_vfm = Vec3(d.vfm[iv].b_vfm_nT[0], d.vfm[iv].b_vfm_nT[1], d.vfm[iv].b_vfm_nT[2]);
    }
    out.push_back(std::move(s));
  }
  // Model field along the track, in blocks (the work arrays stay small beside the samples;
  // each block starts and ends on an exact node, so blocks change nothing beyond the bound).
  constexpr std::size_t kBlock = 16384;
  std::vector<geomag::FieldPoint> pts;
  std::vector<double> ts;
  std::vector<std::array<double, 3>> b;
  geomag::EvalOptions eo;
  eo.nmax = o.model_nmax;
  for (std::size_t k0 = 0; k0 < out.size(); k0 += kBlock) {
    const std::size_t m = std::min(kBlock, out.size() - k0);
    pts.resize(m);
    ts.resize(m);
    b.resize(m);
    for (std::size_t k = 0; k < m; ++k) {
      const frames::Spherical sp3 = frames::spherical_from_cartesian(out[k0 + k].r_itrf_m);
      pts[k] = {out[k0 + k].mjd2000, sp3.r / 1000.0, sp3.theta, sp3.phi};
      ts[k] = out[k0 + k].t;
    }
    model.evaluate_along_track(pts, ts, b, o.model_node_spacing_s, eo);  // Earth-fixed Cartesian: the ITRF's axes
    for (std::size_t k = 0; k < m; ++k) out[k0 + k].b_model_itrf = Vec3(b[k][0], b[k][1], b[k][2]);
  }
  st.built = out.size();
  return out;
}

}  // namespace fgmcal::euler
