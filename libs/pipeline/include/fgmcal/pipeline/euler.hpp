// The Euler-estimation service: estimates every segment whose days all have
// scalar results, when it has none or its inputs (the days' scalar results,
// the index files) have a newer revision than the one it was computed from; stores the segment record (euler::segment_json) and
// the periodogram of each angle's series so far.
#pragma once

#include <string>
#include <vector>

#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/pipeline/service.hpp"

namespace fgmcal::pipeline {

class Euler final : public Service {
 public:
  explicit Euler(const config::Config& c, zmq::context_t* shared = nullptr);

 private:
  void work(const bus::Message* m) override;
  void store_periodograms();
  void run_segment(double a, double b, const std::vector<std::string>& dates, const std::string& start, long source_revision);
  auxdata::Preflight pre_;
  geomag::FieldModel model_;
  euler::RunOptions o_;
};

}  // namespace fgmcal::pipeline
