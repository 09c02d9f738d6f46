// Restart test: the four services started by deploy/run-local.sh; during a
// replay each is killed with SIGKILL in turn and started again. The history
// and the products must be those of an uninterrupted run: nothing lost,
// nothing duplicated.
#include <gtest/gtest.h>

#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "../support/jcdf.hpp"
#include "../support/process.hpp"
#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/config/config.hpp"
#include "fgmcal/store/store.hpp"

using nlohmann::json;
using fgmcal::test::fgmcal_bin;
using fgmcal::test::run_command;
namespace fs = std::filesystem;
using namespace std::chrono_literals;

namespace {
// Waits (bounded) until the predicate on a read-only view of the database holds.
template <class P>
bool wait_for(const std::string& db, P pred, std::chrono::seconds limit = 120s) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < limit) {
    if (fs::exists(db)) {
      try {
        fgmcal::store::Store s(db, fgmcal::store::Store::Mode::read_only);
        if (pred(s)) return true;
      } catch (const std::exception&) {
        // the schema may not exist yet
      }
    }
    std::this_thread::sleep_for(100ms);
  }
  return false;
}

// The services' configuration, with local sockets in the work folder.
fgmcal::config::Config local_config(const fs::path& dir, const fs::path& work) {
  fgmcal::config::Config c = fgmcal::test::local_config(dir, work);
  c.ingest.idle_complete_s = 3.0;
  c.ingest.poll_ms = 50;
  return c;
}

void kill9(const fs::path& run, const char* svc) {
  std::ifstream in(run / (std::string(svc) + ".pid"));
  pid_t pid = 0;
  in >> pid;
  ASSERT_GT(pid, 0);
  kill(pid, SIGKILL);
  for (int i = 0; i < 100 && kill(pid, 0) == 0; ++i) std::this_thread::sleep_for(20ms);
}
// A simulated mission and the four services on it, started and stopped by deploy/run-local.sh.
struct LocalPipeline {
  fs::path dir, work;
  fgmcal::config::Config c;
  std::string cfg, script = std::string(FGMCAL_SOURCE_DIR) + "/deploy/run-local.sh";

  LocalPipeline(const char* name, int days, std::uint64_t seed) {
    json sc;
    sc["swarm"] = {{"enabled", false}};
    dir = fgmcal::test::run_sim(name, days, 0.5, seed, sc);
    work = dir / "work";
    fs::create_directories(work / "spool");
    c = local_config(dir, work);
    cfg = (work / "config.json").string();
    std::ofstream(cfg) << c.to_json().dump(2);
  }
  /// Starts the services not running (all of them the first time).
  int start() const { return run_command(script + " start " + cfg + " " + std::string(FGMCAL_BIN_DIR)).status; }
  int stop() const { return run_command(script + " stop " + cfg).status; }
};
}  // namespace

