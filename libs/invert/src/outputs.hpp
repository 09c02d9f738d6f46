// The products of a joint inversion in its output folder (internal to fgmcal::invert).
#pragma once

#include <vector>

#include "fgmcal/invert/run.hpp"

namespace fgmcal::invert {

/// Writes model.shc (only when the fit converged), residuals.csv,
/// parameters.csv, spectrum.csv, histograms.csv and result.json, and sets the
/// file names in the report.
void write_outputs(const InversionConfig& c, const GatheredData& g, const Solution& s, const std::vector<double>& gh,
                   Report& r);

}  // namespace fgmcal::invert
