// The Euler-angle estimation over a mission, segment by segment, with the
// validation and the periodicity analysis: what `fgmcal estimate-euler`
// prints and the pipeline's Euler service stores.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>

#include "fgmcal/core/progress.hpp"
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
  progress::Callback progress;  ///< run: after each segment (called from one thread at a time)
  int threads = 1;              ///< run: segments in parallel on this many threads (0: every core); same results
  /// When set, called with each segment's samples after the selection (their
  /// flags set), from the thread that ran the segment: what a fit over many
  /// segments (the spline) collects.
  std::function<void(double start_mjd2000, const std::vector<VectorSample>& samples)> on_samples;
};

struct SegmentResult {
  double start_mjd2000 = 0.0, end_mjd2000 = 0.0;
  EulerResult fit;
  double ascending_node_lt_h = std::numeric_limits<double>::quiet_NaN();
  double ascending_node_mlt_h = std::numeric_limits<double>::quiet_NaN();
  GeometryStats geometry;
  ResidualStats model_residuals, vfm_residuals;  ///< of this segment (usable fits)
};


/// One segment: samples, selection, fit; residual statistics merged into the totals given.
SegmentResult run_segment(const dataset::Dataset& d, const ScalarByDay& scalar, const auxdata::Preflight& pre,
                          const geomag::FieldModel& model, const auxdata::GeomagneticIndices& idx, double start_mjd2000,
                          double end_mjd2000, const RunOptions& o, std::map<std::string, std::size_t>* selection_counts,
                          ResidualStats* model_totals, ResidualStats* vfm_totals);
/// The same, freeing the data once the samples are built: a service's peak memory then holds
/// the day's telemetry or its samples with the fit's work, not both.
SegmentResult run_segment(dataset::Dataset&& d, const ScalarByDay& scalar, const auxdata::Preflight& pre,
                          const geomag::FieldModel& model, const auxdata::GeomagneticIndices& idx, double start_mjd2000,
                          double end_mjd2000, const RunOptions& o, std::map<std::string, std::size_t>* selection_counts,
                          ResidualStats* model_totals, ResidualStats* vfm_totals);

/// The whole run as JSON (keys of the estimate-euler CLI).
nlohmann::json run(const dataset::Dataset& d, const ScalarByDay& scalar, const auxdata::Preflight& pre,
                   const geomag::FieldModel& model, const auxdata::GeomagneticIndices& idx, const RunOptions& o);

/// The segment record (what `fgmcal estimate-euler --json` prints per segment and
/// the Euler service stores), written here and read by read_segment_record only.
inline constexpr int kSegmentRecordVersion = 2;
nlohmann::json segment_json(const SegmentResult& s);

/// What the other parts of the system need of a stored segment record.
struct SegmentSummary {
  std::string start_utc, end_utc;
  bool usable = false;
  std::string reason;                  ///< why not usable
  std::array<double, 3> euler_deg{};   ///< 3-2-3, ASC → FGM
  std::array<double, 3> sigma_arcsec{};             ///< formal (independent residuals)
  std::array<double, 3> sigma_correlated_arcsec{};  ///< with the along-track correlation (older records: the formal)
  double ascending_node_mlt_h = std::numeric_limits<double>::quiet_NaN();
};
/// Reads a segment record (any version up to kSegmentRecordVersion); throws naming the segment and key.
SegmentSummary read_segment_record(const nlohmann::json& record);

nlohmann::json residual_json(const ResidualStats& r, bool histogram = true);
/// Series statistics and periodograms of the usable segments.
nlohmann::json series_json(const std::vector<SegmentResult>& segs);

}  // namespace fgmcal::euler
