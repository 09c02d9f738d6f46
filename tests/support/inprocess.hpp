// The four services in the test's own process (inproc sockets), stepped in turn, with the
// store and a products writer to look at what they made: what the functional tests that run
// the whole pipeline on a simulation share. The telemetry is spooled from `dir`/telemetry.
#pragma once

#include <chrono>
#include <filesystem>
#include <functional>

#include "fgmcal/config/config.hpp"
#include "fgmcal/pipeline/euler.hpp"
#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/pipeline/products.hpp"
#include "fgmcal/pipeline/scalar.hpp"
#include "fgmcal/products/writer.hpp"
#include "fgmcal/store/store.hpp"
#include "services.hpp"

namespace fgmcal::test {

class InProcessPipeline {
 public:
  InProcessPipeline(const std::filesystem::path& dir, const config::Config& c)
      : spooled_((spool_telemetry(dir, c), true)),
        ingest_(c, &ctx_),
        scalar_(c, &ctx_),
        euler_(c, &ctx_),
        products_(c, &ctx_),
        db(c.paths.database),
        writer(c) {}
  /// Steps every service until `done()` holds or `timeout` has passed; returns done().
  bool step_until(const std::function<bool()>& done, std::chrono::seconds timeout = std::chrono::seconds(600)) {
    using namespace std::chrono_literals;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline && !done()) {
      ingest_.step(5ms);
      scalar_.step(5ms);
      euler_.step(5ms);
      products_.step(5ms);
    }
    return done();
  }

 private:
  bool spooled_;
  zmq::context_t ctx_;
  pipeline::Ingest ingest_;
  pipeline::Scalar scalar_;
  pipeline::Euler euler_;
  pipeline::Products products_;

 public:
  store::Store db;
  products::Writer writer;
};

/// Every one of the `days` ingested days complete, and a product of each recorded.
inline bool days_complete_with_products(store::Store& db, std::size_t days) {
  const auto d = db.ingest_days();
  return d.size() == days && d.back().complete && db.products().size() == days;
}

}  // namespace fgmcal::test
