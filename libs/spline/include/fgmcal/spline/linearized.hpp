// Spline fits from data reduced once: the normal equations of a robust
// spline fit (fit.hpp) with each stretch of data linearized at a fixed
// point and its Huber weights frozen there, kept as sums that any later
// window with any knot grid assembles without the data.
//
// A bin holds the items of [t0, t0 + length). With x0 the linearization
// point (a day's own fit), r0 an item's residual component at x0, J its
// Jacobian row, w its Huber weight at x0 (threshold h = k·σ, σ the MAD of
// the bin set's residuals at x0), ψ = w·r0 and s = (t − t0)/length ∈ [0, 1),
// a bin keeps for e = 0 … 6
//   N_e = Σ w s^e JJᵀ,  A_e = Σ [|r0| ≤ h] s^e JJᵀ,  B_e = Σ ψ² s^e JJᵀ,  U_e = Σ s^e JJᵀ,
// and for e = 0 … 3 the vectors n_e = Σ w s^e J y and u_e = Σ s^e J y with
// y = r0 − J·x0, and the scalars Σ w y², Σ y².
//
// On a knot interval of length h holding the bin, u = o + κ s (o = (t0 −
// τ_j)/h, κ = length/h), so Σ u^n F = Σ_k C(n,k) o^(n−k) κ^k Σ s^k F, and
// with the basis weights B_d(u) = Σ_e M_de u^e a bin's 4p × 4p block of the
// normal matrix is Σ_{e,f} M_de M_d'f (Σ u^(e+f) F): exact algebra, no
// approximation beyond the linearization. The linearized residual of an item
// at the curve x(t) is r0 + J·(x(t) − x0) = y + J·x(t); the curve minimises
// Σ w (y + J·x(t))², one linear solve. The covariance is the Huber sandwich
// m/(m − q)·A'⁻¹BA'⁻¹ with A' and B from A_e and B_e (weights and ψ at x0).
//
// What this leaves out, against fit_spline: the weights and the scale are
// those at each bin's own linearization point, not re-estimated at the
// curve; and the model is linear about x0. The caller states the size of
// the second-order term it neglects (ScalarLinearization::error_bound_nT).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "fgmcal/spline/bspline.hpp"
#include "fgmcal/spline/fit.hpp"

namespace fgmcal::spline {

struct LinearizedBin {
  double t0 = 0.0, length = 0.0;  ///< the bin's period [t0, t0 + length), TAI s
  Eigen::VectorXd x0;             ///< the linearization point (p)
  double sigma = 0.0;             ///< the scale of the weights
  int components = 1;             ///< residual components per item
  std::array<Eigen::MatrixXd, 7> N, A, B, U;
  std::array<Eigen::VectorXd, 4> n, u;
  double wyy = 0.0, yy = 0.0;
  std::size_t items = 0, used = 0, rejected_invalid = 0, rejected_outliers = 0, downweighted = 0;
  /// Smallest and largest magnitude of the data (the model's; the scalar one: B_CDSM), for
  /// the caller's bound on the neglected second-order term.
  double magnitude_min = 0.0, magnitude_max = 0.0;
};

struct LinearizeOptions {
  double huber_k = 1.5;
  double gross_sigma = 1e300;  ///< items with a component beyond this many σ of the median are left out
  double bin_seconds = 21600.0;
};

/// The model's items in [t_begin, t_end) (in time order), linearized at x0, in bins of
/// o.bin_seconds from t_begin (the last one shorter when the period is not a whole number
/// of bins). σ is the MAD of their residual components at x0.
std::vector<LinearizedBin> linearize(const SplineModel& model, const Eigen::VectorXd& x0, double t_begin, double t_end,
                                     const LinearizeOptions& o);

/// Widens the magnitude range of the bin of `bins` (of linearize) holding time t by m;
/// times outside the bins and non-finite m are ignored.
void note_magnitude(std::vector<LinearizedBin>& bins, double t, double m);

struct LinearizedFitOptions {
  std::size_t min_items_per_interval = 1;
  std::size_t min_items = 1;
  double max_condition = 1e300;
};

/// The curve on `grid` from the bins (each must lie within one knot interval: the grid's
/// knots on bin boundaries, see UniformCubic::over_bins). Items of bins outside the grid
/// are not used. `residual` and `rejected` of the result stay empty.
SplineFit fit_linearized(const std::vector<const LinearizedBin*>& bins, const UniformCubic& grid,
                         const LinearizedFitOptions& o);

/// Σ of the squared linearized residuals of a bin's used items at the curve.
double sum_squares_at(const LinearizedBin& bin, const SplineFit& fit);

/// Δχ² of a bin's used items at the curve against its linearization point x0 (UnitSupport):
/// (Σ w (y + J·x(t))² − Σ w (y + J·x0)²) / σ², exact in the linearized model.
double delta_chi2_at(const LinearizedBin& bin, const SplineFit& fit);
/// The support of a curve on each unit: the Δχ² of the unit's bins (unit_bins[k], spans[k]).
std::vector<UnitSupport> unit_support(const SplineFit& fit, const std::vector<std::vector<const LinearizedBin*>>& unit_bins,
                                      const std::vector<std::array<double, 2>>& spans);
/// The largest change of each parameter, |x(t) − x0|, over a bin (at its ends and middle:
/// the curve is a cubic over a bin much shorter than the knot spacing).
Eigen::VectorXd max_departure(const LinearizedBin& bin, const SplineFit& fit);

/// Writes bins to `path` whole or not at all (a binary file: a header naming the format,
/// the parameter and component counts, `tag` and `tau`, then each bin in native doubles).
void write_bins(const std::string& path, long tag, double tau, const std::vector<LinearizedBin>& bins);
/// The bins of a file of write_bins; throws naming the file and what is wrong (not such a
/// file, another format, cut short). `tag` and `tau` receive what was written with them.
std::vector<LinearizedBin> read_bins(const std::string& path, long& tag, double& tau);
/// The tag of a file of write_bins, from its header alone; throws as read_bins does.
long read_bins_tag(const std::string& path);

}  // namespace fgmcal::spline
