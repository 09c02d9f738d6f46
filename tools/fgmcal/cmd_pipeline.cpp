// `fgmcal pipeline`: runs the four services as separate processes over real
// sockets on recorded data, with the dashboard (fgmcal-web) beside them, replays the inputs as fast as the pipeline takes
// them, waits until every day is processed and its product written, stops
// the services with SIGTERM and prints a summary.
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <thread>

#include "commands.hpp"
#include "fgmcal/products/writer.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/config/config.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/store/store.hpp"
#include "fgmcal/telemetry/reader.hpp"

extern char** environ;

namespace fgmcal::cli {
namespace {
namespace fs = std::filesystem;
using namespace std::chrono_literals;

struct PipelineArgs {
  std::string telemetry, indices, preflight, workdir, config, web_listen = "127.0.0.1:0";
  double timeout_s = 600.0, hold_s = 0.0;
};

// The dashboard's address from its log ("fgmcal-web: serving http://HOST:PORT/ …"), waiting up to 5 s.
std::string dashboard_address(const fs::path& log, pid_t pid) {
  for (int i = 0; i < 50; ++i) {
    std::ifstream in(log);
    for (std::string line; std::getline(in, line);) {
      const auto at = line.find("serving http://");
      if (at != std::string::npos) return line.substr(at + 8, line.find(' ', at + 8) - at - 8);
    }
    int st = 0;
    if (waitpid(pid, &st, WNOHANG) == pid) return "";
    std::this_thread::sleep_for(100ms);
  }
  return "";
}

std::string self_dir() { return fs::canonical("/proc/self/exe").parent_path().string(); }

pid_t spawn(const std::string& exe, const std::string& cfg, const std::string& log) {
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&fa, STDOUT_FILENO, STDERR_FILENO);
  std::vector<std::string> args{exe, "--config", cfg};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, exe.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error(exe + ": cannot start (" + std::strerror(rc) + ")");
  return pid;
}

// Every complete day has its scalar result and an Euler segment over it, and then its product
// (which applies the nearest usable fit or segment where the day's own is not usable), unless
// nothing usable exists yet to apply. With calibration.model = spline, also the scalar curve over
// the window that ends with the last complete day and the Euler curve over the window that ends
// with the newest usable segment (usable or not: they were fitted).
// Read from the columns beside the records (none is parsed): it is asked twice a second.
bool all_done(store::Store& s, std::size_t expected_days, bool spline, std::string& state) {
  const auto ingest = s.ingest_days("", "", false);
  const auto scalar = s.scalar_revisions();
  const auto euler = s.euler_segment_index();
  const auto products = s.products("", "", false);
  const bool any_fit = std::any_of(scalar.begin(), scalar.end(), [](const auto& r) { return r.usable; });
  const bool any_segment = std::any_of(euler.begin(), euler.end(), [](const auto& e) { return e.usable; });
  std::size_t done = 0;
  for (const auto& d : ingest) {
    if (!d.complete) continue;
    const auto sc = std::find_if(scalar.begin(), scalar.end(), [&](const auto& r) { return r.key == d.date; });
    if (sc == scalar.end()) continue;
    const auto seg = std::find_if(euler.begin(), euler.end(), [&](const auto& e) {
      return e.start_utc.substr(0, 10) <= d.date && d.date < e.end_utc.substr(0, 10);
    });
    if (seg == euler.end() && any_fit) continue;
    if (!any_fit || !any_segment) {
      ++done;
      continue;
    }
    done += std::any_of(products.begin(), products.end(), [&](const auto& p) { return p.date == d.date; });
  }
  state = std::to_string(ingest.size()) + " days ingested, " + std::to_string(scalar.size()) + " calibrated, " +
          std::to_string(euler.size()) + " segments, " + std::to_string(products.size()) + " products";
  bool curve_done = true;
  if (spline && !ingest.empty()) {
    const auto curves = s.curves(store::Curve::scalar);
    const double last = std::floor(time::TaiTime::parse_iso_utc(ingest.back().date).mjd2000_utc());
    const std::string after_last = time::TaiTime::from_mjd2000_utc(last + 1.0).iso_utc(0).substr(0, 10);
    const auto ends = [](const std::vector<store::CurveRecord>& cs, const std::string& to) {
      return std::any_of(cs.begin(), cs.end(), [&](const auto& c) { return c.window_to == to; });
    };
    curve_done = ends(curves, after_last);
    state += ", " + std::to_string(curves.size()) + " scalar curves";
    // The Euler curve over the window that ends with the newest usable segment.
    const auto ecurves = s.curves(store::Curve::euler);
    const std::string end = store::euler_curve_window_end(euler);
    curve_done = curve_done && (end.empty() || ends(ecurves, end));
    state += ", " + std::to_string(ecurves.size()) + " Euler curves";
  }
  return expected_days > 0 && ingest.size() >= expected_days && done == ingest.size() && curve_done;
}

void run_pipeline(const PipelineArgs& a) {
  const fs::path work = fs::absolute(a.workdir);
  fs::create_directories(work / "logs");
  config::Config base = a.config.empty() ? config::Config{} : config::Config::read(a.config);
  config::Config c = base;
  c.paths.spool = (work / "spool").string();
  c.paths.archive = (work / "archive").string();
  c.paths.products = (work / "products").string();
  c.paths.database = (work / "fgmcal.db").string();
  c.paths.indices = fs::absolute(a.indices).string();
  c.paths.preflight = fs::absolute(a.preflight).string();
  if (c.paths.models.empty()) c.paths.models = model_dir();
  // Local sockets in the work folder: no port can collide with another run.
  c.endpoints.ingest = "ipc://" + (work / "ingest.sock").string();
  c.endpoints.scalar = "ipc://" + (work / "scalar.sock").string();
  c.endpoints.euler = "ipc://" + (work / "euler.sock").string();
  c.endpoints.products = "ipc://" + (work / "products.sock").string();
  c.endpoints.input = "ipc://" + (work / "input.sock").string();
  c.web.listen = a.web_listen;
  c.ingest.idle_complete_s = 3.0;  // a replay ends: what has arrived is complete
  c.ingest.poll_ms = 100;
  c.validate();
  fs::create_directories(c.paths.spool);
  const std::string cfg = (work / "config.json").string();
  std::ofstream(cfg) << c.to_json().dump(2) << "\n";

  const std::vector<std::string> inputs = telemetry::expand_paths({a.telemetry});
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::pair<std::string, pid_t>> pids;
  for (const char* svc : {"ingest", "scalar", "euler", "products"}) {
    const std::string exe = self_dir() + "/fgmcal-" + svc;
    pids.emplace_back(svc, spawn(exe, cfg, (work / "logs" / (std::string(svc) + ".log")).string()));
  }
  // The dashboard, read-only on the database: not a service the run waits for.
  const fs::path web_log = work / "logs" / "web.log";
  pid_t web = -1;
  try {
    web = spawn(self_dir() + "/fgmcal-web", cfg, web_log.string());
    const std::string url = dashboard_address(web_log, web);
    if (url.empty()) {
      std::printf("dashboard: did not start, see %s\n", web_log.c_str());
    } else {
      std::printf("dashboard: %s (while the pipeline runs)\n", url.c_str());
    }
    std::fflush(stdout);
  } catch (const std::exception& e) {
    std::printf("dashboard: %s\n", e.what());
  }
  // Replay as fast as the pipeline takes it: each file appears whole (under a dot name, then
  // renamed). The recorded file is linked into the spool (ingest only reads spool files), or
  // copied where it cannot be linked (another file system): the replay adds no copy of the
  // mission's telemetry to the pipeline's own work.
  for (const auto& f : inputs) {
    const fs::path dst = fs::path(c.paths.spool) / fs::path(f).filename();
    const fs::path tmp = fs::path(c.paths.spool) / ("." + fs::path(f).filename().string());
    std::error_code ec;
    fs::remove(tmp, ec);
    fs::create_hard_link(f, tmp, ec);
    if (ec) fs::copy_file(f, tmp, fs::copy_options::overwrite_existing);
    fs::rename(tmp, dst);
  }
  std::string state, early;
  bool ok = false;
  std::optional<products::Writer> watcher;  // asks, without writing, whether every product is up to date
  while (early.empty() && std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(a.timeout_s)) {
    std::this_thread::sleep_for(500ms);
    for (auto& [name, pid] : pids) {
      int st = 0;
      if (pid > 0 && waitpid(pid, &st, WNOHANG) == pid) {
        early = name;
        pid = -1;  // already reaped
      }
    }
    if (!early.empty() || !fs::exists(c.paths.database)) continue;
    store::Store s(c.paths.database, store::Store::Mode::read_only);
    if (all_done(s, inputs.empty() ? 0 : 1, c.calibration.model == "spline", state)) {
      if (!watcher) watcher.emplace(c);
      ok = watcher->plan(s, "", "", true).empty();  // no product still to be rewritten from newer inputs
    }
    if (ok) break;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();  // without --hold
  if (ok && a.hold_s > 0) {
    std::printf("pipeline: done; services and dashboard kept running for %.0f s (--hold)\n", a.hold_s);
    std::fflush(stdout);
    std::this_thread::sleep_for(std::chrono::duration<double>(a.hold_s));
  }
  int failures = 0;
  if (web > 0) {
    kill(web, SIGTERM);
    int st = 0;
    waitpid(web, &st, 0);
  }
  // Every service is stopped, whatever happened above.
  for (const auto& [name, pid] : pids)
    if (pid > 0) kill(pid, SIGTERM);
  std::string memory;
  for (const auto& [name, pid] : pids) {
    if (pid <= 0) continue;
    int st = 0;
    struct rusage ru {};
    wait4(pid, &st, 0, &ru);  // with the child's peak resident memory
    memory += " " + name + " " + std::to_string(ru.ru_maxrss / 1024) + " MB";
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) {
      std::fprintf(stderr, "fgmcal: service %s did not stop cleanly (status %d)\n", name.c_str(), st);
      ++failures;
    }
  }
  if (!early.empty()) throw std::runtime_error("service " + early + " exited early; see " + (work / "logs").string());
  if (!ok) throw std::runtime_error("pipeline did not finish within " + std::to_string(a.timeout_s) + " s: " + state);
  store::Store s(c.paths.database, store::Store::Mode::read_only);
  char took[96];
  std::snprintf(took, sizeof took, " in %.1f s (services stopped %s)", secs, failures ? "with errors" : "cleanly");
  std::fputs(wrap("pipeline: " + state + took, 0, 4).c_str(), stdout);
  std::printf("peak memory:%s\n", memory.c_str());
  for (const auto& rec : s.scalar_days()) {
    const calib::DayRecord r = calib::read_day_record(rec.record);
    if (!r.usable) {
      std::printf("  scalar %s not usable: %s\n", r.date.c_str(), r.reason.c_str());
      continue;
    }
    const auto &p = r.parameters, &sg = r.sigma;
    // Three lines a day, within 100 columns.
    std::printf("  scalar %s: b = %9.3f %9.3f %9.3f nT       ± %.3f %.3f %.3f, rms %.4f nT\n", r.date.c_str(),
                p.offsets_nT[0], p.offsets_nT[1], p.offsets_nT[2], sg.offsets_nT[0], sg.offsets_nT[1], sg.offsets_nT[2],
                r.rms_nT);
    std::printf("  %17s  S = %9.7f %9.7f %9.7f          ± %.1e %.1e %.1e\n", "", p.sensitivities[0], p.sensitivities[1],
                p.sensitivities[2], sg.sensitivities[0], sg.sensitivities[1], sg.sensitivities[2]);
    std::printf("  %17s  u = %9.5f %9.5f %9.5f deg      ± %.1e %.1e %.1e\n", "", p.nonorthogonality_deg[0],
                p.nonorthogonality_deg[1], p.nonorthogonality_deg[2], sg.nonorthogonality_deg[0],
                sg.nonorthogonality_deg[1], sg.nonorthogonality_deg[2]);
  }
  for (const auto& e : s.euler_segments()) {
    const euler::SegmentSummary r = euler::read_segment_record(e.record);
    if (!r.usable) {
      std::fputs(wrap("  euler " + r.start_utc + " not usable: " + r.reason, 0, 6).c_str(), stdout);
      continue;
    }
    std::printf("  euler %s: %.7f %.7f %.7f deg ± %.2f %.2f %.2f″, F rms %.3f nT\n", r.start_utc.substr(0, 10).c_str(),
                r.euler_deg[0], r.euler_deg[1], r.euler_deg[2], r.sigma_correlated_arcsec[0], r.sigma_correlated_arcsec[1],
                r.sigma_correlated_arcsec[2],
                e.residuals.contains("model") ? e.residuals["model"]["F"].value("rms", 0.0) : 0.0);
  }
  const auto prods = s.products();
  if (!prods.empty()) std::printf("products in %s:\n", cli::near(fs::path(prods.front().path).parent_path().string()).c_str());
  for (const auto& p : prods)
    std::printf("  product %s: %s (%ld rows)\n", p.date.c_str(), fs::path(p.path).filename().c_str(), p.rows);
  std::printf("database: %s\n", cli::near(c.paths.database).c_str());
  if (failures) throw std::runtime_error("services did not stop cleanly");
}

}  // namespace

