// Model files: SHC (ICD §5, as IGRF and CHAOS are distributed) and NOAA's
// WMM .COF; writing coefficient sets back to SHC; where the shipped model
// files are found.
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

/// Folder of the shipped model files: `configured` when given, else
/// $FGMCAL_DATA_DIR/models, else the source tree's config/models, else the
/// installed share/fgmcal/models. Throws when none exists.
std::string model_dir(const std::string& configured = "");
/// A model named in a command or configuration: an existing path as it is, or
/// the bare name of a file in model_dir(configured). Throws naming the model.
std::string resolve_model(const std::string& name_or_path, const std::string& configured_dir = "");
std::vector<std::string> resolve_models(const std::vector<std::string>& names, const std::string& configured_dir = "");

}  // namespace fgmcal::geomag
