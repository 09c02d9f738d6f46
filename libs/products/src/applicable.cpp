// The applicability rule (see applicable.hpp).
#include "fgmcal/products/applicable.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace fgmcal::products {
namespace {

constexpr double kConsistentSigmas = 4.0;        // rule 2(b)
constexpr double kHausmanFloor = 0.25;           // v ≥ var(x_k)/4
constexpr double kDriftPairMaxS = 5.0 * 86400.0;  // rule 4: consecutive fits at most this far apart

Eigen::Index compared(const CalibrationHistory& h) { return h.metric.rows(); }

// The curve's Δχ² on the unit fit's own data (UnitSupport), when the curve carries it.
const spline::UnitSupport* support_of(const CalibrationHistory& h, const UnitFit& f) {
  if (!h.curve) return nullptr;
  for (const auto& s : h.curve->support)
    if (std::abs(s.t0 - f.t0) < 1.0 && std::abs(s.t1 - f.t1) < 1.0) return &s;
  return nullptr;
}

// The χ² quantile of p degrees of freedom at the probability of a standard normal z (Wilson–Hilferty).
double chi2_quantile(double p, double z) {
  const double a = 2.0 / (9.0 * p);
  return p * std::pow(1.0 - a + z * std::sqrt(a), 3);
}
constexpr double kConsistentZ = 3.09;  // the 0.999 quantile (rule 2(b) on the data)

bool in_window(const CalibrationHistory& h, double t) { return h.curve && h.window_t0 <= t && t < h.window_t1; }

// The curve's covariance at t (times the factor), unscaled.
Eigen::MatrixXd curve_cov(const CalibrationHistory& h, double t) { return h.curve_cov_factor * h.curve->covariance_at(t); }

// Variance of the difference curve − fit, parameter j (Hausman, with a floor).
double difference_variance(double var_fit, double var_curve) {
  return std::max(var_fit - var_curve, kHausmanFloor * var_fit);
}

}  // namespace

Eigen::VectorXd intraday_variance(const CalibrationHistory& h, double t0, double t1) {
  const Eigen::Index p = compared(h);
  if (!h.curve || !h.curve->usable || !(t1 > t0)) return Eigen::VectorXd::Zero(p);
  const double mid = 0.5 * (t0 + t1), dt = 0.25 * (t1 - t0);
  const Eigen::VectorXd change = (h.curve->at(mid + dt) - h.curve->at(mid - dt)).head(p) * 2.0;  // slope × (t1 − t0)
  return change.cwiseAbs2() / 12.0;
}

Eigen::VectorXd neighbour_intraday_variance(const CalibrationHistory& h, std::size_t k) {
  const Eigen::Index p = compared(h);
  Eigen::VectorXd m = Eigen::VectorXd::Zero(p);
  if (k >= h.fits.size()) return Eigen::VectorXd::Constant(p, std::numeric_limits<double>::quiet_NaN());
  const UnitFit& f = h.fits[k];
  const UnitFit* a = k > 0 ? &h.fits[k - 1] : nullptr;
  const UnitFit* b = k + 1 < h.fits.size() ? &h.fits[k + 1] : nullptr;
  const double len = f.t1 - f.t0, near = 1.5 * len;
  if (a && f.middle() - a->middle() > near) a = nullptr;
  if (b && b->middle() - f.middle() > near) b = nullptr;
  if (!a && !b) return Eigen::VectorXd::Constant(p, std::numeric_limits<double>::quiet_NaN());
  const UnitFit& lo = a ? *a : f;
  const UnitFit& hi = b ? *b : f;
  const double dt = hi.middle() - lo.middle();
  for (Eigen::Index j = 0; j < p; ++j) {
    // The slope's own noise (the two fits' variances) taken out of its square.
    const double d = hi.x[j] - lo.x[j];
    const double signal = std::max(0.0, d * d - lo.cov(j, j) - hi.cov(j, j));
    m[j] = signal * (len / dt) * (len / dt) / 12.0;
  }
  return m;
}

namespace {

// √tr(M C) over the compared parameters, with C scaled by s (S C S) and grown by Q·dt.
double field_error(const CalibrationHistory& h, const Eigen::MatrixXd& c, const Eigen::VectorXd& s, const Eigen::VectorXd& q,
                   double dt) {
  const Eigen::Index p = compared(h);
  Eigen::MatrixXd cc = s.asDiagonal() * c.topLeftCorner(p, p) * s.asDiagonal();
  cc.diagonal() += q * dt;
  return std::sqrt(std::max(0.0, h.metric.cwiseProduct(cc).sum()));  // M symmetric
}

std::string fmt(const char* f, double a, double b = 0.0) {
  char buf[160];
  std::snprintf(buf, sizeof buf, f, a, b);
  return buf;
}

}  // namespace

