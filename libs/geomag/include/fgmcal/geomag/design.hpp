// Basis functions of B = −∇V per Gauss coefficient (the columns of the design
// matrix of a field-model inversion).
//
// For a unit value of coefficient k (layout of model.hpp) at a point, the
// field components (B_r, B_θ, B_φ) [nT per nT], internal or external source,
// so that B = Σ_k c_k · basis_k equals the synthesis of the coefficient set c.
// Schmidt semi-normalised P_n^m with the recursion carried on P_n^m / sin θ
// for m ≥ 1 and ∂P/∂θ from the differentiated recursion: finite and correct
// at the poles.
#pragma once

#include <vector>

#include "fgmcal/geomag/model.hpp"

namespace fgmcal::geomag {

class DesignBasis {
 public:
  explicit DesignBasis(int nmax);
  [[nodiscard]] int nmax() const { return nmax_; }
  [[nodiscard]] int count() const { return coefficient_count(nmax_); }

  /// Fills br, bt, bp (each count() values) at radius [km], colatitude and longitude [rad].
  void compute(Source source, double r_km, double theta, double phi, double* br, double* bt, double* bp) const;

 private:
  int nmax_;
  std::vector<double> diag_, a_, b_;  // P_m^m factor per m; off-diagonal factors per (n, m)
};

}  // namespace fgmcal::geomag
