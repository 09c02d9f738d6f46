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
  auto next = now + std::chrono::seconds(10);
  // The round's plan in pages of a few days in date order (a due day holds its records parsed):
  // each page starts after the last day of the one before, so every due day is tried once a
  // round, also past days whose writing fails.
  constexpr std::size_t kDaysPerPage = 2;
  std::string from;
  for (;;) {
    const auto due_days = writer_.plan(store_, from, "", false, kDaysPerPage);
    if (const auto t = writer_.next_settled()) next = std::min(next, *t);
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
    if (due_days.size() < kDaysPerPage) break;
    from = due_days.back().date + "~";  // after that date ("YYYY-MM-DD~" sorts after it, before the next)
  }
  next_plan_ = next;
}

}  // namespace fgmcal::pipeline
