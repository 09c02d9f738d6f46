// Residual statistics with histograms (see stats.hpp).
#include "fgmcal/robust/stats.hpp"

#include <algorithm>
#include <cmath>

namespace fgmcal::robust {

Accumulator::Accumulator(double bin_min, double bin_width, int bins) {
  h_.bin_min = bin_min;
  h_.bin_width = bin_width;
  h_.counts.assign(static_cast<std::size_t>(std::max(0, bins)), 0);
}

void Accumulator::add(double v) {
  ++n_;
  sum_ += v;
  sum2_ += v * v;
  if (h_.counts.empty()) return;
  const double b = std::floor((v - h_.bin_min) / h_.bin_width);
  if (b < 0) {
    ++h_.below;
  } else if (b >= static_cast<double>(h_.counts.size())) {
    ++h_.above;
  } else {
    ++h_.counts[static_cast<std::size_t>(b)];
  }
}

void Accumulator::merge(const Accumulator& o) {
  n_ += o.n_;
  sum_ += o.sum_;
  sum2_ += o.sum2_;
  for (std::size_t i = 0; i < h_.counts.size() && i < o.h_.counts.size(); ++i) h_.counts[i] += o.h_.counts[i];
  h_.below += o.h_.below;
  h_.above += o.h_.above;
}

Summary Accumulator::summary() const {
  Summary s;
  s.n = n_;
  if (n_ == 0) return s;
  const double n = static_cast<double>(n_);
  s.mean = sum_ / n;
  s.rms = std::sqrt(sum2_ / n);
  s.std = n_ > 1 ? std::sqrt(std::max(0.0, (sum2_ - sum_ * sum_ / n) / (n - 1))) : 0.0;
  return s;
}

nlohmann::json to_json(const Accumulator& a, bool with_histogram) {
  const Summary s = a.summary();
  nlohmann::json j = {{"n", s.n}, {"mean", s.mean}, {"std", s.std}, {"rms", s.rms}};
  if (with_histogram) {
    const Histogram& h = a.histogram();
    j["histogram"] = {{"bin_min_nT", h.bin_min}, {"bin_width_nT", h.bin_width}, {"counts", h.counts},
                      {"below", h.below}, {"above", h.above}};
  }
  return j;
}

// Integrated autocorrelation time τ = 1 + 2 Σ ρ_k of a series made of runs of
// consecutive samples (pairs never span a gap), summed while ρ_k + ρ_{k+1} > 0
// (Geyer's initial positive sequence).
double correlation_time(const std::vector<double>& t, const std::vector<double>& r) {
  const std::size_t n = r.size();
  if (n < 20) return 1.0;
  std::vector<double> dt;
  for (std::size_t i = 1; i < n; ++i) dt.push_back(t[i] - t[i - 1]);
  std::nth_element(dt.begin(), dt.begin() + dt.size() / 2, dt.end());
  const double gap = 2.0 * std::max(1e-9, dt[dt.size() / 2]);
  std::vector<std::size_t> run(n, 0);  // start index of each sample's run
  for (std::size_t i = 1; i < n; ++i) run[i] = (t[i] - t[i - 1] > gap || t[i] < t[i - 1]) ? i : run[i - 1];
  double mean = 0.0, var = 0.0;
  for (double v : r) mean += v;
  mean /= static_cast<double>(n);
  for (double v : r) var += (v - mean) * (v - mean);
  var /= static_cast<double>(n);
  if (!(var > 0)) return 1.0;
  auto rho = [&](std::size_t k) {
    double c = 0.0;
    std::size_t m = 0;
    for (std::size_t i = k; i < n; ++i) {
      if (run[i] > i - k) continue;  // i − k is in an earlier run
      c += (r[i] - mean) * (r[i - k] - mean);
      ++m;
    }
    return m < 10 ? 0.0 : c / static_cast<double>(m) / var;
  };
  double tau = 1.0;
  for (std::size_t k = 1; k + 1 < std::min<std::size_t>(n, 400); k += 2) {
    const double pair = rho(k) + rho(k + 1);
    if (pair <= 0.0) break;
    tau += 2.0 * pair;
  }
  return std::max(1.0, tau);
}

}  // namespace fgmcal::robust
