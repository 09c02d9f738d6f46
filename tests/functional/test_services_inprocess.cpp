// The four services driven in one process: each is built from a configuration
// with its store path, folders and inproc:// endpoints injected, and a shared
// ZeroMQ context; step() runs one round. Two simulated days go through
// ingest, scalar, Euler and products, and a subscriber of the product topic
// receives typed notifications. Waits are bounded by a time-out.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <memory>
#include <sstream>
#include <filesystem>
#include <thread>
#include <string>
#include <vector>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "../support/process.hpp"
#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/pipeline/euler.hpp"
#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/pipeline/products.hpp"
#include "fgmcal/pipeline/scalar.hpp"
#include "fgmcal/pipeline/service.hpp"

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
  // One product a day, announced once: the daily model (with the spline a product is made
  // again when a curve holding the next day arrives; MidnightJump runs that flow).
  c.calibration.model = "daily";
  c.euler.geometry_cache_days = 1;  // the day cache keeps the file of the day last written only
  c.validate();
  test::spool_telemetry(dir, c);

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
  // The day cache's retention: only the last day's file is left, and no temporary file.
  std::vector<std::string> cache;
  for (const auto& e : fs::directory_iterator(fs::path(c.geometry_file("2023-11-21")).parent_path()))
    cache.push_back(e.path().filename().string());
  EXPECT_EQ(cache, std::vector<std::string>{"MSS1A_GEO_2023-11-21.bin"});
}

// calibration.model = spline: the scalar service keeps the daily fits and refits the
// B-spline curve over the trailing window as days complete; the history holds
// each curve with its revision and the curve's day records, and `fgmcal trend
// --model spline` reads them.
TEST(ServicesInProcess, SplineModelStoresTheCurveAndItsDays) {
  nlohmann::json sc;
  sc["swarm"] = {{"enabled", false}};
  const fs::path dir = test::run_sim("inprocess-spline", 3, 0.5, 23, sc);
  const fs::path work = dir / "work";
  config::Config c = test::local_config(dir, work, test::Sockets::inproc);
  c.ingest.idle_complete_s = 0.5;
  c.calibration.model = "spline";
  c.calibration.knot_spacing_days = 1.0;
  c.calibration.window_days = 30.0;
  c.validate();
  test::spool_telemetry(dir, c);
  zmq::context_t ctx;
  pipeline::Ingest ingest(c, &ctx);
  pipeline::Scalar scalar(c, &ctx);
  store::Store db(c.paths.database, store::Store::Mode::read_only);
  auto curve_of_all_days = [&] {
    const auto cs = db.curves(store::Curve::scalar);
    return !cs.empty() && cs.back().window_to == "2023-11-23" && db.ingest_days().size() == 3 &&
           db.ingest_days().back().complete;
  };
  const auto deadline = std::chrono::steady_clock::now() + 300s;
  while (std::chrono::steady_clock::now() < deadline && !(curve_of_all_days() && db.scalar_days().size() == 3)) {
    ingest.step(5ms);
    scalar.step(5ms);
  }
  ASSERT_TRUE(curve_of_all_days()) << "a curve over the three days before the time-out";
  ASSERT_EQ(db.scalar_days().size(), 3u);  // the daily fits stay
  const auto curves = db.curves(store::Curve::scalar, true);
  const auto& last = curves.back();
  EXPECT_TRUE(last.usable) << last.curve.dump();
  EXPECT_EQ(last.window_from, "2023-11-20");  // the window (30 days) from its first day with data
  EXPECT_EQ(last.curve.at("intervals").get<int>(), 3);
  EXPECT_FALSE(last.curve.contains("days"));  // stored once, as the day records
  const auto spline_days = db.scalar_spline_days();
  ASSERT_EQ(spline_days.size(), 3u);
  for (const auto& d : spline_days) {
    EXPECT_EQ(d.revision, last.revision) << d.date;  // the latest curve's record of each day
    const calib::DayRecord r = calib::read_day_record(d.record);
    EXPECT_TRUE(r.usable) << d.date << " " << r.reason;
  }
  // The usable curve of the first window holding a day, and none outside the windows.
  ASSERT_TRUE(db.curve_covering(store::Curve::scalar, "2023-11-21"));
  EXPECT_EQ(db.curve_covering(store::Curve::scalar, "2023-11-21")->window_to, "2023-11-22");
  EXPECT_EQ(db.curve_covering(store::Curve::scalar, "2023-11-22")->revision, last.revision);
  EXPECT_FALSE(db.curve_covering(store::Curve::scalar, "2023-11-23"));
  // Nothing changed: no new fit.
  for (int k = 0; k < 20; ++k) scalar.step(5ms);
  EXPECT_EQ(db.curves(store::Curve::scalar).size(), curves.size());
  // The operators' view of both.
  for (const char* model : {"daily", "spline"}) {
    const auto t = test::run_command(std::string(FGMCAL_BIN_DIR) + "/fgmcal trend --db " + c.paths.database +
                                         " --param S1 --json --model " + model,
                                     false);
    ASSERT_EQ(t.status, 0) << model << t.out;
    const auto j = nlohmann::json::parse(t.out);
    EXPECT_EQ(j["n"].get<int>(), 3) << model;
  }
  fs::remove_all(dir);
}