const char* source_name(Source s) {
  switch (s) {
    case Source::own_fit: return "own_fit";
    case Source::curve: return "curve";
    case Source::nearest_fit: return "nearest_fit";
    case Source::curve_end: return "curve_end";
    case Source::none: break;
  }
  return "none";
}

Eigen::VectorXd curve_scale(const CalibrationHistory& h) {
  const Eigen::Index p = compared(h);
  Eigen::VectorXd s = Eigen::VectorXd::Ones(p);
  if (!h.curve || !h.curve->usable) return s;
  Eigen::VectorXd chi2 = Eigen::VectorXd::Zero(p);
  int n = 0;
  // On the data, when the curve carries its support: the curve misfits the window's units only if
  // their Δχ² exceed, on average, what the units' own fits give (p each, p the curve's
  // parameters) by more than three standard deviations of that mean; then the parameters say where.
  double data_chi2 = 0.0;
  int data_n = 0;
  for (const auto& f : h.fits)
    if (in_window(h, f.middle()))
      if (const auto* s = support_of(h, f)) {
        data_chi2 += s->delta_chi2;
        ++data_n;
      }
  const auto q = static_cast<double>(h.curve->coefficients.cols());
  if (data_n > 0 && data_chi2 / data_n <= q * (1.0 + 3.0 * std::sqrt(2.0 / (q * data_n)))) return s;
  for (const auto& f : h.fits) {
    const double t = f.middle();
    if (!in_window(h, t)) continue;
    const Eigen::VectorXd xc = h.curve->at(t);
    const Eigen::MatrixXd cc = curve_cov(h, t);
    const Eigen::VectorXd m = intraday_variance(h, f.t0, f.t1);
    for (Eigen::Index j = 0; j < p; ++j) {
      const double d = xc[j] - f.x[j];
      const double v = difference_variance(f.cov(j, j), cc(j, j)) + m[j];
      if (v > 0.0) chi2[j] += d * d / v;
    }
    ++n;
  }
  if (n == 0) return s;
  for (Eigen::Index j = 0; j < p; ++j) s[j] = std::sqrt(std::max(1.0, chi2[j] / n));
  return s;
}

Eigen::VectorXd drift_rates(const std::vector<UnitFit>& fits, Eigen::Index p) {
  Eigen::VectorXd num = Eigen::VectorXd::Zero(p);
  double den = 0.0;
  for (std::size_t k = 1; k < fits.size(); ++k) {
    const UnitFit& a = fits[k - 1];
    const UnitFit& b = fits[k];
    const double dt = b.middle() - a.middle();
    if (!(dt > 0.0) || dt > kDriftPairMaxS) continue;
    for (Eigen::Index j = 0; j < p; ++j) {
      const double d = b.x[j] - a.x[j];
      num[j] += d * d - a.cov(j, j) - b.cov(j, j);
    }
    den += dt;
  }
  if (den <= 0.0) return Eigen::VectorXd::Zero(p);
  return (num / den).cwiseMax(0.0);
}

