// The scalar-calibration service: calibrates every complete day that has no
// result, or whose data changed after its result, and stores the day record
// (calib::day_json) with the software version and configuration hash. With
// calibration.model = spline it then fits the B-spline curve over the trailing
// window of complete days ending with each complete day, in date order (each
// window once, again when the data of one of its days change), and stores
// each curve with its revision and its day records (store::put_curve): the
// curves depend on the data, not on when or how fast the days completed.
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
