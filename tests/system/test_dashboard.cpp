// The dashboard (fgmcal-web) beside a running pipeline: the four services and
// the dashboard started by deploy/run-local.sh on a simulated three days. The
// API gives the numbers of `fgmcal history --format json`, /metrics is valid
// Prometheus text with the ingest totals, and the page, loaded in headless
// Chromium (Debian's chromium), draws charts with as many rows as there are
// stored days and segments and names every service; its screenshot is kept in
// <build>/test-artifacts/dashboard.png. Without a database, or with one of an
// older schema, the page and the API say so instead of failing.
#include <gtest/gtest.h>

#include <set>

// Before httplib.h: it brings <resolv.h>, whose macro _res renames a parameter of Eigen's.
#include "fgmcal/core/sha256.hpp"
#include "fgmcal/products/writer.hpp"

#include <algorithm>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <httplib.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <sstream>
#include <thread>

#include <SQLiteCpp/Database.h>

#include "../support/files.hpp"
#include "../support/process.hpp"
#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/store/store.hpp"

using nlohmann::json;
using fgmcal::test::fgmcal_bin;
using fgmcal::test::read_file;
using fgmcal::test::run_command;
namespace fs = std::filesystem;
using namespace std::chrono_literals;

namespace {

// host and port from the dashboard's log line "fgmcal-web: serving http://HOST:PORT/ …".
std::pair<std::string, int> address_in(const fs::path& log, std::chrono::seconds limit = 20s) {
  static const std::regex re(R"(serving http://([0-9.]+):([0-9]+)/)");
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < limit) {
    std::smatch m;
    const std::string text = read_file(log);
    if (std::regex_search(text, m, re)) return {m[1], std::stoi(m[2])};
    std::this_thread::sleep_for(100ms);
  }
  return {"", 0};
}

// A headless Chromium run on a page: the DOM after the page's scripts ran, or a screenshot.
// Its profile folder is this process's own: Chromium refuses a second instance on a profile
// in use, and ctest runs the two tests of this file side by side.
std::string chromium(const std::string& args, const std::string& url) {
  const std::string profile = (fs::temp_directory_path() / ("fgmcal-test-chromium-" + std::to_string(::getpid()))).string();
  fgmcal::test::made_folders().paths.insert(profile);  // removed when the test exits
  return run_command("chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --no-first-run "
                     "--user-data-dir=" + profile +
                         " --virtual-time-budget=20000 " + args + " " + url + " 2>/dev/null",
                     false)
      .out;
}

std::string attribute_of(const std::string& dom, const std::string& id, const std::string& attr) {
  const std::regex re("id=\"" + id + "\"[^>]*" + attr + "=\"([^\"]*)\"");
  std::smatch m;
  return std::regex_search(dom, m, re) ? std::string(m[1]) : std::string();
}

}  // namespace

