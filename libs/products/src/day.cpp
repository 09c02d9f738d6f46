// The rows of a day's product and their flags (see day.hpp).
#include "fgmcal/products/day.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <thread>

#include <optional>

#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/cdf/writer.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/euler/day_geometry.hpp"
#include "fgmcal/robust/huber.hpp"

namespace fgmcal::products {
namespace {

using euler::Mat3;
using euler::Vec3;


// The segment applied at t: the one covering it, else the nearest in time.
std::size_t segment_at(const std::vector<AppliedSegment>& segs, double t, bool& covered) {
  std::size_t best = 0;
  double best_d = INFINITY;
  for (std::size_t k = 0; k < segs.size(); ++k) {
    if (segs[k].t0 <= t && t < segs[k].t1) {
      covered = true;
      return k;
    }
    const double d = t < segs[k].t0 ? segs[k].t0 - t : t - segs[k].t1;
    if (d < best_d) {
      best_d = d;
      best = k;
    }
  }
  covered = false;
  return best;
}

// The CDSM's behaviour over [t_from, t_to): its noise level from the third differences of
// regularly spaced samples (white noise σ gives var(Δ³F) = 20σ²), and the 99th percentiles
// of |F'| and of |F''| (the latter from second differences over ~30 s, where noise is small
// against the orbit's curvature), which bound what interpolating F between samples misses.
struct CdsmLevel {
  double noise_nT = 0.0, slope_nT_s = 0.0, curvature_nT_s2 = 0.0;
};

double percentile99(std::vector<double>& v) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::ptrdiff_t>(0.99 * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[static_cast<std::size_t>(k)];
}

CdsmLevel cdsm_level(const std::vector<dataset::CdsmSample>& c, double t_from, double t_to) {
  CdsmLevel out;
  const std::size_t a = dataset::lower_index(c, t_from), b = dataset::lower_index(c, t_to);
  if (b < a + 8) return out;
  const double h = dataset::cadence(c);
  const auto regular = [&](std::size_t i, std::size_t j) { return std::abs(c[j].t - c[i].t - static_cast<double>(j - i) * h) < 0.1 * h; };
  std::vector<double> d3, d1, d2;
  for (std::size_t i = a; i + 3 < b; ++i)
    if (regular(i, i + 3)) d3.push_back(c[i + 3].f_nT - 3.0 * c[i + 2].f_nT + 3.0 * c[i + 1].f_nT - c[i].f_nT);
  for (std::size_t i = a; i + 1 < b; ++i)
    if (regular(i, i + 1)) d1.push_back(std::abs(c[i + 1].f_nT - c[i].f_nT) / h);
  const std::size_t m = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(30.0 / h)));
  for (std::size_t i = a; i + 2 * m < b; i += m)
    if (regular(i, i + 2 * m))
      d2.push_back(std::abs(c[i + 2 * m].f_nT - 2.0 * c[i + m].f_nT + c[i].f_nT) / (static_cast<double>(m * m) * h * h));
  if (d3.size() >= 8) out.noise_nT = robust::mad_sigma(d3) / std::sqrt(20.0);
  out.slope_nT_s = percentile99(d1);
  out.curvature_nT_s2 = percentile99(d2);
  return out;
}

// The time shift of every row of the day, when it is one: the day's fit, or a curve (and the
// curve blended from) without a time-shift parameter (δ then 0 throughout).
std::optional<double> constant_time_shift(const AppliedScalar& s) {
  if (!s.curve) return s.parameters.time_shift_s;
  if (s.curve->options.time_shift || (s.curve_before && s.curve_before->options.time_shift)) return std::nullopt;
  return calib::ScalarParameters{}.time_shift_s;
}