// The service processes take exactly `--config FILE` (CLI11): anything else is refused with a message.
// A round of work longer than the status interval (a curve refit, a 50 Hz day): the service
// records "busy" with a fresh heartbeat meanwhile, so it does not read as silent, and
// "running" as soon as the round ends.
namespace {
class SlowUnit : public pipeline::Service {
 public:
  SlowUnit(const config::Config& c, zmq::context_t& ctx) : Service(c, "slow", "inproc://slow", {}, {}, &ctx) {}
  std::chrono::milliseconds unit{0};

 protected:
  void work(const bus::Message*) override {
    std::this_thread::sleep_for(unit);
    if (unit > 0ms) unit_done("probe", "one");
    unit = 0ms;
  }
};
}  // namespace

TEST(ServicesInProcess, ALongUnitRecordsBusyWithAFreshHeartbeat) {
  const fs::path work = fs::temp_directory_path() / ("fgmcal-test-busy-" + std::to_string(::getpid()));
  fs::remove_all(work);
  fs::create_directories(work);
  config::Config c = test::local_config(work, work, test::Sockets::inproc);
  c.web.status_interval_s = 0.2;
  c.endpoints.heartbeat_s = 0.1;
  zmq::context_t ctx;
  SlowUnit svc(c, ctx);
  store::Store db(c.paths.database, store::Store::Mode::read_only);
  // What a service downstream hears on the bus: the heartbeats sent during the round.
  bus::Subscriber peer(ctx, {"inproc://slow"}, {bus::topic::heartbeat});
  std::size_t busy_beats = 0;
  auto listen = [&](std::chrono::milliseconds span) {
    const auto until = std::chrono::steady_clock::now() + span;
    while (std::chrono::steady_clock::now() < until) {
      const auto m = peer.receive(10ms);
      if (m && m->as<bus::Heartbeat>().state == "busy") {
        EXPECT_EQ(m->as<bus::Heartbeat>().service, "slow");
        ++busy_beats;
      }
    }
  };
  auto status = [&] {
    for (const auto& s : db.service_status())
      if (s.service == "slow") return s;
    return store::ServiceStatus{};
  };
  svc.step(1ms);  // a short round: nothing but the start's record
  EXPECT_EQ(status().state, "running");
  svc.unit = 3000ms;
  std::thread round([&] { svc.step(1ms); });
  // The keeper records once the round has lasted an interval, then every interval: within
  // 1.5 s of the round's start "busy", and the heartbeat moves on while it lasts.
  listen(1500ms);
  const auto a = status();
  const std::size_t beats_a = busy_beats;
  listen(700ms);
  const auto b = status();
  const std::size_t beats_b = busy_beats;
  round.join();
  // A heartbeat every 0.1 s from 0.1 s into the round (the keeper looks every 25 ms): at least
  // ten by 1.5 s (the subscription may miss the first few) and five more in the next 0.7 s;
  // without the keeper's, none.
  EXPECT_GE(beats_a, 10u);
  EXPECT_GE(beats_b - beats_a, 5u);
  EXPECT_EQ(a.state, "busy");
  EXPECT_EQ(b.state, "busy");
  EXPECT_LT(a.heartbeat_utc, b.heartbeat_utc);  // ISO 8601 UTC: ordered as text
  EXPECT_EQ(a.units_done, 0);
  // The round's end: "running" at once, with the unit.
  const auto c2 = status();
  EXPECT_EQ(c2.state, "running");
  EXPECT_EQ(c2.units_done, 1);
  EXPECT_EQ(c2.last_unit, "one");
  // And it stays so: no late "busy" from the keeper, in the store or on the bus.
  listen(100ms);  // those sent before the round ended (the keeper sends under the lock that ends it)
  const std::size_t beats_end = busy_beats;
  listen(500ms);
  svc.step(1ms);
  EXPECT_EQ(status().state, "running");
  EXPECT_EQ(busy_beats, beats_end);
  fs::remove_all(work);
}

