// Spectra of coefficient sets.
#include <cmath>
#include <stdexcept>

#include "fgmcal/geomag/model.hpp"

namespace fgmcal::geomag {

std::vector<double> lowes_mauersberger(std::span<const double> c, int nmax, double r_km, Source source) {
  if (static_cast<int>(c.size()) < coefficient_count(nmax)) throw std::invalid_argument("too few coefficients");
  std::vector<double> r(nmax, 0.0);
  const double ratio = kReferenceRadiusKm / r_km;
  for (int n = 1; n <= nmax; ++n) {
    double sum = 0.0;
    for (int k = coefficient_index(n, 0); k < coefficient_index(n, 0) + 2 * n + 1; ++k) sum += c[k] * c[k];
    r[n - 1] = source == Source::internal ? (n + 1) * std::pow(ratio, 2 * n + 4) * sum
                                          : n * std::pow(1.0 / ratio, 2 * n - 2) * sum;
  }
  return r;
}

std::vector<double> degree_correlation(std::span<const double> a, std::span<const double> b, int nmax) {
  const auto need = static_cast<std::size_t>(coefficient_count(nmax));
  if (a.size() < need || b.size() < need) throw std::invalid_argument("too few coefficients");
  std::vector<double> rho(nmax, 0.0);
  for (int n = 1; n <= nmax; ++n) {
    double ab = 0.0, aa = 0.0, bb = 0.0;
    for (int k = coefficient_index(n, 0); k < coefficient_index(n, 0) + 2 * n + 1; ++k) {
      ab += a[k] * b[k];
      aa += a[k] * a[k];
      bb += b[k] * b[k];
    }
    rho[n - 1] = (aa > 0.0 && bb > 0.0) ? ab / std::sqrt(aa * bb) : 0.0;
  }
  return rho;
}

}  // namespace fgmcal::geomag