Decision decide(const CalibrationHistory& h, double t0, double t1) {
  Decision d;
  const Eigen::Index p = compared(h);
  const double mid = 0.5 * (t0 + t1);
  d.scale = curve_scale(h);
  d.drift = drift_rates(h.fits, p);
  const bool curve = h.curve && h.curve->usable;
  // Its own fit: the fit holding the unit's middle.
  for (std::size_t k = 0; k < h.fits.size(); ++k)
    if (h.fits[k].t0 <= mid && mid < h.fits[k].t1) d.fit = k;
  d.own_data = d.fit < h.fits.size();

  if (d.own_data) {
    const UnitFit& f = h.fits[d.fit];
    d.source = Source::own_fit;
    d.intraday = curve && in_window(h, mid) ? intraday_variance(h, f.t0, f.t1) : neighbour_intraday_variance(h, d.fit);
    // Without neighbours (the first day, a day after a gap): the drift rate's, Q·length/12 (the
    // same as (slope·length)²/12 for a steady drift whose day-to-day steps Q measures).
    if (!d.intraday.allFinite()) d.intraday = d.drift * ((f.t1 - f.t0) / 12.0);
    Eigen::MatrixXd own = f.cov;
    for (Eigen::Index j = 0; j < p; ++j) own(j, j) += d.intraday[j];
    d.own_error_nT = field_error(h, own, Eigen::VectorXd::Ones(p), Eigen::VectorXd::Zero(p), 0.0);
    if (!curve || !in_window(h, mid)) {
      d.why = curve ? "the unit's own fit (outside the curve's window)" : "the unit's own fit";
      return d;
    }
    // (a) the curve's field error at the worst of start, middle and end of the unit.
    double worst = 0.0;
    for (double t : {std::max(t0, h.window_t0), mid, std::min(t1, h.window_t1) - 1e-3})
      worst = std::max(worst, field_error(h, curve_cov(h, t), d.scale, d.drift, 0.0));
    d.curve_error_nT = worst;
    // (b) consistency with the unit's fit at its middle.
    const Eigen::VectorXd xc = h.curve->at(mid);
    const Eigen::MatrixXd cc = curve_cov(h, mid);
    double z = 0.0;
    for (Eigen::Index j = 0; j < p; ++j) {
      // Unscaled: one day's step inflates the Birge ratio of the whole window, and must still show.
      const double v = difference_variance(f.cov(j, j), cc(j, j)) + d.intraday[j];
      if (v > 0.0) z = std::max(z, std::abs(xc[j] - f.x[j]) / std::sqrt(v));
    }
    d.departure_sigmas = z;
    // On the data when the curve carries its support (the parameters' comparison blames the curve
    // for what a constant fit absorbs of a change within the unit).
    bool consistent = z <= kConsistentSigmas, follows_change = false;
    if (const auto* sup = support_of(h, f)) {
      const auto q = static_cast<double>(h.curve->coefficients.cols());
      d.delta_chi2 = sup->delta_chi2;
      consistent = sup->delta_chi2 <= chi2_quantile(q, kConsistentZ);
      // Fitting the unit's data better than the unit's own least-squares constant by more than
      // noise can (its expectation is ≥ 0 when the truth is constant over the unit): the unit
      // holds a change the curve follows and the fit cannot, which the fit's σ does not include.
      follows_change = sup->delta_chi2 < -3.0 * std::sqrt(2.0 * q);
    }
    if (h.always_curve) {
      d.source = Source::curve;
      d.why = fmt("the curve (calibration.apply = curve; %.4f against %.4f nT for the unit's own fit)", worst, d.own_error_nT);
    } else if (worst > d.own_error_nT && !(consistent && follows_change)) {
      d.why = fmt("the unit's own fit: the curve is less precise there (%.4f against %.4f nT)", worst, d.own_error_nT);
    } else if (!consistent) {
      d.why = std::isfinite(d.delta_chi2) ? fmt("the unit's own fit: the curve does not fit the unit's data (delta chi2 %.1f)", d.delta_chi2)
                                          : fmt("the unit's own fit: the curve departs from it by %.1f sigma", z);
    } else if (worst > d.own_error_nT) {
      d.source = Source::curve;
      d.why = fmt("the curve: it follows a change within the unit that the unit's fit cannot (delta chi2 %.1f)", d.delta_chi2);
    } else {
      d.source = Source::curve;
      d.why = fmt("the curve (%.4f against %.4f nT for the unit's own fit)", worst, d.own_error_nT);
    }
    return d;
  }
  if (curve && in_window(h, mid)) {
    d.source = Source::curve;
    d.why = "the curve, constrained there by other units only (the unit has no usable fit)";
    return d;
  }
  if (curve && mid >= h.window_t1) {
    d.source = Source::curve_end;
    d.hold_t = h.window_t1 - 1e-3;
    d.why = "the curve's end value, held (the unit lies after its window and has no usable fit)";
    return d;
  }
  // The nearest fit (ties: the earlier).
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < h.fits.size(); ++k) {
    const double dist = mid < h.fits[k].t0 ? h.fits[k].t0 - mid : std::max(0.0, mid - h.fits[k].t1);
    if (dist < best) {
      best = dist;
      d.fit = k;
    }
  }
  if (d.fit < h.fits.size()) {
    d.source = Source::nearest_fit;
    d.why = fmt("the nearest unit's fit, %.2f days away, its sigma grown by the drift", best / 86400.0);
  } else {
    d.why = "nothing usable";
  }
  return d;
}

AppliedAt applied_at(const CalibrationHistory& h, const Decision& d, double t) {
  AppliedAt a;
  const Eigen::Index p = compared(h);
  double dt = 0.0;  // the time the drift has had
  switch (d.source) {
    case Source::own_fit:
      a.x = h.fits[d.fit].x;
      a.cov = h.fits[d.fit].cov;
      for (Eigen::Index j = 0; j < std::min(p, d.intraday.size()); ++j) a.cov(j, j) += d.intraday[j];
      return a;
    case Source::nearest_fit: {
      const UnitFit& f = h.fits[d.fit];
      a.x = f.x;
      a.cov = f.cov;
      dt = t < f.t0 ? f.t0 - t : std::max(0.0, t - f.t1);
      break;
    }
    case Source::curve:
    case Source::curve_end: {
      const double tc = d.source == Source::curve_end ? d.hold_t : t;
      a.x = h.curve->at(tc);
      a.cov = curve_cov(h, tc);
      for (Eigen::Index i = 0; i < p; ++i)
        for (Eigen::Index j = 0; j < p; ++j) a.cov(i, j) *= d.scale[i] * d.scale[j];
      if (d.source == Source::curve_end) dt = std::max(0.0, t - d.hold_t);
      break;
    }
    case Source::none:
      return a;
  }
  for (Eigen::Index j = 0; j < p; ++j) a.cov(j, j) += d.drift[j] * dt;
  return a;
}

}  // namespace fgmcal::products