// B_NEC_Model where the geometry rows had no model field (computed here): the reference model
// along the track at the tags of the rows with a position, exactly at nodes kept
// model_node_spacing_s apart and cubic between (as the Euler estimation's rows), in NEC; in
// blocks of rows, so that a 50 Hz day needs no second copy of its positions.
void fill_model_field(const DayInputs& in, DayColumns& c) {
  constexpr std::size_t kBlock = 1u << 16;
  std::vector<geomag::FieldPoint> pts;
  std::vector<double> ts;
  std::vector<std::size_t> at;
  std::vector<std::array<double, 3>> bm;
  geomag::EvalOptions eo;
  eo.nmax = in.model_nmax;
  eo.extrapolate = true;  // beyond the model's validity its linear continuation (no estimate uses it there)
  const double deg = frames::kDegToRad;
  for (std::size_t i0 = 0; i0 < c.n; i0 += kBlock) {
    pts.clear();
    ts.clear();
    at.clear();
    for (std::size_t i = i0; i < std::min(c.n, i0 + kBlock); ++i) {
      if (c.b_nec_model[3 * i] == c.b_nec_model[3 * i]) continue;  // given, or FILLVAL
      at.push_back(i);
      pts.push_back({c.mjd2000[i], c.radius_m[i] / 1000.0, (90.0 - c.latitude_deg[i]) * deg, c.longitude_deg[i] * deg});
      ts.push_back(c.mjd2000[i] * 86400.0);
    }
    if (at.empty()) continue;
    if (!in.model) throw std::invalid_argument("compute_day: no reference model for B_NEC_Model");
    bm.resize(pts.size());
    in.model->evaluate_along_track(pts, ts, bm, in.model_node_spacing_s, eo);  // Earth-fixed Cartesian
    for (std::size_t m = 0; m < at.size(); ++m) {
      frames::Spherical s;
      s.r = pts[m].r_km * 1000.0;
      s.theta = pts[m].theta;
      s.phi = pts[m].phi;
      const Vec3 b = frames::dcm_nec_from_itrf(s) * Vec3(bm[m][0], bm[m][1], bm[m][2]);
      for (int k = 0; k < 3; ++k) c.b_nec_model[3 * at[m] + k] = b[k];
    }
  }
}

}  // namespace

std::size_t AppliedEulerRule::span_at(double t) const {
  std::size_t k = 0;
  while (k + 1 < spans.size() && spans[k + 1].t0 <= t) ++k;
  return k;
}

std::shared_ptr<euler::DayGeometry> open_geometry(const DayInputs& in, double t_from, double t_to) {
  const std::optional<double> shift = constant_time_shift(in.scalar);
  if (in.geometry_file.empty() || !shift || !in.data) return nullptr;
  const dataset::Dataset& d = *in.data;
  euler::DayGeometry::Spec g;
  g.data = &d;
  g.i0 = dataset::lower_index(d.fgm, t_from);
  g.i1 = dataset::lower_index(d.fgm, t_to);
  g.t_from = t_from;
  g.t_to = t_to;
  g.time_shift_s = *shift;
  g.model = in.model;
  g.model_nmax = in.model_nmax;
  g.node_spacing_s = in.model_node_spacing_s;
  g.model_id = in.model_id;
  g.file = in.geometry_file;
  g.read_only = true;  // the Euler service writes it
  auto geo = std::make_shared<euler::DayGeometry>(std::move(g));
  return geo->cached() ? geo : nullptr;
}

