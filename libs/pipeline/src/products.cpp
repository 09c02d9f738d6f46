// The product-writer service (see products.hpp).
#include "fgmcal/pipeline/products.hpp"

namespace fgmcal::pipeline {

Products::Products(const config::Config& c, zmq::context_t* shared)
    : Service(c, "products", c.endpoints.products, {c.endpoints.euler, c.endpoints.scalar},
              {bus::topic::euler_done, bus::topic::scalar_done, bus::topic::curve_done}, shared),
      writer_(c) {
  writer_.set_settle(c.products.settle_s);
}

void Products::work(const bus::Message* m) {
  // A plan looks at the whole history (reading what changed): on a result, every 10 s, and when
  // a day held back for its inputs to settle is ready.
  const auto now = std::chrono::steady_clock::now();
  if (!m && now < next_plan_) return;
  // A few days a plan (each holds its records parsed); with more due, the next step plans again.
  constexpr std::size_t kDaysPerPlan = 2;
  const auto due_days = writer_.plan(store_, "", "", false, kDaysPerPlan);
  next_plan_ = due_days.size() == kDaysPerPlan
                   ? now
                   : std::min(now + std::chrono::seconds(10), writer_.next_settled().value_or(now + std::chrono::seconds(10)));
  for (const auto& due : due_days) {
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
