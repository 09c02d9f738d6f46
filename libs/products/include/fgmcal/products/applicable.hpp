// Which calibration applies to a stretch of data, and with what uncertainty:
// the one rule the products follow for the scalar parameters (per UTC day)
// and for the Euler angles (per segment, or per part of a day no segment
// covers). A pure function of a plain description of the history: the
// usable unit fits (a day's scalar fit, an Euler segment) with their
// covariances and the curve of the period, if any. No store, no clock.
//
// The rule (docs/calibration.md, "What the products apply"):
// 1. The curve's covariance is scaled, per parameter, by the Birge ratio of
//    the unit fits in its window about it: s_j² = max(1, mean_k d_kj²/v_kj),
//    d = x_curve(t_k) − x_k at the unit's middle, v the variance of that
//    difference when the curve includes the unit's data (Hausman:
//    var(x_k) − var(x_curve), at least var(x_k)/4) plus m_kj, the variance
//    of the change the curve shows within the unit ((slope·length)²/12).
//    When the curve carries its support on the units' own data (Δχ² of each
//    unit at the curve against its own fit, spline::UnitSupport), the ratio
//    is taken only if the units' mean Δχ² exceeds q (the curve's parameter
//    count) by more than 3 σ of that mean, 3 √(2q/n): the data decide
//    whether the curve misfits, the parameters say where.
// 2. A unit with its own usable fit gets the curve only when the curve is
//    (a) at least as precise in the field, √Σ w_j² s_j² C_jj over the
//    compared parameters (w: nT per unit of the parameter), at the worst of
//    the unit's start, middle and end, against √Σ w_j² (C_jj + m_j) for the
//    unit's fit, and (b) consistent with it: Δχ² on the unit's data at most
//    the χ²_q 0.999 quantile, or, without support, every |d_j| ≤ 4 √v_j
//    (unscaled: one day's step must show). A consistent curve that fits the
//    unit's data better than the unit's own constant fit by more than noise
//    can, Δχ² < −3 √(2q), follows a change within the unit that the fit's σ
//    does not include: it is applied whatever (a) says. Otherwise its own fit.
// 3. A unit without a usable fit gets the curve inside its window, the
//    curve's end value held beyond it (σ grown by the drift below), or,
//    without a curve, the nearest fit with its σ grown by the drift. Its
//    samples are flagged as not supported by data of their own.
// 4. Drift: a random walk per parameter, variance rate Q_j from consecutive
//    fits at most 5 days apart, Σ (d_j² − v_a − v_b) / Σ Δt (at least 0).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "fgmcal/spline/fit.hpp"

namespace fgmcal::products {

/// The usable fit of one unit of data, constant over [t0, t1) (TAI s since 1958).
struct UnitFit {
  double t0 = 0.0, t1 = 0.0;
  Eigen::VectorXd x;    ///< parameters, in the curve's internal layout and units
  Eigen::MatrixXd cov;  ///< their covariance
  [[nodiscard]] double middle() const { return 0.5 * (t0 + t1); }
};

/// What the rule knows of one kind of calibration.
struct CalibrationHistory {
  std::vector<UnitFit> fits;                 ///< the usable units' fits, in time order
  const spline::SplineFit* curve = nullptr;  ///< the curve in question (null: none)
  double window_t0 = 0.0, window_t1 = 0.0;   ///< the curve's window [t0, t1)
  double curve_cov_factor = 1.0;             ///< on the curve's covariance (τ for the Euler angles' correlated σ)
  /// The field error of a covariance C of the compared parameters (the first metric.rows() of
  /// the layout) is √tr(M C), in nT: the mean over field directions of |δB|² (see the writer's
  /// scalar_metric and euler_metric). Only these parameters are compared, scaled and propagated.
  Eigen::MatrixXd metric;
  /// calibration.apply = curve: a unit inside the curve's window gets the curve, whatever rule 2 says.
  bool always_curve = false;
};

enum class Source { own_fit, curve, nearest_fit, curve_end, none };
const char* source_name(Source s);

/// What applies to a unit [t0, t1).
struct Decision {
  Source source = Source::none;
  bool own_data = false;  ///< the unit has a usable fit of its own (else: Flags_B bit 2 or 3)
  std::size_t fit = std::numeric_limits<std::size_t>::max();  ///< own_fit / nearest_fit: index into fits
  Eigen::VectorXd scale;  ///< the curve's σ factors s_j (1 without a curve)
  Eigen::VectorXd drift;  ///< Q_j, variance per second
  /// own_fit: m_j, the variance of the change over the unit ((slope · length)²/12, the slope the
  /// curve's inside its window, else that between the neighbouring fits, else Q_j·length/12),
  /// which a constant fit does not follow; added to its covariance.
  Eigen::VectorXd intraday;
  double hold_t = 0.0;    ///< curve_end: where the curve is held
  /// The field error measures compared (nT, √ΣwC w) and the largest departure in units of its σ.
  double curve_error_nT = std::numeric_limits<double>::quiet_NaN(), own_error_nT = std::numeric_limits<double>::quiet_NaN();
  double departure_sigmas = std::numeric_limits<double>::quiet_NaN();
  double delta_chi2 = std::numeric_limits<double>::quiet_NaN();  ///< the curve's on the unit's data, when known
  std::string why;  ///< one line: what applies and why
};

/// The rule for the unit [t0, t1): its own fit is the fit whose [t0, t1) holds the unit's middle.
Decision decide(const CalibrationHistory& h, double t0, double t1);

/// The Birge ratios s_j of the curve about the fits whose middles lie in its window (1 without).
Eigen::VectorXd curve_scale(const CalibrationHistory& h);
/// m_j of a unit [t0, t1): (the curve's slope there × the unit's length)² / 12 (0 without a curve).
Eigen::VectorXd intraday_variance(const CalibrationHistory& h, double t0, double t1);
/// m_j of the fit k from its neighbours (the fits before and after it within 1.5 unit lengths):
/// (the slope between them × the unit's length)² / 12, the slope's noise taken out; NaN without
/// neighbours.
Eigen::VectorXd neighbour_intraday_variance(const CalibrationHistory& h, std::size_t k);
/// The drift rates Q_j (variance per second) of the fits.
Eigen::VectorXd drift_rates(const std::vector<UnitFit>& fits, Eigen::Index p);

/// The parameters that apply at t under a decision, with their covariance (the compared
/// parameters scaled and grown as the rule says; the others as their source gives them).
struct AppliedAt {
  Eigen::VectorXd x;
  Eigen::MatrixXd cov;
};
AppliedAt applied_at(const CalibrationHistory& h, const Decision& d, double t);

}  // namespace fgmcal::products
