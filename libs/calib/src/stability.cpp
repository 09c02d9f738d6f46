// Linear trends of the daily parameters, scatter about the trend and the
// correlation with temperature (see stability.hpp).
#include "fgmcal/calib/stability.hpp"

#include <cmath>
#include <vector>

namespace fgmcal::calib {

double pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const std::size_t n = a.size();
  if (n < 3) return 0.0;
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= n;
  mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

Trend trend(std::span<const double> day, std::span<const double> values, std::span<const double> ts,
            std::span<const double> te) {
  std::vector<double> x, y, a, b;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i]) || !std::isfinite(day[i])) continue;
    x.push_back(day[i]);
    y.push_back(values[i]);
    if (!ts.empty()) a.push_back(ts[i]);
    if (!te.empty()) b.push_back(te[i]);
  }
  Trend t;
  t.n = x.size();
  if (t.n == 0) return t;
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < t.n; ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= t.n;
  my /= t.n;
  t.mean = my;
  if (t.n < 3) return t;
  double sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < t.n; ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  t.slope_per_day = sxx > 0 ? sxy / sxx : 0.0;
  double ss = 0;
  for (std::size_t i = 0; i < t.n; ++i) {
    const double r = y[i] - (my + t.slope_per_day * (x[i] - mx));
    ss += r * r;
  }
  const double s2 = ss / static_cast<double>(t.n - 2);
  t.std_about_trend = std::sqrt(s2);
  t.slope_sigma = sxx > 0 ? std::sqrt(s2 / sxx) : 0.0;
  if (a.size() == t.n) t.corr_t_sensor = pearson(y, a);
  if (b.size() == t.n) t.corr_t_electronics = pearson(y, b);
  return t;
}

}  // namespace fgmcal::calib
