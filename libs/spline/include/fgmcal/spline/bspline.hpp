// Uniform cubic B-splines in time: the basis of the calibration parameters
// as smooth functions of time (calibrate-scalar --spline-knots-days).
//
// Knots τ_i = t0 + i·h for i = −3 … m + 3 over the period [t0, t0 + m·h]; the
// m + 3 coefficients c_0 … c_{m+2}. On interval i (τ_i ≤ t < τ_{i+1},
// 0 ≤ i < m) with u = (t − τ_i)/h, f(t) = Σ_{k=0..3} B_k(u) c_{i+k} with the
// uniform cubic basis (de Boor, "A Practical Guide to Splines", ch. IX)
//   B_0 = (1 − u)³/6, B_1 = (3u³ − 6u² + 4)/6, B_2 = (−3u³ + 3u² + 3u + 1)/6, B_3 = u³/6,
// which sum to one, are non-negative and make f twice continuously
// differentiable. Times outside the period use the first or last interval's
// polynomial (u < 0 or u > 1): an extrapolation, flagged by `inside`.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace fgmcal::spline {

struct BasisAt {
  int first = 0;                 ///< index of the first of the four coefficients
  std::array<double, 4> w{};     ///< their weights
  bool inside = true;            ///< t within the period
};

class UniformCubic {
 public:
  UniformCubic() = default;
  /// `intervals` intervals of length `spacing_s` from `t0`.
  UniformCubic(double t0, double spacing_s, int intervals) : t0_(t0), h_(spacing_s), m_(intervals) {
    if (!(spacing_s > 0.0) || intervals < 1) throw std::invalid_argument("B-spline: spacing > 0 and at least one interval");
  }
  /// A grid over [t_begin, t_end) with intervals as close to `spacing_s` as a
  /// whole number of them over the period allows (at least one).
  static UniformCubic over(double t_begin, double t_end, double spacing_s) {
    if (!(t_end > t_begin)) throw std::invalid_argument("B-spline: empty period");
    const int m = std::max(1, static_cast<int>(std::lround((t_end - t_begin) / spacing_s)));
    return {t_begin, (t_end - t_begin) / m, m};
  }

  /// As over(), with the spacing rounded up to a whole number of `bin_s`: every knot then lies
  /// on a boundary of the bins of `bin_s` from t_begin (linearized.hpp), and the grid ends at
  /// or after t_end, by less than one bin per interval. The same grid as over() wherever the
  /// period divided by the intervals is a whole number of bins (30 days, knots 10 days apart).
  static UniformCubic over_bins(double t_begin, double t_end, double spacing_s, double bin_s) {
    if (!(t_end > t_begin)) throw std::invalid_argument("B-spline: empty period");
    if (!(bin_s > 0.0)) throw std::invalid_argument("B-spline: bins of positive length");
    const int m = std::max(1, static_cast<int>(std::lround((t_end - t_begin) / spacing_s)));
    const double h = std::ceil((t_end - t_begin) / m / bin_s - 1e-9) * bin_s;
    return {t_begin, h, m};
  }

  [[nodiscard]] double t0() const { return t0_; }
  [[nodiscard]] double spacing() const { return h_; }
  [[nodiscard]] int intervals() const { return m_; }
  [[nodiscard]] int coefficients() const { return m_ + 3; }
  [[nodiscard]] double t_end() const { return t0_ + h_ * m_; }
  /// Knot i (i = 0 … m) of the period.
  [[nodiscard]] double knot(int i) const { return t0_ + h_ * i; }
  /// Interval holding t (clamped to the first and last).
  [[nodiscard]] int interval(double t) const {
    const double s = std::floor((t - t0_) / h_);
    return static_cast<int>(std::clamp(s, 0.0, static_cast<double>(m_ - 1)));
  }

  [[nodiscard]] BasisAt at(double t) const {
    BasisAt b;
    b.first = interval(t);
    b.inside = t >= t0_ && t <= t_end();
    const double u = (t - t0_) / h_ - b.first;
    const double u2 = u * u, u3 = u2 * u, v = 1.0 - u;
    b.w = {v * v * v / 6.0, (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0, (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0, u3 / 6.0};
    return b;
  }

 private:
  double t0_ = 0.0, h_ = 1.0;
  int m_ = 1;
};

}  // namespace fgmcal::spline
