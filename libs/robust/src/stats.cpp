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

}  // namespace fgmcal::robust
