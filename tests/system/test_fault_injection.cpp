// Fault injection: ten simulated days replayed through the four services while,
// at moments drawn from a seeded generator, services are SIGKILLed (and
// restarted, as systemd would), the database is write-locked for longer than
// the services' busy timeout, and the work folder's file system (a small tmpfs)
// is filled to ENOSPC and freed again; and services are made to die at the
// fault-injection points inside their commit windows (ingest between the archive
// append and the store commit, the store with its write lock held, the products
// service between writing a product and recording it). At the end the history
// with its counts, the archive and the products equal those of an undisturbed
// run. Needs root (mount).
#include <gtest/gtest.h>

#include <SQLiteCpp/Database.h>
#include <signal.h>
#include <sys/mount.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <random>
#include <thread>

#include "../support/jcdf.hpp"
#include "../support/process.hpp"
#include "fgmcal/core/sha256.hpp"
#include "fgmcal/products/writer.hpp"
#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/store/store.hpp"

using nlohmann::json;
using fgmcal::test::fgmcal_bin;
using fgmcal::test::run_command;
namespace fs = std::filesystem;
using namespace std::chrono_literals;

namespace {

// The tmpfs of the work folder, unmounted whatever happens.
struct Mount {
  fs::path at;
  bool ok = false;
  Mount(const fs::path& p, const char* size) : at(p) {
    fs::create_directories(at);
    ok = ::mount("tmpfs", at.c_str(), "tmpfs", 0, (std::string("size=") + size).c_str()) == 0;
  }
  ~Mount() {
    if (ok) ::umount2(at.c_str(), MNT_DETACH);
  }
};

// Fills the file system of `dir` until a write fails with ENOSPC; returns the filler's path.
fs::path fill(const fs::path& dir) {
  const fs::path f = dir / ".filler";
  FILE* out = std::fopen(f.c_str(), "wb");
  if (!out) return f;
  std::vector<char> block(1 << 16, 0);
  while (std::fwrite(block.data(), 1, block.size(), out) == block.size() && std::fflush(out) == 0) {
  }
  std::fclose(out);
  return f;
}

bool copy_retrying(const fs::path& from, const fs::path& to) {
  for (int i = 0; i < 600; ++i) {
    std::error_code ec;
    fs::copy_file(from, to, fs::copy_options::overwrite_existing, ec);
    if (!ec) return true;
    std::this_thread::sleep_for(100ms);
  }
  return false;
}

json cli_json(const std::string& args) { return json::parse(run_command(fgmcal_bin() + " " + args, false).out); }

// A product as its users' reader lists it, without what names when and in which
// sequence it was made (the generation date, and the calibration version, which counts
// the input sets a day went through: more when a killed service redid a unit).
std::string product_listing(const std::string& path) {
  auto l = fgmcal::test::jcdf_list(path);
  for (const char* g : {"Generation_date", "Data_version", "File_version", "Logical_file_id"}) l.globals.erase(g);
  std::string out;
  for (const auto& [k, v] : l.globals)
    for (const auto& e : v) out += k + ": " + e + "\n";
  for (const auto& v : l.variables) {
    out += v.name + " " + v.type + " " + v.dims + "\n";
    for (const auto& [k, a] : v.attrs) out += k + "=" + a + "\n";
    for (const auto& r : v.records) out += r + "\n";
  }
  return out;
}

}  // namespace

