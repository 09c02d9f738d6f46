// The product-writer service: after each scalar or Euler result, writes the
// calibrated product of every day that is due (products::Writer::plan) and
// announces it (product.done).
#pragma once

#include "fgmcal/pipeline/service.hpp"
#include "fgmcal/products/writer.hpp"

namespace fgmcal::pipeline {

class Products final : public Service {
 public:
  explicit Products(const config::Config& c, zmq::context_t* shared = nullptr);

 private:
  void work(const bus::Message* m) override;
  products::Writer writer_;
};

}  // namespace fgmcal::pipeline
