// Spherical-harmonic geomagnetic field models (ICD §5).
//
// A ShModel is one set of Gauss coefficients — internal (g, h) or external
// (q, s) — with its time dependence: static, or a piecewise polynomial in
// decimal years (the B-spline of an SHC file, or the linear secular
// variation of a WMM COF file). A FieldModel is a sum of such models
// (core + lithosphere + external) and evaluates B = −∇V in geocentric
// spherical components, for single points and for batches.
//
// Coefficient layout (as ChaosMagPy): for n = 1..N_max, the 2n+1 values
// g_n^0, g_n^1, h_n^1, …, g_n^n, h_n^n, i.e. N_max(N_max+2) values, with
// zeros below N_min. Schmidt semi-normalised, reference radius a = 6371.2 km.
#pragma once

#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace fgmcal::geomag {

inline constexpr double kReferenceRadiusKm = 6371.2;  //!< [km] a

enum class Source { internal, external };

/// How a model's decimal years map to MJD2000 (see fgmcal/core/time.hpp).
enum class YearConvention {
  calendar,    ///< year + fraction of that calendar year (IGRF, WMM)
  days_365_25  ///< 2000 + MJD2000 / 365.25 (ChaosMagPy's reading of CHAOS)
};

/// Index of g_n^m (m ≥ 0) or h_n^|m| (m < 0) in the coefficient layout.
constexpr int coefficient_index(int n, int m) {
  return m == 0 ? n * n - 1 : (m > 0 ? n * n - 1 + 2 * m - 1 : n * n - 1 - 2 * m);
}
constexpr int coefficient_count(int nmax) { return nmax * (nmax + 2); }

/// Thrown when a model is evaluated outside its validity window without extrapolation.
class OutsideValidity : public std::domain_error {
 public:
  using std::domain_error::domain_error;
};

/// Piecewise polynomial in decimal years: on [b_k, b_{k+1}], c(t) = Σ_j a_{k,j} (t − b_k)^j.
class PiecewisePolynomial {
 public:
  PiecewisePolynomial() = default;
  /// Constant (static) coefficients.
  static PiecewisePolynomial constant(std::vector<double> values);
  /// Linear in time from `epoch` over [epoch, epoch + span]: c(t) = v + rate·(t − epoch).
  static PiecewisePolynomial linear(double epoch, double span, std::vector<double> values, std::vector<double> rates);
  /// The B-spline of ICD §5: breaks at every `step`-th of the `epochs`, order `order`,
  /// end knots repeated, least-squares fit to the tabulated `samples` (epoch-major:
  /// samples[i * count + k] is coefficient k at epoch i).
  static PiecewisePolynomial from_spline_samples(const std::vector<double>& epochs,
                                                 const std::vector<double>& samples, int count, int order,
                                                 int step);

  [[nodiscard]] int count() const { return count_; }
  [[nodiscard]] int order() const { return order_; }
  [[nodiscard]] bool is_constant() const { return order_ <= 1; }
  [[nodiscard]] const std::vector<double>& breaks() const { return breaks_; }
  /// Piece whose interval holds t (clamped to the first/last piece).
  [[nodiscard]] int piece(double t) const;
  /// Values and (optionally) first derivatives [per year] at t. Beyond the
  /// last break (or before the first), with `linear_beyond_ends`, continue
  /// linearly from the end value and slope; otherwise the end polynomial.
  void evaluate(double t, double* values, double* rates_per_year, bool linear_beyond_ends) const;

 private:
  int count_ = 0;
  int order_ = 1;
  std::vector<double> breaks_;  // size pieces+1 (or 1 for a constant)
  std::vector<double> poly_;    // [piece][j][k]
};

class ShModel {
 public:
  std::string name;
  Source source = Source::internal;
  int nmin = 1;
  int nmax = 0;
  YearConvention years = YearConvention::calendar;
  /// Validity window in the model's decimal years; unset for a static model.
  std::optional<double> valid_from, valid_to;
  PiecewisePolynomial tdep;  ///< count() == coefficient_count(nmax)

  [[nodiscard]] bool is_static() const { return tdep.is_constant(); }
  [[nodiscard]] double decimal_year(double mjd2000) const;
  [[nodiscard]] double mjd2000(double decimal_year) const;
  /// Coefficients at a time (MJD2000, UTC days). Throws OutsideValidity unless `extrapolate`.
  [[nodiscard]] std::vector<double> coefficients(double mjd2000, bool extrapolate = false) const;
  /// Same, into caller storage, with rates per day when `rates_per_day` is not null.
  void coefficients(double mjd2000, bool extrapolate, double* values, double* rates_per_day) const;
  void check_validity(double mjd2000) const;
};

/// Lowes–Mauersberger spectrum R_n at radius r: internal (n+1)(a/r)^{2n+4} Σ_m (g² + h²),
/// external n (r/a)^{2n−2} Σ_m (q² + s²). Element n−1 is degree n, for n = 1..nmax.
std::vector<double> lowes_mauersberger(std::span<const double> coefficients, int nmax, double r_km,
                                       Source source = Source::internal);

/// Degree correlation ρ_n = Σ_m (g g' + h h') / sqrt(Σ (g² + h²) Σ (g'² + h'²)).
std::vector<double> degree_correlation(std::span<const double> a, std::span<const double> b, int nmax);

}  // namespace fgmcal::geomag
