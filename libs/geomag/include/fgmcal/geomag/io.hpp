// Model files: SHC (ICD §5, as IGRF and CHAOS are distributed) and NOAA's
// WMM .COF; writing coefficient sets back to SHC.
#pragma once

#include <optional>
#include <string>

#include "fgmcal/geomag/model.hpp"

namespace fgmcal::geomag {

/// Error in a model file; the message names the file and the line.
class ModelFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ShcReadOptions {
  /// Decimal-year convention; unset: 365.25-day years for B-splines of order > 2
  /// (CHAOS, as ChaosMagPy reads them), calendar years otherwise (IGRF: whole years).
  std::optional<YearConvention> years;
  Source source = Source::internal;
};

/// Reads an SHC file: comments (#), header `N_min N_max N_times order step [t_start t_end]`,
/// the epochs line, then `n m c(t1) … c(tN)` per coefficient.
ShModel read_shc(const std::string& path, const ShcReadOptions& options = {});

/// Reads a NOAA WMM coefficient file (epoch header, `n m g h gdot hdot` rows, 9999… end lines).
/// Valid for five years from the epoch; calendar decimal years.
ShModel read_cof(const std::string& path);

/// Reads SHC or COF by content (a COF starts with a single-epoch header line `epoch name date`).
ShModel read_model(const std::string& path, const ShcReadOptions& options = {});

/// Writes a static coefficient set as a single-epoch SHC file (readable by read_shc and ChaosMagPy).
void write_shc(const std::string& path, const std::vector<double>& coefficients, int nmin, int nmax,
               double epoch_decimal_year, const std::string& comment);

}  // namespace fgmcal::geomag