DayColumns compute_day(const DayInputs& in, double t_from, double t_to) {
  const dataset::Dataset& d = *in.data;
  const calib::ScalarParameters& sp = in.scalar.parameters;
  if (in.segments.empty()) throw std::invalid_argument("compute_day: no usable Euler segment to apply");
  const std::size_t i0 = dataset::lower_index(d.fgm, t_from), i1 = dataset::lower_index(d.fgm, t_to);
  if (in.geometry) {
    const auto& g = in.geometry->spec();
    const std::optional<double> shift = constant_time_shift(in.scalar);
    if (g.data != in.data || g.i0 != i0 || g.i1 != i1 || !shift || g.time_shift_s != *shift)
      throw std::invalid_argument("compute_day: the geometry rows given are not those of this day and time shift");
  }
  DayColumns c;
  c.n = i1 - i0;
  const std::size_t n = c.n;
  for (auto* v : {&c.mjd2000, &c.epoch, &c.latitude_deg, &c.longitude_deg, &c.radius_m, &c.f_nT, &c.f_error_nT, &c.df_nT, &c.mlt_h})
    v->resize(n);
  c.b_fgm.resize(3 * n);
  c.b_nec.resize(3 * n);
  c.b_nec_model.resize(3 * n);
  c.q_nec_crf.resize(4 * n);
  c.b_error.assign(3 * n, 0.0);
  c.att_error_mdeg.assign(n, 0.0);
  c.flags_b.assign(n, 0);
  c.flags_f.assign(n, 0);
  c.flags_selection.assign(n, 0);
  c.segment.resize(n);

  const bool hk_used = calib::uses_hk_coupling(sp);
  // With a curve, the parameters at each sample's time (the model's layout built once).
  std::optional<calib::ScalarModel> curve_model;
  if (in.scalar.curve) curve_model.emplace(in.scalar.curve->options);
  calib::ScalarParameters sp_at;
  const double cdsm_gap = 1.5 * dataset::cadence(d.cdsm);
  const CdsmLevel cdsm = cdsm_level(d.cdsm, t_from - 60.0, t_to + 60.0);
  c.cdsm_noise_nT = cdsm.noise_nT;
  std::vector<Mat3> r_euler_t(in.segments.size());  // R(ε)ᵀ: FGM → ASC
  for (std::size_t k = 0; k < in.segments.size(); ++k)
    r_euler_t[k] = rotation::dcm_from_euler323_deg(in.segments[k].euler_deg).transpose();
  // The Euler rule's parts of the day; a constant source's rotation computed once.
  const AppliedEulerRule& rule = in.euler_rule;
  std::vector<Mat3> r_span(rule.spans.size(), Mat3::Identity());
  for (std::size_t k = 0; k < rule.spans.size(); ++k) {
    const Decision& ed = rule.spans[k].decision;
    if (ed.source == Source::own_fit || ed.source == Source::nearest_fit) {
      const Eigen::VectorXd& x = rule.history.fits[ed.fit].x;
      r_span[k] = rotation::dcm_from_euler323({x[0], x[1], x[2]}).transpose();
    }
  }
  const bool scalar_rule = in.scalar.decision.source != Source::none;
  const time::Mjd2000Of mjd2000_of(t_from, t_to);
  std::atomic<bool> cancelled{false};
  // Rows [r0, r1): each range has its own cursors and caches, so ranges run in parallel.
  auto rows = [&](std::size_t r0, std::size_t r1) {
    if (r0 >= r1) return;
    const double t_first = d.fgm[i0 + r0].t;
    // The geometry: the day cache's rows (the Euler estimation's), or computed here.
    std::optional<euler::DayGeometry::Cursor> rows_of_day;
    std::optional<euler::RowComputer> rows_here;
    if (in.geometry) rows_of_day.emplace(*in.geometry); else rows_here.emplace(d, t_first);
    euler::GeometryRow here{};
    frames::SunDirection sun;
    std::size_t ic = dataset::lower_index(d.cdsm, t_first - 10.0), ih = dataset::lower_index(d.hk, t_first - 3600.0);
    // Indices change on the scale of hours: looked up once per second of time.
    std::int64_t idx_second = INT64_MIN;
    double kp = NAN, dst = NAN, ddst = NAN, by = NAN;
    constexpr double eps = 1e-6;
    Mat3 r_curve;  // R(ε(t))ᵀ with an Euler curve
    // The rule's span of the row, and the covariances applied, evaluated once a minute of time
    // (they change over days: a knot interval, a fit's drift).
    std::size_t span = rule.spans.empty() ? 0 : rule.span_at(t_first);
    constexpr double kCovStepS = 60.0;
    std::int64_t scalar_bucket = INT64_MIN, euler_bucket = INT64_MIN;
    std::size_t euler_bucket_span = SIZE_MAX;
    Eigen::Matrix<double, 9, 9> scalar_cov9;  // of b, S, u
    double att_sigma_rad = 0.0;

    for (std::size_t row = r0; row < r1; ++row) {
      if ((row & 16383u) == 0 && in.cancel && in.cancel->load()) {
        cancelled = true;
        return;
      }
      const dataset::FgmSample& f = d.fgm[i0 + row];
      const auto whole = static_cast<std::int64_t>(std::floor(f.t));
      const double mjd = mjd2000_of(f.t);
      c.mjd2000[row] = mjd;
      c.epoch[row] = cdf::epoch_from_mjd2000(mjd);
      std::uint32_t fb = in.scalar.own_day ? 0u : kScalarFromOtherDay;
      if (in.scalar.curve) {
        const double u = (f.t - t_from) / in.scalar.blend_s;
        if (in.scalar.curve_before && u < 1.0) {
          // From the previous day's curve to this day's: w = 1 − smoothstep(u), on the parameter vector.
          const double w = 1.0 - u * u * (3.0 - 2.0 * u);
          const Eigen::VectorXd x = w * in.scalar.curve_before->fit.at(f.t) + (1.0 - w) * in.scalar.curve->fit.at(f.t);
          sp_at = curve_model->unpack(x);
        } else {
          sp_at = in.scalar.curve->parameters_at(f.t, *curve_model);
        }
      }
      const calib::ScalarParameters& spi = in.scalar.curve ? sp_at : sp;
      const double t = f.t + spi.time_shift_s;  // geometry at the time of validity

      // Calibrated vector (HK: the sample at or before the tag, when the coupling is estimated).
      const std::array<double, 5>* hk = nullptr;
      static const std::array<double, 5> kNoHk{};
      if (hk_used) {
        while (ih + 1 < d.hk.size() && d.hk[ih + 1].t <= f.t + eps) ++ih;
        hk = !d.hk.empty() && d.hk[ih].t <= f.t + eps ? &d.hk[ih].values : &kNoHk;
      }
      const Vec3 b = calib::calibrated_field(spi, in.preflight->apply(f.f_raw_nT, f.t_sensor_degC, f.t_electronics_degC),
                                             f.t_sensor_degC - in.preflight->reference_temperature_sensor_degC, hk);
      for (int k = 0; k < 3; ++k) c.b_fgm[3 * row + k] = b[k];

      // Euler segment.
      bool covered = false;
      const std::size_t seg = segment_at(in.segments, t, covered);
      c.segment[row] = seg;
      const Mat3* r_et = &r_euler_t[seg];
      const auto& ec = in.euler_curve;
      const Decision* ed = nullptr;
      if (!rule.spans.empty()) {
        while (span + 1 < rule.spans.size() && rule.spans[span + 1].t0 <= t) ++span;
        ed = &rule.spans[span].decision;
      }
      if (ed && ed->source != Source::curve && ed->source != Source::curve_end) {
        r_et = &r_span[span];
        covered = ed->own_data;
      } else if (ec.curve) {
        // The curve at the sample (blended from the previous day's over the first hours), radians;
        // beyond the curve's window, its value at the nearest end (flag bit 3, as a nearest segment).
        const auto& g = ec.curve->fit.grid;
        const double tc = std::clamp(t, g.t0(), g.t_end());
        Eigen::Vector3d e = ec.curve->fit.at(tc).head<3>();
        const double u = (f.t - t_from) / ec.blend_s;
        if (ec.curve_before && u < 1.0) {
          const auto& gb = ec.curve_before->fit.grid;
          const double w = 1.0 - u * u * (3.0 - 2.0 * u);
          e = w * ec.curve_before->fit.at(std::clamp(t, gb.t0(), gb.t_end())).head<3>() + (1.0 - w) * e;
        }
        r_curve = rotation::dcm_from_euler323({e[0], e[1], e[2]}).transpose();
        r_et = &r_curve;
        covered = ed ? ed->own_data : tc == t;
      }
      if (!covered) fb |= kEulerFromOtherSegment;
      // The σ of what applies: B_FGM's components from the scalar covariance (variances here,
      // the noise added at the end), the largest angle's σ for Att_error.
      if (scalar_rule) {
        const auto bucket = static_cast<std::int64_t>(std::floor(t / kCovStepS));
        if (bucket != scalar_bucket) {
          scalar_bucket = bucket;
          scalar_cov9 = applied_at(in.scalar.history, in.scalar.decision, (static_cast<double>(bucket) + 0.5) * kCovStepS)
                            .cov.topLeftCorner<9, 9>();
        }
        // J C Jᵀ's diagonal (ICD §2's model, calib::calibrated_field_jacobian), one row at a time.
        const auto J = calib::calibrated_field_jacobian(spi, b, f.t_sensor_degC - in.preflight->reference_temperature_sensor_degC);
        for (int k = 0; k < 3; ++k) c.b_error[3 * row + k] = J.row(k) * scalar_cov9 * J.row(k).transpose();
      }
      if (ed) {
        const auto bucket = static_cast<std::int64_t>(std::floor(t / kCovStepS));
        if (bucket != euler_bucket || span != euler_bucket_span) {
          euler_bucket = bucket;
          euler_bucket_span = span;
          const double tm = std::clamp((static_cast<double>(bucket) + 0.5) * kCovStepS, rule.spans[span].t0, rule.spans[span].t1);
          const Eigen::MatrixXd ca = applied_at(rule.history, *ed, tm).cov;
          att_sigma_rad = std::sqrt(std::max({ca(0, 0), ca(1, 1), ca(2, 2), 0.0}));
        }
      }
      c.att_error_mdeg[row] = att_sigma_rad * frames::kRadToDeg * 1000.0;

      // Attitude and position at the time of validity: at a sample's tag, or interpolated
      // (slerp; cubic Hermite with the GPS velocities) across a gap up to ICD §7.2's limits.
      const euler::GeometryRow* gr = &here;
      if (rows_of_day) gr = &rows_of_day->row(i0 + row); else rows_here->compute(i0 + row, spi.time_shift_s, here);
      std::optional<rotation::Quaternion> q;
      if (gr->has_attitude() && gr->attitude_gap_s <= kAttitudeGapMaxS + eps) {
        q = rotation::Quaternion{gr->q_crf_asc[0], gr->q_crf_asc[1], gr->q_crf_asc[2], gr->q_crf_asc[3]};
        if (gr->attitude_gap_s > kAttitudeGapInterpolatedS + eps) fb |= kAttitudeInterpolated;
      }
      std::optional<Vec3> r;
      if (gr->has_position() && gr->position_reach_s <= kPositionGapMaxS + eps)
        r = Vec3(gr->r_itrf_m[0], gr->r_itrf_m[1], gr->r_itrf_m[2]);

      double mlt = NAN;
      if (r) {
        const frames::Spherical s = frames::spherical_from_cartesian(*r);
        c.latitude_deg[row] = 90.0 - s.theta * frames::kRadToDeg;
        double lon = s.phi * frames::kRadToDeg;
        if (lon > 180.0) lon -= 360.0;
        c.longitude_deg[row] = lon;
        c.radius_m[row] = s.r;
        const Mat3 C = rotation::dcm_from_quaternion({gr->q_crf_itrf[0], gr->q_crf_itrf[1], gr->q_crf_itrf[2], gr->q_crf_itrf[3]});
        const time::TaiTime te =
            time::TaiTime::from_seconds(whole, f.t - static_cast<double>(whole)).plus_seconds(spi.time_shift_s);
        mlt = frames::magnetic_local_time_h(*r, C * sun(te), in.dipole_axis);  // CRF → ITRF, the Sun
        c.mlt_h[row] = mlt;
        const Mat3 nec_itrf = frames::dcm_nec_from_itrf(s);
        const Mat3 nec_crf = nec_itrf * C;
        // q_NEC_CRF in Swarm's order (q1, q2, q3, q4), q4 the scalar part ≥ 0.
        const rotation::Quaternion qn = rotation::quaternion_from_dcm(nec_crf);
        c.q_nec_crf[4 * row + 0] = qn.q1;
        c.q_nec_crf[4 * row + 1] = qn.q2;
        c.q_nec_crf[4 * row + 2] = qn.q3;
        c.q_nec_crf[4 * row + 3] = qn.q0;
        // The reference model: the geometry row's (the Euler estimation's), else after the rows.
        if (gr->b_model_itrf[0] == gr->b_model_itrf[0]) {
          const Vec3 bm = nec_itrf * Vec3(gr->b_model_itrf[0], gr->b_model_itrf[1], gr->b_model_itrf[2]);
          for (int k = 0; k < 3; ++k) c.b_nec_model[3 * row + k] = bm[k];
        } else {
          for (int k = 0; k < 3; ++k) c.b_nec_model[3 * row + k] = NAN;
        }
        if (q) {
          const Vec3 bn = nec_crf * (rotation::dcm_from_quaternion(*q).transpose() * (*r_et * b));
          for (int k = 0; k < 3; ++k) c.b_nec[3 * row + k] = bn[k];
        }
      } else {
        // No position (bit 5): what needs it cannot be computed; bit 0 says nothing of it.
        fb |= kNoPosition;
        c.latitude_deg[row] = c.longitude_deg[row] = c.radius_m[row] = c.mlt_h[row] = kFillDouble;
        for (int k = 0; k < 3; ++k) c.b_nec_model[3 * row + k] = kFillDouble;
      }
      // B_NEC needs both; q_NEC_CRF the position, and FILLVAL with bit 0 too (ICD §7.2).
      if (!r || !q) {
        for (int k = 0; k < 3; ++k) c.b_nec[3 * row + k] = kFillDouble;
        for (int k = 0; k < 4; ++k) c.q_nec_crf[4 * row + k] = kFillDouble;
      }
      if (!q) {  // no attitude (bit 0): Att_error is FILLVAL
        fb = (fb | kNoAttitude) & ~kAttitudeInterpolated;
        c.att_error_mdeg[row] = kFillDouble;
      }

      // F: the CDSM magnitude at the time of validity, as the scalar calibration pairs it
      // (the sample at the tag, or linear between neighbours at most 1.5 cadences apart).
      while (ic + 1 < d.cdsm.size() && d.cdsm[ic + 1].t <= t + eps) ++ic;
      double F = NAN, F_var = 0.0;
      const double s2 = cdsm.noise_nT * cdsm.noise_nT;
      if (!d.cdsm.empty()) {
        const bool before = d.cdsm[ic].t <= t + eps;
        const std::size_t kb = ic, ka = before ? ic + 1 : ic;  // at/before, after
        const bool has_b = before, has_a = ka < d.cdsm.size() && d.cdsm[ka].t > t + eps;
        const double db = has_b ? t - d.cdsm[kb].t : INFINITY, da = has_a ? d.cdsm[ka].t - t : INFINITY;
        if (std::min(db, da) <= kCdsmWindowS + eps) {
          if (db <= eps) {
            F = d.cdsm[kb].f_nT;
            F_var = s2;
          } else if (has_b && has_a && d.cdsm[ka].t - d.cdsm[kb].t <= std::max(cdsm_gap, 2.0 * kCdsmWindowS) + eps) {
            const double h = d.cdsm[ka].t - d.cdsm[kb].t, w = db / h;
            F = d.cdsm[kb].f_nT + w * (d.cdsm[ka].f_nT - d.cdsm[kb].f_nT);
            // The two samples' noise, and what a straight line between them misses of the curve.
            const double trunc = 0.5 * w * (1.0 - w) * h * h * cdsm.curvature_nT_s2;
            F_var = s2 * ((1.0 - w) * (1.0 - w) + w * w) + trunc * trunc;
          } else {
            // One neighbour within ±1 s: linear from it and the next sample on its side, when
            // those are close enough (the rate of the field), else its value.
            const bool use_b = db <= da;
            const std::size_t k = use_b ? kb : ka;
            const std::size_t k2 = use_b ? (kb > 0 ? kb - 1 : kb) : (ka + 1 < d.cdsm.size() ? ka + 1 : ka);
            F = d.cdsm[k].f_nT;
            const double h = d.cdsm[k].t - d.cdsm[k2].t, dt = t - d.cdsm[k].t;
            if (k2 != k && std::abs(h) <= cdsm_gap + eps) {
              F += (d.cdsm[k].f_nT - d.cdsm[k2].f_nT) / h * dt;
              const double a = dt / h, trunc = 0.5 * std::abs(dt * (dt + h)) * cdsm.curvature_nT_s2;
              F_var = s2 * ((1.0 + a) * (1.0 + a) + a * a) + trunc * trunc;
            } else {
              const double held = std::abs(dt) * cdsm.slope_nT_s;  // the value held: the field's rate misses
              F_var = s2 + held * held;
            }
          }
        }
      }
      if (std::isfinite(F)) {
        c.f_nT[row] = F;
        c.f_error_nT[row] = std::sqrt(F_var);
        c.df_nT[row] = F - b.norm();
      } else {
        c.f_nT[row] = c.f_error_nT[row] = c.df_nT[row] = kFillDouble;
        c.flags_f[row] = kNoCdsm;
      }

      // Quiet-time selection in force.
      if (whole != idx_second) {
        idx_second = whole;
        kp = in.indices->kp(mjd);
        dst = in.indices->dst(mjd);
        ddst = in.indices->ddst_dt(mjd);
        by = in.indices->imf_by(mjd);
      }
      c.flags_selection[row] = euler::selection_flags(in.selection, kp, dst, ddst, by, mlt, 0.0, 180.0) & kFlagsSelectionMask;
      c.flags_b[row] = fb;
    }

  };
  // Two threads on a long day (the products service has the machine's second core to itself).
  if (n >= 200000) {
    std::thread other(rows, n / 2, n);
    rows(0, n / 2);
    other.join();
  } else {
    rows(0, n);
  }
  if (cancelled) throw Cancelled{};
  c.geometry = in.geometry ? "read" : "memory";
  fill_model_field(in, c);
  // Spikes: |dF| beyond kSpikeSigmas robust standard deviations of the day's dF.
  std::vector<double> dfs;
  dfs.reserve(n);
  for (std::size_t row = 0; row < n; ++row)
    if (!(c.flags_f[row] & kNoCdsm)) dfs.push_back(c.df_nT[row]);
  if (dfs.size() >= 10) {
    c.df_robust_sigma_nT = robust::mad_sigma(dfs);
    const double limit = kSpikeSigmas * c.df_robust_sigma_nT;
    for (std::size_t row = 0; row < n; ++row)
      if (!(c.flags_f[row] & kNoCdsm) && std::abs(c.df_nT[row]) > limit) c.flags_b[row] |= kDfSpike;
  }
  // B_error: the calibration's variance with the day's noise level in quadrature.
  const double noise = in.scalar.noise_nT > 0.0 ? in.scalar.noise_nT : c.df_robust_sigma_nT;
  for (double& v : c.b_error) v = std::sqrt(v + noise * noise);

  static const std::pair<const char*, std::uint32_t> kB[] = {{"no_attitude", kNoAttitude},
                                                             {"attitude_interpolated", kAttitudeInterpolated},
                                                             {"scalar_from_other_day", kScalarFromOtherDay},
                                                             {"euler_from_other_segment", kEulerFromOtherSegment},
                                                             {"dF_spike", kDfSpike},
                                                             {"no_position", kNoPosition}};
  for (const auto& [name, bit] : kB) c.counts[name] = 0;
  c.counts["no_cdsm"] = 0;
  c.counts["not_quiet"] = 0;
  for (std::size_t row = 0; row < n; ++row) {
    for (const auto& [name, bit] : kB)
      if (c.flags_b[row] & bit) ++c.counts[name];
    if (c.flags_f[row]) ++c.counts["no_cdsm"];
    if (c.flags_selection[row]) ++c.counts["not_quiet"];
  }
  return c;
}

}  // namespace fgmcal::products
