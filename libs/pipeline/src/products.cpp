// The product-writer service (see products.hpp).
#include "fgmcal/pipeline/products.hpp"

namespace fgmcal::pipeline {

Products::Products(const config::Config& c, zmq::context_t* shared)
    : Service(c, "products", c.endpoints.products, {c.endpoints.euler, c.endpoints.scalar},
              {bus::topic::euler_done, bus::topic::scalar_done, bus::topic::curve_done}, shared),
      writer_(c) {}

void Products::work(const bus::Message* m) {
  // A plan reads the whole history: on a result, or every 10 s.
  const auto now = std::chrono::steady_clock::now();
  if (!m && now < next_plan_) return;
  next_plan_ = now + std::chrono::seconds(10);
  for (const auto& due : writer_.plan(store_)) {
    if (stop_requested()) return;
    try {
      attempt("product", due.date, [&] {
        const store::ProductRecord p = writer_.write(store_, due, &stop_requested());
        pub_.publish(bus::ProductDone{p.date, p.path, p.calibration_version});
        unit_done("product", p.date);
        spdlog::info("event=product_done date={} rows={} version={} geometry={}", p.date, p.rows, p.calibration_version,
                     writer_.last_geometry());
      });
    } catch (const products::Cancelled&) {
      spdlog::info("event=product_cancelled date={}: stopping; the day is written after the restart", due.date);
      return;
    }
  }
}

}  // namespace fgmcal::pipeline
