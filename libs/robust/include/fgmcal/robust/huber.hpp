// Robust estimation by iteratively reweighted least squares with Huber's ρ
// (Huber, 1981), shared by the scalar calibration, the Euler-angle estimator
// and the joint inversion. Each solver keeps its own model and Jacobian; this
// module holds what they have in common:
//  * the scale: σ = 1.4826 · median|r − median r| (Gaussian-consistent MAD);
//  * Huber's weight w(u) = min(1, k/|u|) and loss for a standardised residual u;
//  * HuberNormal: the weighted normal equations A = Σ w JᵀJ, g = Σ w J r of a
//    Gauss–Newton step, and, when asked, the two sums of the sandwich
//    covariance A' = Σ ψ'(r) JᵀJ and B = Σ ψ(r)² JᵀJ, giving
//    Cov = m/(m − p) · A'⁻¹ B A'⁻¹ (Huber 1981, §7.6);
//  * the convergence test of the IRLS loops: a step below a fraction of every
//    parameter's σ.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

namespace fgmcal::robust {

/// Median of `v` (reorders it; the upper median for an even count).
double median_inplace(std::vector<double>& v);
/// The MAD scale of `r`, 1.4826 · median|r − median r|; `scratch` is reused storage.
double mad_sigma(std::span<const double> r, std::vector<double>& scratch);
/// The same, allocating its own scratch.
double mad_sigma(std::span<const double> r);

/// Keys whose unsigned order is the order of the values: any float, non-negative doubles.
inline std::uint64_t order_key(float x) {
  const auto u = std::bit_cast<std::uint32_t>(x);
  return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}
inline float from_order_key(std::uint64_t k) {
  const auto u = static_cast<std::uint32_t>(k);
  return std::bit_cast<float>((u & 0x80000000u) ? (u & 0x7fffffffu) : ~u);
}
inline std::uint64_t order_key_nonnegative(double x) { return std::bit_cast<std::uint64_t>(x); }

/// The k-th smallest (0-based) of the keys of `bits` bits (32 or 64) that each(visit) passes to
/// visit(key), one call per key, the same keys on every call: radix selection, 16 bits a pass,
/// so it reads the keys bits/16 times and copies none of them. k must be below their count.
template <class Each>
std::uint64_t kth_smallest_key(std::size_t k, int bits, Each&& each) {
  std::vector<std::size_t> hist(std::size_t{1} << 16);
  std::uint64_t prefix = 0;
  for (int fixed = 0; fixed < bits; fixed += 16) {
    const int shift = bits - fixed - 16;
    std::fill(hist.begin(), hist.end(), 0);
    if (fixed == 0) {
      each([&](std::uint64_t key) { ++hist[(key >> shift) & 0xffffu]; });
    } else {
      each([&](std::uint64_t key) {
        if ((key >> (shift + 16)) == prefix) ++hist[(key >> shift) & 0xffffu];
      });
    }
    std::size_t bin = 0;
    for (; bin + 1 < hist.size() && k >= hist[bin]; ++bin) k -= hist[bin];
    prefix = (prefix << 16) | bin;
  }
  return prefix;
}

/// The median (the upper one for an even count) and the MAD scale 1.4826 · median|r − median r|
/// of the `count` single-precision values that each(visit) passes to visit(float): the values
/// median_inplace and mad_sigma give on a copy of them held as doubles, with no copy.
template <class Each>
std::pair<double, double> median_and_mad_sigma(std::size_t count, Each&& each) {
  if (count == 0) return {std::nan(""), std::nan("")};
  const double med = from_order_key(kth_smallest_key(count / 2, 32, [&](auto&& visit) {
    each([&](float x) { visit(order_key(x)); });
  }));
  const std::uint64_t dev = kth_smallest_key(count / 2, 64, [&](auto&& visit) {
    each([&](float x) { visit(order_key_nonnegative(std::abs(x - med))); });
  });
  return {med, 1.4826 * std::bit_cast<double>(dev)};
}

/// Huber weight of a standardised residual u = r/σ with threshold k.
inline double huber_weight(double u, double k) { return std::abs(u) <= k ? 1.0 : k / std::abs(u); }
/// Huber loss ρ(u): u²/2 inside the threshold, k|u| − k²/2 outside.
inline double huber_loss(double u, double k) { return std::abs(u) <= k ? 0.5 * u * u : k * std::abs(u) - 0.5 * k * k; }

/// Huber-weighted normal equations for p parameters, filled one residual at a time.
/// Rows are gathered in blocks of kBlock and summed by matrix products (vectorised),
/// the same sums as row by row up to the order of the additions.
class HuberNormal {
 public:
  static constexpr int kBlock = 128;
  explicit HuberNormal(int parameters = 0) : p_(parameters) {}
  /// Clears the sums; with `sandwich`, A' and B are accumulated as well.
  void reset(int parameters, bool sandwich);
  /// Adds residual r with Jacobian row J (p values) at Huber threshold c (in
  /// the residual's units: k·σ).
  void add(const double* J, double r, double c) {
    const double a = std::abs(r);
    const bool inside = a <= c;
    const double w = inside ? 1.0 : c / a;
    double* row = rows_.data() + static_cast<std::ptrdiff_t>(m_) * p_;
    for (int i = 0; i < p_; ++i) row[i] = J[i];
    w_[m_] = w;
    wr_[m_] = w * r;
    if (sandwich_) {
      psi2_[m_] = inside ? r * r : c * c;
      inside_[m_] = inside ? 1.0 : 0.0;
    }
    if (++m_ == kBlock) flush();
  }
  /// Sums the last rows and makes the matrices exactly symmetric (from their lower
  /// triangles); call after the last add().
  void finish();

  [[nodiscard]] int parameters() const { return p_; }
  [[nodiscard]] const Eigen::MatrixXd& normal_matrix() const { return A_; }
  [[nodiscard]] const Eigen::VectorXd& gradient() const { return g_; }
  /// The Gauss–Newton step −A⁻¹ g (residuals defined as observed − model with J = ∂r/∂x).
  [[nodiscard]] Eigen::VectorXd step() const;
  /// σ of each parameter if the data had scale `sigma`: sqrt(σ² diag A⁻¹).
  [[nodiscard]] Eigen::VectorXd parameter_sigma(double sigma) const;
  /// True when |dx_i| < fraction · σ_i for every parameter (σ from parameter_sigma).
  [[nodiscard]] bool step_small(const Eigen::VectorXd& dx, double sigma, double fraction) const;
  /// The sandwich covariance m/(m − p) A'⁻¹ B A'⁻¹ for m residuals (needs reset(…, true)).
  [[nodiscard]] Eigen::MatrixXd sandwich_covariance(double m) const;
  /// Condition number of the Jacobi-scaled normal matrix (∞ when singular).
  [[nodiscard]] double scaled_condition() const;

 private:
  void flush();

  int p_ = 0;
  bool sandwich_ = false;
  Eigen::MatrixXd A_, B_, Ap_;
  Eigen::VectorXd g_;
  // The block of rows not yet summed: m_ rows of p_ values (row-major), their weights w,
  // w·r, ψ² and whether inside the threshold (ψ' = 1).
  int m_ = 0;
  std::vector<double> rows_;
  Eigen::VectorXd w_, wr_, psi2_, inside_;
  Eigen::MatrixXd scaled_;
};

}  // namespace fgmcal::robust
