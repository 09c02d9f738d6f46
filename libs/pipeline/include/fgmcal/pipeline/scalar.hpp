// The scalar-calibration service: calibrates every complete day that has no
// result, or whose data changed after its result, and stores the day record
// (calib::day_json) with the software version and configuration hash.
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
  auxdata::Preflight pre_;
  calib::DailyOptions o_;
};

}  // namespace fgmcal::pipeline
