// Statistics of residuals: count, mean, standard deviation (n − 1) and rms,
// with a histogram of fixed bins that counts what falls outside it. One
// accumulator per component; accumulators of parts merge exactly.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <vector>

namespace fgmcal::robust {

struct Summary {
  std::size_t n = 0;
  double mean = 0.0, std = 0.0, rms = 0.0;
};

struct Histogram {
  double bin_min = -20.0, bin_width = 0.5;  ///< [nT] left edge of the first bin, bin width
  std::vector<std::size_t> counts;
  std::size_t below = 0, above = 0;         ///< values outside the bins
};

class Accumulator {
 public:
  /// Bins [bin_min + k·bin_width, bin_min + (k+1)·bin_width) for k < bins (none: no histogram).
  explicit Accumulator(double bin_min = -20.0, double bin_width = 0.5, int bins = 80);
  void add(double v);
  /// Adds another accumulator's values (same bins).
  void merge(const Accumulator& o);
  [[nodiscard]] Summary summary() const;
  [[nodiscard]] const Histogram& histogram() const { return h_; }
  [[nodiscard]] std::size_t count() const { return n_; }

 private:
  std::size_t n_ = 0;
  double sum_ = 0.0, sum2_ = 0.0;
  Histogram h_;
};

/// {"n", "mean", "std", "rms"} and, when asked, "histogram": {"bin_min_nT",
/// "bin_width_nT", "counts", "below", "above"}.
nlohmann::json to_json(const Accumulator& a, bool with_histogram = true);

/// Integrated autocorrelation time τ = 1 + 2 Σ ρ_k [samples] of residuals r at times t,
/// made of runs of consecutive samples (a gap above twice the median spacing starts a
/// run; lags never span one), summed while ρ_k + ρ_{k+1} > 0 (Geyer's initial positive
/// sequence), up to lag 400; 1 for white residuals and for fewer than 20. With τ, a σ
/// computed as if the residuals were independent becomes σ·√τ.
double correlation_time(const std::vector<double>& t, const std::vector<double>& r);

}  // namespace fgmcal::robust