TEST(Dashboard, BesideARunningPipelineShowsWhatTheHistoryHolds) {
  json sc;
  sc["swarm"] = {{"enabled", false}};
  const fs::path dir = fgmcal::test::run_sim("dashboard", 3, 0.5, 29, sc);
  const fs::path work = dir / "work";
  fs::create_directories(work / "spool");
  auto c = fgmcal::test::local_config(dir, work);
  c.ingest.idle_complete_s = 3.0;
  c.ingest.poll_ms = 50;
  c.web.status_interval_s = 1.0;
  const std::string cfg = (work / "config.json").string();
  std::ofstream(cfg) << c.to_json().dump(2);
  const std::string script = std::string(FGMCAL_SOURCE_DIR) + "/deploy/run-local.sh";
  ASSERT_EQ(run_command(script + " start " + cfg + " " + std::string(FGMCAL_BIN_DIR)).status, 0);
  for (const auto& e : fs::directory_iterator(dir / "telemetry")) {
    const fs::path tmp = work / "spool" / ("." + e.path().filename().string());
    fs::copy_file(e.path(), tmp);
    fs::rename(tmp, work / "spool" / e.path().filename());
  }
  const std::string db = c.paths.database;
  bool done = false;
  std::optional<fgmcal::products::Writer> watcher;  // whether every product is up to date with its inputs
  for (auto t0 = std::chrono::steady_clock::now(); !done && std::chrono::steady_clock::now() - t0 < 180s;) {
    std::this_thread::sleep_for(200ms);
    if (!fs::exists(db)) continue;
    try {
      fgmcal::store::Store s(db, fgmcal::store::Store::Mode::read_only);
      // Done as `fgmcal pipeline` sees it: with calibration.model = spline, also the curves of
      // the last window (scalar: ending the day after the last; Euler: ending with the newest
      // usable segment). A curve refit is a unit of many seconds under ASan, and a service inside
      // one records no status meanwhile (it would read as silent). And every product written from
      // the newest calibration: a refit after the last day gives a day a new calibration version,
      // whose product comes seconds later (the API and the CLI read apart would then differ).
      const auto segs = s.euler_segments();
      const auto ends = [](const std::vector<fgmcal::store::CurveRecord>& cs, const std::string& to) {
        return std::any_of(cs.begin(), cs.end(), [&](const auto& k) { return k.window_to == to; });
      };
      const std::string euler_end = fgmcal::store::euler_curve_window_end(segs);
      done = s.products().size() == 3 && segs.size() == 3 && s.scalar_days().size() == 3 &&
             (c.calibration.model != "spline" ||
              (ends(s.curves(fgmcal::store::Curve::scalar), "2023-11-23") &&
               (euler_end.empty() || ends(s.curves(fgmcal::store::Curve::euler), euler_end))));
      if (done) {
        if (!watcher) watcher.emplace(c);
        done = watcher->plan(s, "", "", true).empty();
      }
    } catch (const std::exception&) {
    }
  }
  ASSERT_TRUE(done) << "the pipeline did not finish the three days";
  const auto [host, port] = address_in(work / "run" / "web.log");
  ASSERT_GT(port, 0) << read_file(work / "run" / "web.log");
  EXPECT_EQ(host, "127.0.0.1");  // loopback unless configured otherwise
  httplib::Client http(host, port);
  http.set_read_timeout(30, 0);

  // The API: the records of fgmcal history --format json.
  for (const char* kind : {"scalar", "scalar_curve", "euler", "euler_curve", "ingest", "products", "applied", "failures"}) {
    const auto r = http.Get((std::string("/api/") + kind).c_str());
    ASSERT_TRUE(r) << kind;
    ASSERT_EQ(r->status, 200) << kind << ": " << r->body;
    const json api = json::parse(r->body);
    const json cli = json::parse(run_command(fgmcal_bin() + " history --format json --db " + db + " " + kind, false).out);
    if (std::string(kind) == "products") {
      EXPECT_EQ(api.size(), 3u);
      EXPECT_EQ(api, cli);
    } else if (std::string(kind) == "applied") {
      // What each product applies, read from its calibration product: a source and a reason for
      // the scalar calibration and each part of the day.
      EXPECT_EQ(api, cli);
      ASSERT_EQ(api.size(), 3u) << api;
      for (const auto& d : api) {
        EXPECT_FALSE(d.contains("unreadable")) << d;
        EXPECT_FALSE(d["scalar"]["source"].get<std::string>().empty()) << d;
        EXPECT_FALSE(d["scalar"]["why"].get<std::string>().empty()) << d;
        ASSERT_GE(d["euler"]["spans"].size(), 1u) << d;
        EXPECT_EQ(d["euler"]["spans"].back()["to_s"], 86400.0) << d;
      }
    } else {
      EXPECT_EQ(api, cli) << kind;
    }
  }
  // Each day's gaps (the dashboard's column) are those `fgmcal inspect` counts in its archive file.
  {
    std::uint64_t total = 0;
    const json ingest = json::parse(http.Get("/api/ingest")->body);
    ASSERT_EQ(ingest.size(), 3u);
    for (const auto& d : ingest) {
      const json in = json::parse(run_command(fgmcal_bin() + " inspect --json " + c.archive_file(d["date"]), false).out);
      for (const auto& [apid, v] : in["apids"].items()) {
        EXPECT_EQ(d["apids"][apid]["gaps"], v["gaps"]) << d["date"] << " " << apid;
        EXPECT_EQ(d["apids"][apid]["missing_packets"], v["missing_packets"]) << d["date"] << " " << apid;
        total += v["gaps"].get<std::uint64_t>();
      }
    }
    EXPECT_GT(total, 0u);  // the simulated link loses packets: the column is not trivially 0
  }
  const auto ranged = http.Get("/api/scalar?from=2023-11-21&to=2023-11-22");
  ASSERT_TRUE(ranged);
  EXPECT_EQ(json::parse(ranged->body).size(), 1u);
  const auto bad = http.Get("/api/scalar?from=yesterday");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);

  // Status: every service running, none behind.
  const auto st = http.Get("/api/status");
  ASSERT_TRUE(st);
  const json status = json::parse(st->body);
  std::set<std::string> running;
  for (const auto& s : status["services"])
    if (s["state"] == "running") running.insert(s["service"].get<std::string>());
  EXPECT_EQ(running, (std::set<std::string>{"euler", "ingest", "products", "scalar"})) << st->body;
  EXPECT_EQ(status["lag_days"]["products"], 0);
  EXPECT_EQ(status["ingest"]["days_complete"], 3);

  // /metrics: Prometheus text, with the ingest totals of the database.
  const auto m = http.Get("/metrics");
  ASSERT_TRUE(m);
  EXPECT_EQ(m->status, 200);
  EXPECT_NE(m->get_header_value("Content-Type").find("text/plain; version=0.0.4"), std::string::npos);
  std::istringstream lines(m->body);
  std::uint64_t fgm = 0, rejected = 0;
  const std::regex sample(R"(^([a-z_]+)(\{[a-z_]+="[^"]*"\})? (-?[0-9.e+-]+)$)");
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("# HELP ", 0) == 0 || line.rfind("# TYPE ", 0) == 0) continue;
    std::smatch mm;
    ASSERT_TRUE(std::regex_match(line, mm, sample)) << "not a sample line: " << line;
    if (line.rfind("fgmcal_packets_accepted_total{apid=\"FGM\"}", 0) == 0) fgm = std::stoull(mm[3]);
    if (line.rfind("fgmcal_packets_rejected_total{", 0) == 0) rejected += std::stoull(mm[3]);
  }
  std::uint64_t fgm_db = 0, rejected_db = 0;
  for (const auto& d : json::parse(run_command(fgmcal_bin() + " history --format json --db " + db + " ingest", false).out)) {
    fgm_db += d["apids"]["FGM"]["valid"].get<std::uint64_t>();
    for (const auto& [why, n] : d["rejected"].items()) rejected_db += n.get<std::uint64_t>();
  }
  EXPECT_EQ(fgm, fgm_db);
  EXPECT_GT(fgm, 3u * 40000u);  // three days at 0.5 Hz
  EXPECT_EQ(rejected, rejected_db);
  EXPECT_NE(m->body.find("fgmcal_ingest_dates_complete 3\n"), std::string::npos);
  EXPECT_NE(m->body.find("fgmcal_service_up{service=\"euler\"} 1\n"), std::string::npos);
  // Prometheus's own linter accepts the exposition (names, units, counters' _total, HELP/TYPE).
  {
    const fs::path mf = fs::temp_directory_path() / "fgmcal-test-dashboard-metrics.txt";
    std::ofstream(mf) << m->body;
    const auto lint = run_command("promtool check metrics < " + mf.string());
    EXPECT_EQ(lint.status, 0) << lint.out;
    fs::remove(mf);
  }

  // A product link serves the file itself.
  const json products = json::parse(http.Get("/api/products")->body);
  const auto f = http.Get(("/products/" + products[0]["date"].get<std::string>()).c_str());
  ASSERT_TRUE(f);
  EXPECT_EQ(f->status, 200);
  EXPECT_EQ(f->body, read_file(products[0]["path"].get<std::string>()));
  EXPECT_EQ(http.Get("/products/1999-01-01")->status, 404);
  // Every file of a product (the calibration CDF and JSON, the sidecars) with its baseline and
  // file version (ICD §7.3) and SHA-256; each served by name, and only the files listed.
  for (const auto& p : products) {
    EXPECT_EQ(p["baseline"], "02");
    EXPECT_EQ(p["file_version"].get<std::string>().size(), 2u);
    std::set<std::string> kinds;
    for (const auto& file : p["files"]) {
      const std::string kind = file["kind"], name = file["name"], path = file["path"];
      kinds.insert(kind);
      EXPECT_NE(name.find("_" + p["baseline"].get<std::string>() + p["file_version"].get<std::string>() + "."), std::string::npos)
          << name;
      const auto got = http.Get(("/products/" + p["date"].get<std::string>() + "/" + name).c_str());
      ASSERT_TRUE(got) << name;
      EXPECT_EQ(got->status, 200) << name;
      EXPECT_EQ(got->body, read_file(path)) << name;
      if (kind != "sha256") {
        EXPECT_EQ(file["sha256"], fgmcal::sha256::of_file(path)) << name;
      }
    }
    EXPECT_EQ(kinds, (std::set<std::string>{"cdf", "calibration_cdf", "calibration_json", "sha256"}));
  }
  const auto other = http.Get(("/products/" + products[0]["date"].get<std::string>() + "/MSS1A_not_a_file.cdf").c_str());
  ASSERT_TRUE(other);
  EXPECT_EQ(other->status, 404);
  EXPECT_EQ(json::parse(other->body).count("error"), 1u);

  // The page in a browser: charts with a row per stored day and segment, every service named.
  const std::string url = "http://" + host + ":" + std::to_string(port) + "/";
  // On a loaded machine headless Chromium may dump the page before its scripts ran (the
  // virtual-time budget is not wall time): up to three loads until the page says it is ready.
  std::string dom;
  for (int load = 0; load < 3 && dom.find("data-ready=\"true\"") == std::string::npos; ++load) dom = chromium("--dump-dom", url);
  EXPECT_NE(dom.find("data-ready=\"true\""), std::string::npos) << dom.substr(0, 2000);
  for (const char* chart : {"chart-b", "chart-S", "chart-u", "chart-T"})
    EXPECT_EQ(attribute_of(dom, chart, "data-rows"), "3") << chart;
  for (const char* chart : {"chart-euler", "chart-mlt"}) EXPECT_EQ(attribute_of(dom, chart, "data-rows"), "3") << chart;
  const auto table = dom.find("id=\"status-table\""), end = dom.find("</table>", table);
  ASSERT_NE(table, std::string::npos);
  const std::string status_table = dom.substr(table, end - table);
  for (const char* svc : {"ingest", "scalar", "euler", "products"})
    EXPECT_NE(status_table.find(std::string("<td class=\"text\">") + svc + "</td>"), std::string::npos) << svc;
  EXPECT_NE(dom.find("dygraph-legend"), std::string::npos) << "no dygraphs chart drawn";

  // The screenshot, kept as an artefact of the test run.
  const fs::path artefacts = fs::path(FGMCAL_BIN_DIR).parent_path() / "test-artifacts";
  fs::create_directories(artefacts);
  fs::remove(artefacts / "dashboard.png");
  chromium("--window-size=1400,2400 --screenshot=" + (artefacts / "dashboard.png").string(), url);
  const std::string png = read_file(artefacts / "dashboard.png");
  EXPECT_GT(png.size(), 100000u);
  EXPECT_EQ(png.substr(1, 3), "PNG");

  ASSERT_EQ(run_command(script + " stop " + cfg).status, 0);
  fs::remove_all(dir);
}

