// fgmcal-web: the dashboard of the pipeline, read-only on its database.
//   fgmcal-web --db FILE [--listen 127.0.0.1:8600] [--config FILE]
// With --config, the database, the listen address and the dygraphs folder come
// from the pipeline configuration (paths.database, web.*); --db and --listen win.
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <thread>

#include "fgmcal/config/config.hpp"
#include "fgmcal/version.hpp"
#include "fgmcal/web/dashboard.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fgmcal-web: the dashboard of the FGM calibration pipeline (read-only on its database)"};
  std::string db, listen, config;
  app.add_option("--db", db, "Pipeline database (opened read-only)");
  app.add_option("--listen", listen, "host:port to serve on (default 127.0.0.1:8600; port 0: any free port)");
  app.add_option("--config", config, "Pipeline configuration (JSON): paths.database and web.*")->check(CLI::ExistingFile);
  app.set_version_flag("--version", fgmcal::kSoftware);
  app.footer("Example: build/bin/fgmcal-web --db build/demo/work/fgmcal.db --listen 127.0.0.1:8600");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    spdlog::set_default_logger(spdlog::stderr_color_mt("fgmcal-web"));
    spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%eZ %n %l %v", spdlog::pattern_time_type::utc);
    fgmcal::config::Config c;
    if (!config.empty()) {
      c = fgmcal::config::Config::read(config);
      spdlog::set_level(spdlog::level::from_str(c.logging.level));
    }
    fgmcal::web::Options o;
    o.database = !db.empty() ? db : config.empty() ? "" : c.paths.database;
    if (o.database.empty()) throw std::runtime_error("give --db FILE (or --config with paths.database)");
    o.dygraphs = c.web.dygraphs;
    const std::string addr = !listen.empty() ? listen : c.web.listen;
    const auto colon = addr.rfind(':');
    if (colon == std::string::npos || colon == 0) throw std::runtime_error("--listen must be host:port, not '" + addr + "'");
    o.host = addr.substr(0, colon);
    try {
      o.port = std::stoi(addr.substr(colon + 1));
    } catch (const std::exception&) {
      throw std::runtime_error("--listen must be host:port, not '" + addr + "'");
    }
    if (o.port < 0 || o.port > 65535) throw std::runtime_error("--listen: port out of range in '" + addr + "'");
    fgmcal::web::Dashboard d(o);
    d.bind();
    std::signal(SIGTERM, on_signal);
    std::signal(SIGINT, on_signal);
    // The address on stdout (with the port chosen for port 0), for scripts and `fgmcal pipeline`.
    std::printf("fgmcal-web: serving http://%s:%d/ (database %s)\n", o.host.c_str(), d.port(), o.database.c_str());
    std::fflush(stdout);
    spdlog::info("event=start service=web listen={}:{} database={}", o.host, d.port(), o.database);
    std::thread server([&] { d.serve(); });
    while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    d.stop();
    server.join();
    spdlog::info("event=stop service=web");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fgmcal-web: error: %s\n", e.what());
    return 1;
  }
}
