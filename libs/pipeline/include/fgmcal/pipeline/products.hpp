// The product-writer service: after each scalar or Euler result, and every
// 10 s besides (index files, late data, a restart), writes the products of
// every day that is due (products::Writer::plan) and announces them
// (product.done).
#pragma once

#include <chrono>

#include "fgmcal/pipeline/service.hpp"
#include "fgmcal/products/writer.hpp"

namespace fgmcal::pipeline {

class Products final : public Service {
 public:
  explicit Products(const config::Config& c, zmq::context_t* shared = nullptr);

 private:
  void work(const bus::Message* m) override;
  products::Writer writer_;
  std::chrono::steady_clock::time_point next_plan_{};
};

}  // namespace fgmcal::pipeline
