// The calibration report: the source paper's figures and tables from the
// stored history alone (`fgmcal report`). report.html with its figures beside
// it (SVG and PNG), report.pdf (one page a figure, gnuplot's cairo terminal),
// and report.json with every number of the tables, for scripts and tests.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fgmcal/store/store.hpp"

namespace fgmcal::report {

struct ReportOptions {
  std::string from, to;            ///< UTC dates, [from, to); empty: the whole history
  bool pdf = true;                 ///< also report.pdf
  std::string gnuplot = "gnuplot"; ///< the gnuplot executable
  std::string model = "daily";     ///< scalar parameters: daily fits or the spline curve (parameter_series)
};

struct ReportResult {
  std::filesystem::path html, pdf, json;
  std::vector<std::filesystem::path> figures;  ///< every SVG and PNG written
  std::vector<std::string> notes;              ///< what could not be shown, and why
  std::vector<std::string> warnings;           ///< gnuplot's warnings (none in a good report)
  nlohmann::json tables;                       ///< the content of report.json
};

/// Nothing stored in the report's period (write_report writes nothing then).
struct NoData : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Writes the report of the history in `s` into `out` (created); throws NoData when the
/// period holds no scalar day, Euler segment or inversion (nothing written), and
/// std::runtime_error naming what failed (gnuplot missing or failing, an unwritable folder).
ReportResult write_report(store::Store& s, const std::filesystem::path& out, const ReportOptions& o = {});

}  // namespace fgmcal::report
