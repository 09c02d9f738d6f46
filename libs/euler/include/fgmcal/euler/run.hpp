// The Euler-angle estimation over a mission, segment by segment, with the
// validation and the periodicity analysis: what `fgmcal estimate-euler`
// prints and the pipeline's Euler service stores.
#pragma once

#include <nlohmann/json.hpp>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/euler/euler.hpp"

namespace fgmcal::euler {

struct RunOptions {
  double segment_days = 1.0;
  Selection selection = Selection::preset("night");
  std::string selection_name = "night";
  EulerOptions euler;
  GeometryOptions geometry;
  std::optional<double> from_mjd2000, to_mjd2000;
};

struct SegmentResult {
  double start_mjd2000 = 0.0, end_mjd2000 = 0.0;
  EulerResult fit;
  double ascending_node_lt_h = std::numeric_limits<double>::quiet_NaN();
  double ascending_node_mlt_h = std::numeric_limits<double>::quiet_NaN();
  GeometryStats geometry;
  ResidualStats model_residuals, vfm_residuals;  ///< of this segment (usable fits)
};

/// Scalar parameters per day from daily results (usable days only).
ScalarByDay scalar_by_day(const std::vector<calib::DayResult>& days);
/// The same from the JSON of `fgmcal calibrate-scalar --json` (or its "days" array).
ScalarByDay scalar_by_day(const nlohmann::json& j);

/// One segment: samples, selection, fit; residual statistics merged into the totals given.
SegmentResult run_segment(const dataset::Dataset& d, const ScalarByDay& scalar, const auxdata::Preflight& pre,
                          const geomag::FieldModel& model, const auxdata::GeomagneticIndices& idx, double start_mjd2000,
                          double end_mjd2000, const RunOptions& o, std::map<std::string, std::size_t>* selection_counts,
                          ResidualStats* model_totals, ResidualStats* vfm_totals);

/// The whole run as JSON (keys of the estimate-euler CLI).
nlohmann::json run(const dataset::Dataset& d, const ScalarByDay& scalar, const auxdata::Preflight& pre,
                   const geomag::FieldModel& model, const auxdata::GeomagneticIndices& idx, const RunOptions& o);

nlohmann::json segment_json(const SegmentResult& s);
nlohmann::json residual_json(const ResidualStats& r, bool histogram = true);
/// Series statistics and periodograms of the usable segments.
nlohmann::json series_json(const std::vector<SegmentResult>& segs);
void merge(ResidualStats& into, const ResidualStats& part);
ResidualStats empty_residuals();

}  // namespace fgmcal::euler
