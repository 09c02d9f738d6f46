// The scalar-calibration service: calibrates every complete day that has no
// result, or whose data changed after its result, and stores the day record
// (calib::day_json) with the software version and configuration hash. With
// calibration.model = spline it then refits the B-spline curve over the
// trailing window of complete days ending at the latest one (when that day's
// data or the window changed since the last fit) and stores the curve with
// its revision and the curve's day records (store::put_scalar_curve).
#pragma once

#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/pipeline/service.hpp"

namespace fgmcal::pipeline {

class Scalar final : public Service {
 public:
  explicit Scalar(const config::Config& c, zmq::context_t* shared = nullptr);

 private:
  void work(const bus::Message* m) override;
  void refit_curve();
  auxdata::Preflight pre_;
  calib::DailyOptions o_;
};

}  // namespace fgmcal::pipeline