// A peer's silence is counted in the time its listener listened: while a service works, the
// heartbeats of its peers wait in its queue unread, so a long round of its own is no silence
// of theirs. Two peers, a and b, publish heartbeats; the listener works 3 s on a message of
// b, and then reads another message of b before any of a's: a was not heard for 3 s, all of
// it spent working, so nothing is reported. Then a stops while b goes on: a is reported.
namespace {
class Listener : public pipeline::Service {
 public:
  Listener(const config::Config& c, zmq::context_t& ctx)
      : Service(c, "listener", "inproc://listener", {"inproc://a", "inproc://b"}, {bus::topic::day_complete}, &ctx) {}
  std::chrono::milliseconds unit{0};
  int messages = 0;  ///< of b, worked on

 protected:
  void work(const bus::Message* m) override {
    if (!m) return;
    std::this_thread::sleep_for(unit);
    ++messages;
  }
};
}  // namespace

TEST(ServicesInProcess, APeerIsSilentOnlyForTheTimeItsListenerListened) {
  const fs::path work = fs::temp_directory_path() / ("fgmcal-test-silent-" + std::to_string(::getpid()));
  fs::remove_all(work);
  fs::create_directories(work);
  config::Config c = test::local_config(work, work, test::Sockets::inproc);
  c.endpoints.heartbeat_s = 0.2;  // silent after 1 s of listening (the loop below beats every 50 ms)
  zmq::context_t ctx;
  bus::Publisher a(ctx, "inproc://a", "a"), b(ctx, "inproc://b", "b");
  Listener svc(c, ctx);
  // The service's warnings, as the services log them (spdlog's default logger).
  std::ostringstream logged;
  const auto before = spdlog::default_logger();
  spdlog::set_default_logger(
      std::make_shared<spdlog::logger>("capture", std::make_shared<spdlog::sinks::ostream_sink_mt>(logged)));
  auto beat = [&](bool with_a, std::chrono::milliseconds span) {
    const auto until = std::chrono::steady_clock::now() + span;
    while (std::chrono::steady_clock::now() < until) {
      if (with_a) a.publish(bus::Heartbeat{"a", "up"});
      b.publish(bus::Heartbeat{"b", "up"});
      for (int k = 0; k < 5; ++k) svc.step(10ms);
    }
  };
  auto silent = [&](const std::string& peer) { return logged.str().find("peer=" + peer + " ") != std::string::npos; };
  beat(true, 1500ms);
  EXPECT_FALSE(silent("a") || silent("b")) << logged.str();
  auto work_on = [&](const std::string& date) {  // until the message is read (heartbeats may be queued before it)
    b.publish(bus::DayComplete{date});
    const int done = svc.messages;
    for (int k = 0; k < 100 && svc.messages == done; ++k) svc.step(20ms);
    ASSERT_EQ(svc.messages, done + 1);
  };
  svc.unit = 3000ms;
  work_on("2023-11-20");  // the long round
  svc.unit = 0ms;
  work_on("2023-11-21");  // b's message, before a's next heartbeat
  beat(true, 500ms);
  EXPECT_FALSE(silent("a")) << logged.str();
  beat(false, 2000ms);
  EXPECT_TRUE(silent("a")) << logged.str();
  EXPECT_FALSE(silent("b")) << logged.str();
  spdlog::set_default_logger(before);
  fs::remove_all(work);
}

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