void register_pipeline(CLI::App& app) {
  auto a = std::make_shared<PipelineArgs>();
  CLI::App* sub = app.add_subcommand("pipeline", "Run the four services on recorded data until every day is processed");
  sub->footer("Example: build/bin/fgmcal pipeline --telemetry build/demo/telemetry --indices build/demo/indices --preflight build/demo/preflight.json --workdir /tmp/work");
  sub->add_option("--telemetry", a->telemetry, "Folder (or file) of packet files")->required();
  sub->add_option("--indices", a->indices, "Folder of index files")->required();
  sub->add_option("--preflight", a->preflight, "Pre-flight file")->required();
  sub->add_option("--workdir", a->workdir, "Work folder: spool, archive, products, database, logs")->required();
  sub->add_option("--config", a->config, "Configuration to start from (default: the built-in one)");
  sub->add_option("--timeout", a->timeout_s, "Give up after this many seconds")->capture_default_str();
  sub->add_option("--web-listen", a->web_listen, "Address of the dashboard (fgmcal-web); port 0: any free port")
      ->capture_default_str();
  sub->add_option("--hold", a->hold_s, "Keep the services and the dashboard running this many seconds after the run")
      ->capture_default_str();
  sub->callback([a] { run_pipeline(*a); });
}

}  // namespace fgmcal::cli
