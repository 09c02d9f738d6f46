// Synthetic observations from a known model, for the solver's tests and the
// benchmark: MSS-1-like vectors below 41° in a random FGM attitude, Swarm-like
// vectors above 41° and scalars above 55° latitude, at 440–470 km, with
// Gaussian noise and optional outliers. The field comes from the synthesis
// kernel (geomag::Synthesizer), independently of the solver's design basis.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "fgmcal/invert/inversion.hpp"

namespace fgmcal::invert {

struct SyntheticTruth {
  int internal_degree = 0, external_degree = 0;
  std::vector<double> internal, external;          ///< layout of geomag/model.hpp
  std::array<double, 3> dst_coefficients{};        ///< q̃10, q̃11, s̃11
  double q1_induction = 0.27;
  std::vector<std::array<double, 3>> euler_rad;    ///< per set
};

struct SyntheticSpec {
  std::size_t observations = 10000;
  double noise_nT = 0.0;
  double outlier_fraction = 0.0;  ///< values with an added error uniform in ±20 nT
  std::uint64_t seed = 1;
};

std::vector<Observation> synthetic_observations(const SyntheticTruth& t, const SyntheticSpec& s);

}  // namespace fgmcal::invert