TEST(Dashboard, AMissingOrOlderDatabaseIsAClearPageNotACrash) {
  const fs::path dir = fs::temp_directory_path() / "fgmcal-test-dashboard-missing";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path db = dir / "fgmcal.db", log = dir / "web.log";
  const std::string cmd = std::string(FGMCAL_BIN_DIR) + "/fgmcal-web --db " + db.string() + " --listen 127.0.0.1:0 > " +
                          log.string() + " 2>&1 & echo $!";
  const int pid = std::stoi(run_command(cmd, false).out);
  const auto [host, port] = address_in(log);
  ASSERT_GT(port, 0) << read_file(log);
  httplib::Client http(host, port);
  // Missing: the page loads and tells why; the API is 503 with the reason; /metrics still scrapes.
  const auto page = http.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  const auto st = http.Get("/api/status");
  ASSERT_TRUE(st);
  EXPECT_EQ(st->status, 503);
  EXPECT_NE(json::parse(st->body)["error"].get<std::string>().find("does not exist yet"), std::string::npos);
  EXPECT_NE(http.Get("/metrics")->body.find("fgmcal_database_readable 0"), std::string::npos);
  const std::string dom = chromium("--dump-dom", "http://" + host + ":" + std::to_string(port) + "/");
  EXPECT_NE(dom.find("data-ready=\"error\""), std::string::npos);
  EXPECT_NE(dom.find("does not exist yet"), std::string::npos) << "the page names the problem";
  // An older schema (a database the services have not migrated yet): said so, and no crash.
  {
    SQLite::Database raw(db.string(), SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
    raw.exec("PRAGMA user_version = 5");
  }
  const auto old = http.Get("/api/scalar");
  ASSERT_TRUE(old);
  EXPECT_EQ(old->status, 503);
  EXPECT_NE(old->body.find("schema version 5"), std::string::npos) << old->body;
  // A current database appears (as the services create it): the next request reads it.
  fs::remove(db);
  { fgmcal::store::Store s(db.string()); }
  const auto now = http.Get("/api/status");
  ASSERT_TRUE(now);
  EXPECT_EQ(now->status, 200) << now->body;
  // SIGTERM: stopped within the keep-alive timeout (2 s) of the last connection.
  const std::string p = std::to_string(pid);
  EXPECT_EQ(run_command("kill " + p + "; for i in $(seq 50); do kill -0 " + p + " 2>/dev/null || exit 0; sleep 0.1; done; exit 1").status, 0)
      << "fgmcal-web did not stop within 5 s of SIGTERM";
  fs::remove_all(dir);
}

namespace {

// A raw TCP connection to the dashboard (what a hostile client does with it).
int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// All a connection answers until it is closed (or `limit` passes).
std::string answer_of(int fd, std::chrono::seconds limit = 10s) {
  timeval tv{static_cast<time_t>(limit.count()), 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) out.append(buf, static_cast<std::size_t>(n));
  return out;
}

long peak_rss_kb(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

}  // namespace

// The attack: 4 clients trickling a byte every 1.5 s blocked every request while they lasted;
// 200 idle sockets delayed a request 57.6 s; 4 requests of 2 M headers took 889 MB; from=%ff
// answered 500 with the exception text in a header; one bad record made /api/status, /api/scalar
// and /metrics 503. Here, beside 50 trickling and 50 idle connections, /metrics answers within
// 1 s (a bound with a wide margin: it answers in milliseconds on an idle machine); the slow ones
// are cut with 408 after the 2 s head deadline; a head of 2 M headers is refused with 431
// without the process growing past 100 MB; %ff is a 400 with a JSON body; an unknown path is a
// JSON 404; and one unreadable record is named while the others are served.
TEST(Dashboard, SlowIdleAndHugeRequestsAndABadRecordLeaveItAnswering) {
  const fs::path dir = fs::temp_directory_path() / "fgmcal-test-dashboard-attack";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path db = dir / "fgmcal.db", log = dir / "web.log";
  { fgmcal::store::Store s(db.string()); }
  {
    SQLite::Database raw(db.string(), SQLite::OPEN_READWRITE);
    raw.exec("INSERT INTO scalar_day (date, usable, rms_nT, record_json, software_version, config_hash, computed_utc) VALUES "
             "('2024-01-01', 1, 0.1, '{\"date\": \"2024-01-01\", \"usable\": tru', 'v', 'h', '2024-01-02T00:00:00Z'), "
             "('2024-01-02', 1, 0.1, '{\"date\": \"2024-01-02\", \"usable\": true}', 'v', 'h', '2024-01-03T00:00:00Z')");
  }
  const std::string cmd = std::string(FGMCAL_BIN_DIR) + "/fgmcal-web --db " + db.string() + " --listen 127.0.0.1:0 > " +
                          log.string() + " 2>&1 & echo $!";
  const int pid = std::stoi(run_command(cmd, false).out);
  const auto [host, port] = address_in(log);
  ASSERT_GT(port, 0) << read_file(log);

  std::vector<int> idle, slow;
  for (int i = 0; i < 50; ++i) idle.push_back(connect_to(port));
  for (int i = 0; i < 50; ++i) {
    slow.push_back(connect_to(port));
    ::send(slow.back(), "GET /metrics HTTP/1.1\r\n", 23, MSG_NOSIGNAL);
  }
  std::atomic<bool> trickling{true};
  std::thread trickler([&] {
    while (trickling)
      for (int fd : slow) {
        ::send(fd, "X", 1, MSG_NOSIGNAL | MSG_DONTWAIT);
        std::this_thread::sleep_for(10ms);  // each connection a byte every 0.5 s
      }
  });
  httplib::Client http(host, port);
  for (int k = 0; k < 3; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto m = http.Get("/metrics");
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(m) << "no answer beside 50 slow and 50 idle connections";
    EXPECT_EQ(m->status, 200);
    EXPECT_LT(s, 1.0) << "/metrics took " << s << " s beside 50 slow and 50 idle connections";
  }
  const std::string cut = answer_of(slow.front(), 5s);
  EXPECT_NE(cut.find(" 408 "), std::string::npos) << "a trickled head is cut at its deadline: " << cut;
  trickling = false;
  trickler.join();
  for (int fd : idle) ::close(fd);
  for (int fd : slow) ::close(fd);

  // Two million headers in one request: refused once the head passes its bound.
  const long rss_before = peak_rss_kb(pid);
  for (int k = 0; k < 4; ++k) {
    const int fd = connect_to(port);
    std::string head = "GET /api/status HTTP/1.1\r\n";
    std::string many;
    for (int i = 0; i < 100000; ++i) many += "a:b\r\n";
    ::send(fd, head.data(), head.size(), MSG_NOSIGNAL);
    for (int i = 0; i < 20 && ::send(fd, many.data(), many.size(), MSG_NOSIGNAL) > 0; ++i) {
    }
    EXPECT_NE(answer_of(fd, 5s).find(" 431 "), std::string::npos);
    ::close(fd);
  }
  const long rss_after = peak_rss_kb(pid);
  EXPECT_LT(rss_after, 100 * 1024) << "peak " << rss_after << " kB (before the large heads " << rss_before << " kB)";

  // Undecodable input: 400 with a JSON body; an unknown path: a JSON 404.
  const auto bad = http.Get("/api/scalar?from=%ff");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  EXPECT_TRUE(json::accept(bad->body)) << bad->body;
  EXPECT_FALSE(bad->has_header("EXCEPTION_WHAT"));
  const auto missing = http.Get("/no/such/thing");
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
  EXPECT_EQ(json::parse(missing->body)["path"], "/no/such/thing");

  // One bad record: named, the others served, and /metrics scrapes.
  const auto scalar = http.Get("/api/scalar");
  ASSERT_TRUE(scalar);
  ASSERT_EQ(scalar->status, 200) << scalar->body;
  const json rows = json::parse(scalar->body);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_TRUE(rows[0].contains("unreadable"));
  EXPECT_EQ(rows[1]["date"], "2024-01-02");
  const auto st = http.Get("/api/status");
  ASSERT_TRUE(st);
  ASSERT_EQ(st->status, 200) << st->body;
  const json unreadable = json::parse(st->body)["unreadable_records"];
  ASSERT_EQ(unreadable.size(), 1u);
  EXPECT_NE(unreadable[0].get<std::string>().find("scalar_day 2024-01-01"), std::string::npos) << unreadable;
  const auto metrics = http.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->status, 200);
  EXPECT_NE(metrics->body.find("fgmcal_records_unreadable 1"), std::string::npos);
  EXPECT_NE(metrics->body.find("fgmcal_http_refused_total{reason=\"head_too_large\"} 4"), std::string::npos) << metrics->body;
  // The page: drawn without the damaged record, which its banner names.
  const std::string dom = chromium("--dump-dom", "http://" + host + ":" + std::to_string(port) + "/");
  EXPECT_NE(dom.find("data-ready=\"true\""), std::string::npos) << dom.substr(0, 2000);
  EXPECT_NE(dom.find("Records that cannot be read"), std::string::npos);
  EXPECT_NE(dom.find("scalar_day 2024-01-01"), std::string::npos);
  run_command("kill " + std::to_string(pid));
  fs::remove_all(dir);
}

// The dashboard runs as its own account (deploy/systemd/fgmcal-web.service: User=fgmcal-web,
// Group=fgmcal, the state folder read-only): here uid 65534 with the folder's group only, the
// database written meanwhile by another process in WAL mode (whose shared-memory index the
// dashboard cannot write). It serves the records, and the ones written after it started.
TEST(Dashboard, AsItsOwnAccountItReadsADatabaseItCannotWrite) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to run the dashboard under another uid";
  const fs::path dir = fs::temp_directory_path() / "fgmcal-test-dashboard-account";
  fs::remove_all(dir);
  fs::create_directories(dir / "state");
  const gid_t group = 54321;  // the services' group (fgmcal in the unit)
  const fs::path state = dir / "state", db = state / "fgmcal.db", log = dir / "web.log";
  ASSERT_EQ(::chown(state.c_str(), 0, group), 0);
  ASSERT_EQ(::chmod(state.c_str(), 02750), 0);  // new files (the -wal and -shm) take the group
  const mode_t old_mask = ::umask(027);           // the services' UMask
  {
    fgmcal::store::Store writer(db.string());
    SQLite::Database raw(db.string(), SQLite::OPEN_READWRITE);
    raw.exec("INSERT INTO scalar_day (date, usable, rms_nT, record_json, software_version, config_hash, computed_utc) VALUES "
             "('2024-01-01', 1, 0.1, '{\"date\": \"2024-01-01\", \"usable\": true}', 'v', 'h', '2024-01-02T00:00:00Z')");
    ASSERT_TRUE(fs::exists(state / "fgmcal.db-shm"));
    const std::string cmd = "setpriv --reuid=65534 --regid=" + std::to_string(group) + " --clear-groups -- " +
                            std::string(FGMCAL_BIN_DIR) + "/fgmcal-web --db " + db.string() + " --listen 127.0.0.1:0 > " +
                            log.string() + " 2>&1 & echo $!";
    const int pid = std::stoi(run_command(cmd, false).out);
    const auto [host, port] = address_in(log);
    ASSERT_GT(port, 0) << read_file(log);
    EXPECT_NE(read_file("/proc/" + std::to_string(pid) + "/status").find("Uid:\t65534"), std::string::npos);
    httplib::Client http(host, port);
    const auto first = http.Get("/api/scalar");
    ASSERT_TRUE(first);
    ASSERT_EQ(first->status, 200) << first->body;
    EXPECT_EQ(json::parse(first->body).size(), 1u);
    // Written after the dashboard opened it, into the WAL (not checkpointed): seen at once.
    raw.exec("INSERT INTO scalar_day (date, usable, rms_nT, record_json, software_version, config_hash, computed_utc) VALUES "
             "('2024-01-02', 1, 0.1, '{\"date\": \"2024-01-02\", \"usable\": true}', 'v', 'h', '2024-01-03T00:00:00Z')");
    const auto second = http.Get("/api/scalar");
    ASSERT_TRUE(second);
    ASSERT_EQ(second->status, 200) << second->body;
    EXPECT_EQ(json::parse(second->body).size(), 2u);
    const auto st = http.Get("/api/status");
    ASSERT_TRUE(st);
    EXPECT_EQ(st->status, 200) << st->body;
    run_command("kill " + std::to_string(pid));
  }
  ::umask(old_mask);
  fs::remove_all(dir);
}