TEST(Restart, KillEveryServiceInTurnNothingLostOrRepeated) {
  const LocalPipeline lp("restart", 3, 17);
  const fs::path& dir = lp.dir;
  const fs::path& work = lp.work;
  const auto& c = lp.c;
  ASSERT_EQ(lp.start(), 0);
  const fs::path run = work / "run";
  std::vector<fs::path> days;
  for (const auto& e : fs::directory_iterator(dir / "telemetry")) days.push_back(e.path());
  std::sort(days.begin(), days.end());
  auto feed = [&](const fs::path& f) {
    std::string hidden = ".";
    hidden += f.filename().string();  // a dot name: the ingest service ignores it until the rename
    const fs::path tmp = work / "spool" / hidden;
    fs::copy_file(f, tmp);
    fs::rename(tmp, work / "spool" / f.filename());
  };
  const std::string db = c.paths.database;
  // Day 1 in; kill the ingest service as soon as it has started on it, restart it.
  feed(days[0]);
  ASSERT_TRUE(wait_for(db, [](auto& s) { return !s.ingest_days().empty(); }));
  kill9(run, "ingest");
  ASSERT_EQ(lp.start(), 0);
  // Day 2 in; once day 1 is calibrated, kill the scalar service (day 2 may be in progress).
  feed(days[1]);
  ASSERT_TRUE(wait_for(db, [](auto& s) { return !s.scalar_days().empty(); }));
  kill9(run, "scalar");
  ASSERT_EQ(lp.start(), 0);
  // Day 3 in; kill the Euler service after its first segment, and the product writer after its first product.
  feed(days[2]);
  ASSERT_TRUE(wait_for(db, [](auto& s) { return !s.euler_segments().empty(); }));
  kill9(run, "euler");
  ASSERT_EQ(lp.start(), 0);
  ASSERT_TRUE(wait_for(db, [](auto& s) { return !s.products().empty(); }));
  kill9(run, "products");
  ASSERT_EQ(lp.start(), 0);
  // Everything done.
  ASSERT_TRUE(wait_for(db, [](auto& s) { return s.products().size() == 3 && s.euler_segments().size() == 3; }, 180s));
  ASSERT_EQ(lp.stop(), 0);

  // The history equals an uninterrupted computation (the batch tools on the same data).
  const std::string tm = (dir / "telemetry").string(), pf = c.paths.preflight;
  const json batch = json::parse(run_command(fgmcal_bin() + " calibrate-scalar --telemetry " + tm + " --preflight " + pf + " --json", false).out);
  const json hist = json::parse(run_command(fgmcal_bin() + " history --db " + db + " scalar --format json", false).out);
  EXPECT_EQ(hist, batch["days"]);
  const json eb = json::parse(run_command(fgmcal_bin() + " estimate-euler --telemetry " + tm + " --preflight " + pf +
                                              " --indices " + c.paths.indices + " --select night --external dst --json", false).out);
  const json eh = json::parse(run_command(fgmcal_bin() + " history --db " + db + " euler --format json", false).out);
  ASSERT_EQ(eh.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(eh[i]["euler_deg"][k].get<double>(), eb["segments"][i]["euler_deg"][k].get<double>(), 1e-10);
  // Products: one per day, every sample once — time tags strictly increasing (an archive
  // batch repeated after a crash is de-duplicated by the reader), one row per FGM sample.
  fgmcal::store::Store s(db, fgmcal::store::Store::Mode::read_only);
  const auto products = s.products();
  ASSERT_EQ(products.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto l = fgmcal::test::jcdf_list(products[i].path);
    const auto& ts = l.var("Timestamp").records;
    for (std::size_t k = 1; k < ts.size(); ++k) ASSERT_LT(ts[k - 1], ts[k]) << products[i].date;
    EXPECT_EQ(static_cast<long>(ts.size()), products[i].rows);
    EXPECT_EQ(products[i].rows, hist[i]["n_fgm"].get<long>());
  }
  fs::remove_all(dir);
}

TEST(LiveInput, ReplayToTheSocketEqualsTheBatchTools) {
  const LocalPipeline lp("live", 2, 29);
  const fs::path& dir = lp.dir;
  const auto& c = lp.c;
  ASSERT_EQ(lp.start(), 0);
  const std::string tm = (dir / "telemetry").string();
  const auto r = run_command(fgmcal_bin() + " replay --input " + tm + " --to " + c.endpoints.input + " --max");
  EXPECT_EQ(r.status, 0) << r.out;
  const bool done = wait_for(c.paths.database, [](auto& s) { return s.products().size() == 2; }, 180s);
  ASSERT_EQ(lp.stop(), 0);
  ASSERT_TRUE(done);
  const json batch = json::parse(run_command(fgmcal_bin() + " calibrate-scalar --telemetry " + tm + " --preflight " +
                                                 c.paths.preflight + " --json", false).out);
  const json hist = json::parse(run_command(fgmcal_bin() + " history --db " + c.paths.database + " scalar --format json", false).out);
  EXPECT_EQ(hist, batch["days"]);  // the socket path loses nothing and changes nothing
  fs::remove_all(dir);
}
