// A robust least-squares fit of parameters that are cubic B-splines in time
// (bspline.hpp), solved with Ceres: what the scalar calibration
// (scalar_spline.hpp) and the Euler angles (euler_spline.hpp) have in common.
//
// The data are N items (a pair, a vector sample), each with m residual
// components r(x(t_i)) that depend on the p parameters x at the item's time,
// x(t) = Σ_k B_k(t) c_{j+k} over the four coefficient blocks of its knot
// interval. The fit minimises Σ ρ(r/σ) over every component of every used
// item, with Huber's ρ (threshold k) and σ the MAD of the residuals.
//
// Formulation (what lets 17 M items fit in memory and in a minute):
//  * parameter blocks: one block of p per coefficient;
//  * residual blocks: chunks of up to `chunk_items` consecutive items of one
//    knot interval. A chunk's cost is its Huber loss, and it hands Ceres an
//    equivalent compressed residual instead of one residual per component:
//    with a = ∂(r/σ)/∂c (4p values: the basis weights times the model's
//    analytic Jacobian), w the Huber weight and ψ = w·r/σ, the chunk's
//    N = Σ w a aᵀ = V Λ Vᵀ and g = Σ ψ a, the 4p + 1 residuals are
//    e = Λ^{-1/2} Vᵀ g with Jacobian Λ^{1/2} Vᵀ (directions with λ ≈ 0 give
//    zero rows) and one more, √(2 Σ ρ − |e|²), with a zero Jacobian row.
//    Then ½|e|² is exactly the chunk's Huber cost, Jᵀe exactly its gradient
//    and JᵀJ = N the reweighted Gauss–Newton matrix: Ceres' Levenberg–
//    Marquardt iterations are those of the full problem, with a Jacobian of
//    (4p + 1) × 4p per chunk instead of one row per residual;
//  * linear solver: sparse normal Cholesky (each chunk couples four
//    neighbouring blocks: the normal matrix is block-banded);
//  * robust scale: re-estimated between outer solves until it changes by less
//    than 0.1 %; gross outliers (an item with a component beyond
//    `gross_sigma` σ of the median) are rejected after the first solve.
// Covariance: the Huber sandwich m/(m − q)·A'⁻¹ B A'⁻¹ of all q coefficients
// (A' = Σ ψ'(r) aaᵀ, B = Σ ψ(r)² aaᵀ with a = ∂r/∂c), the estimator of the
// daily fits (robust/huber.hpp), accumulated at the solution. It treats the
// residuals as independent; a model whose residuals are correlated along the
// track scales it (euler_spline.hpp).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fgmcal/spline/bspline.hpp"

namespace fgmcal::spline {

/// The data and the model of a spline fit. Items are in time order.
class SplineModel {
 public:
  virtual ~SplineModel() = default;
  [[nodiscard]] virtual int parameters() const = 0;  ///< p
  [[nodiscard]] virtual int components() const = 0;  ///< m residual components per item
  [[nodiscard]] virtual std::size_t size() const = 0;
  [[nodiscard]] virtual double time(std::size_t i) const = 0;
  /// False for an item that cannot be used (non-finite values).
  [[nodiscard]] virtual bool valid(std::size_t i) const = 0;
  /// Residuals r (m) of item i at parameters x (p) and, when J is not null,
  /// their Jacobian ∂r/∂x (m × p, row-major). Called from several threads.
  virtual void evaluate(std::size_t i, const double* x, double* r, double* J) const = 0;
};

struct SplineFitOptions {
  double huber_k = 1.5;
  double gross_sigma = std::numeric_limits<double>::infinity();
  int threads = 0;  ///< 0: every core; the result does not depend on it
  int max_outer = 8;
  int max_solver_iterations = 100;
  std::size_t chunk_items = 32768;
  std::size_t min_items_per_interval = 1;
  std::size_t min_items = 1;
  double max_condition = std::numeric_limits<double>::infinity();
  Eigen::VectorXd initial;  ///< the parameters every coefficient starts at (p values)
};

/// How well a curve fits one unit of its data (a day of pairs, a segment's samples) against the
/// unit's own constant fit: Δχ² = Σ w (r_curve² − r_fit²) / σ² over the unit's items, with the
/// unit's Huber weights w and scale σ (linearized at the unit's fit: LinearizedBin). About p or
/// less when the curve is right (it is within the fit's errors); much more when the curve does
/// not follow the unit; negative when it follows a change within the unit that the fit cannot.
struct UnitSupport {
  double t0 = 0.0, t1 = 0.0;  ///< the unit [t0, t1), TAI s since 1958
  double delta_chi2 = 0.0;
  std::size_t items = 0;      ///< used items of the unit
};

struct SplineFit {
  UniformCubic grid;
  Eigen::MatrixXd coefficients;  ///< coefficients() × p
  Eigen::MatrixXd covariance;    ///< of all coefficients, index c·p + parameter
  bool usable = false, converged = false;
  std::string reason;
  int outer_iterations = 0, solver_iterations = 0;
  std::size_t n_items = 0, n_used = 0, n_rejected_invalid = 0, n_rejected_outliers = 0;
  std::size_t n_downweighted = 0;  ///< residual components beyond the Huber threshold
  double rms = 0.0, robust_sigma = 0.0, condition = 0.0, solve_seconds = 0.0;
  std::vector<float> residual;         ///< m per item at the solution (NaN when invalid)
  std::vector<std::uint8_t> rejected;  ///< per item: 0 used, 1 invalid or outside the period, 2 gross outlier
  std::vector<UnitSupport> support;    ///< per unit of a fit from linearized bins (unit_support), else empty

  /// Parameters at time t (p values).
  [[nodiscard]] Eigen::VectorXd at(double t) const;
  /// Their covariance (p × p).
  [[nodiscard]] Eigen::MatrixXd covariance_at(double t) const;
};

SplineFit fit_spline(const SplineModel& model, const UniformCubic& grid, const SplineFitOptions& o);

/// The curve as JSON: the grid (t0, spacing, intervals, knots in UTC), the
/// parameter names, the coefficients and the covariance blocks of
/// coefficients at most three apart (all that the σ at any time needs), each
/// parameter multiplied by `unit` (internal → reported units), and the fit's
/// statistics.
nlohmann::json fit_json(const SplineFit& f, const std::vector<std::string>& names, const Eigen::VectorXd& unit);
/// Reads fit_json back (coefficients, covariance blocks, grid, statistics) for
/// p parameters with the same `unit`; throws naming the key of a malformed object.
SplineFit read_fit_json(const nlohmann::json& j, const std::vector<std::string>& names, const Eigen::VectorXd& unit);

}  // namespace fgmcal::spline
