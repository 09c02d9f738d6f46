// The scalar-calibration service: calibrates every complete day that has no
// result, or whose data changed after its result, and stores the day record
// (calib::day_json) with the software version and configuration hash. With
// calibration.model = spline it then fits the B-spline curve over the trailing
// window of complete days ending with each complete day, in date order (each
// window once, again when the data of one of its days change), and stores
// each curve with its revision and its day records (store::put_curve): the
// curves depend on the data, not on when or how fast the days completed.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/pipeline/service.hpp"
#include "fgmcal/spline/scalar_spline.hpp"

namespace fgmcal::pipeline {

class Scalar final : public Service {
 public:
  explicit Scalar(const config::Config& c, zmq::context_t* shared = nullptr);
  /// A day's columns and pairs from the kernel and back: a heap that kept them between the
  /// days fragmented, and its peak grew with the history (see service.hpp).
  static constexpr std::size_t kHeapMmapOctets = std::size_t{1} << 20;

 private:
  void work(const bus::Message* m) override;
  /// Fits the stale windows ending by `last_end`, in date order.
  void refit_curve(const std::string& last_end);
  // What the curve needs of a day: its pairs linearized at its daily fit, in bins of 6 h
  // (spline::linearize_pairs, about 70 kB a day whatever the rate), with what its day record
  // needs: the date, pairing counts and mean temperatures.
  struct CurveDay {
    long revision = 0;  ///< of the ingest day the pairs were made from
    std::vector<spline::LinearizedBin> bins;
    calib::DayResult stub;
  };
  /// The day's FGM–CDSM pairs from its archive file (calib::pair_scalar over the UTC day).
  std::vector<calib::ScalarPair> pair_day(const std::string& date, calib::PairingStats& stats) const;
  CurveDay curve_day(const std::string& date, long revision, const std::vector<calib::ScalarPair>& pairs,
                     const calib::PairingStats& pairing, const calib::ScalarParameters& daily_fit) const;
  auxdata::Preflight pre_;
  calib::DailyOptions o_;
  // The days of the last window fitted and those calibrated since, kept across work() calls
  // (with model spline): the daily fit pairs a day once for both fits, and a window is fitted
  // from its days' bins, without their pairs.
  std::map<std::string, CurveDay> curve_days_;
};

}  // namespace fgmcal::pipeline
