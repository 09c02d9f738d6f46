// The Euler-estimation service: estimates every segment whose days all have
// scalar results, when it has none or its inputs (the days' scalar results,
// the index files) have a newer revision than the one it was computed from; stores the segment record (euler::segment_json) and
// the periodogram of each angle's series so far.
//
// With calibration.model = spline it also keeps each segment's selected samples
// linearized at its fit (spline::linearize_samples, in Config::euler_bins_file,
// tagged with the input revision they were computed from) and fits the angles (and
// the external terms) as B-splines over the trailing window of calibration.window_days
// ending with each usable segment, in time order, from the bins of the window's
// segments; it stores the curve with its revision and the curve at the
// middle of each of the window's segments (store::put_curve, Curve::euler).
#pragma once

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/pipeline/service.hpp"

namespace fgmcal::pipeline {

/// The periodogram of each angle's series of usable segments in the store (at their
/// middles; euler::series_periodogram), stored with put_periodogram; nothing below 6
/// segments. The Euler service's, and `estimate-euler --db`'s.
void store_periodograms(store::Store& s);

class Euler final : public Service {
 public:
  explicit Euler(const config::Config& c, zmq::context_t* shared = nullptr);
  /// A day's columns and geometry and the curve fit's pages from the kernel and back (see Scalar).
  static constexpr std::size_t kHeapMmapOctets = std::size_t{1} << 20;

 private:
  void work(const bus::Message* m) override;
  void store_periodograms();
  void refit_curve();
  void fit_curve_window(const std::vector<store::SegmentIndex>& segments, const store::SegmentIndex& last,
                        std::map<std::pair<std::string, std::string>, long>& fitted);
  void run_segment(double a, double b, const std::vector<std::string>& dates, const std::string& start, long source_revision);
  auxdata::Preflight pre_;
  geomag::FieldModel model_;
  euler::RunOptions o_;
};

}  // namespace fgmcal::pipeline