TEST(FaultInjection, KillsLocksAndAFullDiskChangeNothing) {
  ASSERT_EQ(::geteuid(), 0u) << "the fault-injection test mounts a tmpfs: it runs as root (as CI does)";
  json sc;
  sc["swarm"] = {{"enabled", false}};
  const fs::path dir = fgmcal::test::run_sim("fault-injection", 10, 0.2, 41, sc);
  const std::string tm = (dir / "telemetry").string();

  // The undisturbed run.
  const fs::path ref = dir / "reference";
  const auto r = run_command(fgmcal_bin() + " pipeline --telemetry " + tm + " --indices " + (dir / "indices").string() +
                             " --preflight " + (dir / "preflight.json").string() + " --workdir " + ref.string() +
                             " --timeout 600");
  ASSERT_EQ(r.status, 0) << r.out;

  // The disturbed run: its work folder on a small file system; configuration and logs outside it.
  Mount m(dir / "work", "300m");
  ASSERT_TRUE(m.ok) << "cannot mount a tmpfs at " << m.at;
  const fs::path work = m.at, run_dir = dir / "control";
  fs::create_directories(run_dir);
  auto c = fgmcal::test::local_config(dir, work);
  c.ingest.idle_complete_s = 3.0;
  c.ingest.poll_ms = 50;
  const std::string cfg = (run_dir / "config.json").string();
  std::ofstream(cfg) << c.to_json().dump(2);
  // The fault-injection points: a file named after a point, put in this folder, makes the next
  // process to pass that point die there (see fgmcal/core/fault.hpp).
  const fs::path faults = run_dir / "faults";
  fs::create_directories(faults);
  ::setenv("FGMCAL_FAULT_DIR", faults.c_str(), 1);
  const char* points[] = {"ingest.appended", "store.commit_ingest", "store.put_scalar", "store.put_euler", "products.written"};
  std::map<std::string, int> fired;
  auto take_fired = [&] {  // a trigger gone is a process that died at its point
    for (const char* p : points)
      if (fs::exists(faults / (std::string(p) + ".armed")) && !fs::exists(faults / p)) {
        fs::remove(faults / (std::string(p) + ".armed"));
        ++fired[p];
      }
  };
  const std::string script = std::string(FGMCAL_SOURCE_DIR) + "/deploy/run-local.sh";
  auto start = [&] { return run_command(script + " start " + cfg + " " + std::string(FGMCAL_BIN_DIR)).status; };
  fs::create_directories(work / "spool");
  ASSERT_EQ(start(), 0);

  std::vector<fs::path> days;
  for (const auto& e : fs::directory_iterator(dir / "telemetry")) days.push_back(e.path());
  std::sort(days.begin(), days.end());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const char* services[] = {"ingest", "scalar", "euler", "products"};
  int kills = 0, locks = 0, full = 0;
  std::size_t fed = 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto last_feed = t0 - 10s, last_full = t0;
  std::optional<fgmcal::products::Writer> watcher;  // whether every product is up to date with its inputs
  auto done = [&] {
    try {
      fgmcal::store::Store s(c.paths.database, fgmcal::store::Store::Mode::read_only);
      if (!watcher) watcher.emplace(c);
      const auto in = s.ingest_days();
      return fed == days.size() && in.size() == days.size() &&
             std::all_of(in.begin(), in.end(), [](const auto& d) { return d.complete; }) &&
             s.products().size() == fgmcal::store::Store((ref / "fgmcal.db").string(), fgmcal::store::Store::Mode::read_only).products().size() &&
             s.failures().empty() && watcher->plan(s, "", "", true).empty();
    } catch (const std::exception&) {
      return false;
    }
  };
  while (std::chrono::steady_clock::now() - t0 < 900s) {
    // Feed a day every ~1.5 s (as a whole file: a dot name, then the rename).
    if (fed < days.size() && std::chrono::steady_clock::now() - last_feed > 1500ms) {
      // Two of the days are met by a death in ingest's commit window, whatever the draws.
      for (const auto& [at, p] : {std::pair<std::size_t, const char*>{3, "ingest.appended"}, {6, "store.commit_ingest"}})
        if (fed == at && !fs::exists(faults / p)) {
          std::ofstream(faults / (std::string(p) + ".armed")).flush();
          std::ofstream(faults / p).flush();
        }
      std::string hidden = ".";  // (appended, not "." + name: GCC 12 warns falsely on that form)
      hidden += days[fed].filename().string();
      const fs::path tmp = work / "spool" / hidden;
      ASSERT_TRUE(copy_retrying(days[fed], tmp));
      fs::rename(tmp, work / "spool" / days[fed].filename());
      ++fed;
      last_feed = std::chrono::steady_clock::now();
    }
    const bool chaos = kills < 24 || fed < days.size();
    if (!chaos && done()) break;
    if (chaos) {
      const double x = u(rng);
      take_fired();
      if (x < 0.2) {  // a death inside a commit window: a point armed (an ingest point while days are fed)
        const char* p = points[fed < days.size() && u(rng) < 0.6 ? static_cast<int>(u(rng) * 2) % 2
                                                                 : static_cast<int>(u(rng) * 5) % 5];
        if (!fs::exists(faults / p)) {
          std::ofstream(faults / (std::string(p) + ".armed")).flush();
          std::ofstream(faults / p).flush();
        }
      } else if (x < 0.55) {  // a crash: SIGKILL, then a restart after a pause
        const char* svc = services[static_cast<int>(u(rng) * 4) % 4];
        std::ifstream in(run_dir / "run" / (std::string(svc) + ".pid"));
        pid_t pid = 0;
        if (in >> pid && pid > 0 && ::kill(pid, SIGKILL) == 0) {
          ++kills;
          for (int i = 0; i < 100 && ::kill(pid, 0) == 0; ++i) std::this_thread::sleep_for(10ms);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100 + static_cast<int>(u(rng) * 300)));
        ASSERT_EQ(start(), 0);
      } else if (x < 0.8) {  // another process holds the write lock longer than the busy timeout
        try {
          SQLite::Database db(c.paths.database, SQLite::OPEN_READWRITE, 2000);
          db.exec("BEGIN EXCLUSIVE");
          ++locks;
          std::this_thread::sleep_for(std::chrono::milliseconds(800 + static_cast<int>(u(rng) * 1200)));
          db.exec("COMMIT");
        } catch (const std::exception&) {  // the database may be busy or not there yet
        }
      } else if (std::chrono::steady_clock::now() - last_full > 4s) {  // the disk fills up, then is freed
        const fs::path f = fill(work);
        ++full;
        std::this_thread::sleep_for(std::chrono::milliseconds(1000 + static_cast<int>(u(rng) * 1500)));
        fs::remove(f);
        last_full = std::chrono::steady_clock::now();
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(150 + static_cast<int>(u(rng) * 350)));
    // Restart whatever a kill left down (as systemd's Restart=on-failure does).
    ASSERT_EQ(start(), 0);
  }
  const bool finished = done();
  run_command(script + " stop " + cfg);
  take_fired();
  int window_deaths = 0;
  for (const auto& [p, n] : fired) window_deaths += n;
  std::printf("survived %d SIGKILLs, %d deaths at commit-window points (ingest.appended %d, store.commit_ingest %d), "
              "%d write-lock holds, %d ENOSPC episodes\n",
              kills, window_deaths, fired["ingest.appended"], fired["store.commit_ingest"], locks, full);
  ASSERT_TRUE(finished) << "not finished within the time-out";
  EXPECT_GE(kills, 20);
  EXPECT_GE(locks, 1);
  EXPECT_GE(full, 1);
  EXPECT_GE(fired["ingest.appended"], 1) << "no death between an archive append and its commit";
  EXPECT_GE(fired["store.commit_ingest"], 1) << "no death with the write lock held";

  // The same history as the undisturbed run.
  const std::string a = (ref / "fgmcal.db").string(), b = c.paths.database;
  for (const char* what : {"scalar", "euler", "ingest"}) {
    EXPECT_EQ(cli_json("history --db " + b + " " + what + " --format json"), cli_json("history --db " + a + " " + what + " --format json"))
        << what;
  }
  // The same archive: every packet once, the same counts.
  const json ia = cli_json("inspect --json " + (ref / "archive").string());
  const json ib = cli_json("inspect --json " + (work / "archive").string());
  EXPECT_EQ(ib, ia);
  for (const auto& [apid, s] : ib["apids"].items()) EXPECT_EQ(s["duplicates"].get<int>(), 0) << apid;
  // The same products, value for value as the users' reader lists them.
  fgmcal::store::Store sa(a, fgmcal::store::Store::Mode::read_only), sb(b, fgmcal::store::Store::Mode::read_only);
  const auto pa = sa.products(), pb = sb.products();
  ASSERT_EQ(pa.size(), pb.size());
  for (std::size_t i = 0; i < pa.size(); ++i) {
    EXPECT_EQ(pb[i].date, pa[i].date);
    // Compared by digest: a difference is reported by day, not dumped.
    EXPECT_EQ(fgmcal::sha256::of(product_listing(pb[i].path)), fgmcal::sha256::of(product_listing(pa[i].path))) << pa[i].date;
  }
}
