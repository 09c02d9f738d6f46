// FGM–CDSM pairs for the scalar calibration, from decoded telemetry and the
// pre-flight file (ICD §6): each FGM sample corrected with the pre-flight
// file, with the CDSM magnitude at its time tag (the sample with the same
// tag, or linear interpolation between neighbours at most `max_gap_s`
// apart), the CDSM rate, and the HK quantities in force.
#pragma once

#include <vector>

#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/dataset/dataset.hpp"

namespace fgmcal::calib {

struct PairingOptions {
  /// CDSM neighbours further apart than this: no pair. 0: 1.5 × the CDSM's own
  /// cadence (median interval), so that any sampling rate works.
  double max_gap_s = 0.0;
  double hk_max_age_s = 0.0;  ///< HK sample at or before the FGM tag, at most this old; 0: 1.5 × its cadence
};

struct PairingStats {
  std::size_t fgm = 0;       ///< FGM samples in the period
  std::size_t paired = 0;
  std::size_t unpaired = 0;  ///< no CDSM (or no HK when needed) close enough
};

/// Pairs for FGM tags in [t_from, t_to) (TAI seconds since 1958).
std::vector<ScalarPair> pair_scalar(const dataset::Dataset& d, const auxdata::Preflight& pre, double t_from,
                                    double t_to, bool need_hk, const PairingOptions& o, PairingStats& stats);

}  // namespace fgmcal::calib
