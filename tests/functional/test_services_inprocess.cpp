// The four services driven in one process: each is built from a configuration
// with its store path, folders and inproc:// endpoints injected, and a shared
// ZeroMQ context; step() runs one round. Two simulated days go through
// ingest, scalar, Euler and products, and a subscriber of the product topic
// receives typed notifications. Waits are bounded by a time-out.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

#include "../support/process.hpp"
#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/pipeline/euler.hpp"
#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/pipeline/products.hpp"
#include "fgmcal/pipeline/scalar.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using namespace fgmcal;

TEST(ServicesInProcess, TwoDaysThroughAllFourServices) {
  nlohmann::json sc;
  sc["swarm"] = {{"enabled", false}};
  const fs::path dir = test::run_sim("inprocess", 2, 0.5, 21, sc);
  const fs::path work = dir / "work";
  config::Config c = test::local_config(dir, work, test::Sockets::inproc);
  c.ingest.idle_complete_s = 0.5;
  c.validate();
  fs::create_directories(c.paths.spool);
  for (const auto& e : fs::directory_iterator(dir / "telemetry")) fs::copy_file(e.path(), fs::path(c.paths.spool) / e.path().filename());

  zmq::context_t ctx;
  // Publishers bind before their subscribers connect (inproc needs the bind first).
  pipeline::Ingest ingest(c, &ctx);
  pipeline::Scalar scalar(c, &ctx);
  pipeline::Euler euler(c, &ctx);
  pipeline::Products products(c, &ctx);
  EXPECT_EQ(ingest.name(), "ingest");
  EXPECT_EQ(products.endpoint(), "inproc://products");
  bus::Subscriber listener(ctx, {c.endpoints.products}, {bus::topic::product_done});

  std::vector<bus::ProductDone> done;
  store::Store db(c.paths.database, store::Store::Mode::read_only);
  const auto deadline = std::chrono::steady_clock::now() + 300s;
  while (std::chrono::steady_clock::now() < deadline && done.size() < 2) {
    ingest.step(5ms);
    scalar.step(5ms);
    euler.step(5ms);
    products.step(5ms);
    while (auto m = listener.receive(0ms)) done.push_back(m->as<bus::ProductDone>());
  }
  ASSERT_EQ(done.size(), 2u) << "products announced before the time-out";
  EXPECT_EQ(done[0].date, "2023-11-20");
  EXPECT_EQ(done[1].date, "2023-11-21");

  // The store holds every unit, and each product is the one announced.
  const auto days = db.ingest_days();
  ASSERT_EQ(days.size(), 2u);
  for (const auto& d : days) EXPECT_TRUE(d.complete) << d.date;
  const auto scal = db.scalar_days();
  ASSERT_EQ(scal.size(), 2u);
  for (const auto& s : scal) {
    EXPECT_TRUE(s.record.at("usable").get<bool>()) << s.date;
    EXPECT_EQ(s.record.at("record_version").get<int>(), calib::kDayRecordVersion);
  }
  const auto segs = db.euler_segments();
  ASSERT_EQ(segs.size(), 2u);
  for (const auto& e : segs) EXPECT_TRUE(euler::read_segment_record(e.record).usable) << e.start_utc;
  const auto prods = db.products();
  ASSERT_EQ(prods.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(prods[i].path, done[i].path);
    EXPECT_EQ(prods[i].calibration_version, done[i].calibration_version);
    EXPECT_TRUE(fs::exists(prods[i].path));
    EXPECT_GT(prods[i].rows, 20000);  // 0.5 Hz: 43 200 samples a day, less the ones without attitude or position
  }
  // Nothing is due any more: the batch writer (fgmcal products) agrees with the service.
  store::Store rw(c.paths.database);
  EXPECT_TRUE(products::Writer(c).plan(rw).empty());
}

// The service processes take exactly `--config FILE` (CLI11): anything else is refused with a message.
TEST(ServiceMains, RefuseUnknownArgumentsAndMissingConfiguration) {
  for (const char* svc : {"fgmcal-ingest", "fgmcal-scalar", "fgmcal-euler", "fgmcal-products"}) {
    const std::string exe = std::string(FGMCAL_BIN_DIR) + "/" + svc;
    auto r = test::run_command(exe + " --config " + FGMCAL_SOURCE_DIR + "/config/mss1a.json --frobnicate 3");
    EXPECT_NE(r.status, 0) << svc;
    EXPECT_NE(r.out.find("frobnicate"), std::string::npos) << svc << ": " << r.out;
    r = test::run_command(exe);
    EXPECT_NE(r.status, 0) << svc;
    EXPECT_NE(r.out.find("--config"), std::string::npos) << svc << ": " << r.out;
    r = test::run_command(exe + " --config /nonexistent/x.json");
    EXPECT_NE(r.status, 0) << svc;
    EXPECT_NE(r.out.find("/nonexistent/x.json"), std::string::npos) << svc << ": " << r.out;
    r = test::run_command(exe + " --version");
    EXPECT_EQ(r.status, 0) << svc;
    EXPECT_EQ(r.out.rfind("fgmcal ", 0), 0u) << svc << ": " << r.out;
  }
}
