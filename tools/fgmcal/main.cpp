// fgmcal — command-line tools of the FGM calibration ground segment.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "commands.hpp"
#include "fgmcal/core/memory.hpp"

int main(int argc, char** argv) {
  // Log lines (progress when stderr is not a terminal, warnings of the libraries) on stderr: stdout is the output.
  spdlog::set_default_logger(spdlog::stderr_color_mt("fgmcal"));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%SZ %l %v", spdlog::pattern_time_type::utc);  // one command's lines: no logger name
  // Batch runs over whole days: large arrays in huge pages (fewer page faults; see memory.hpp).
  // The services (their own executables) keep 4 KiB pages and a day's memory.
  fgmcal::memory::set_prefer_huge_pages(true);
  CLI::App app{"fgmcal: in-flight calibration of a satellite fluxgate magnetometer"};
  app.formatter(fgmcal::cli::narrow_formatter());  // before the subcommands, which take it on
  app.require_subcommand(1);
  app.set_version_flag("--version", fgmcal::kSoftware);
  fgmcal::cli::register_field(app);
  fgmcal::cli::register_spectrum(app);
  fgmcal::cli::register_orbit_field(app);
  fgmcal::cli::register_simulate(app);
  fgmcal::cli::register_inspect(app);
  fgmcal::cli::register_calibrate_scalar(app);
  fgmcal::cli::register_estimate_euler(app);
  fgmcal::cli::register_history(app);
  fgmcal::cli::register_pipeline(app);
  fgmcal::cli::register_replay(app);
  fgmcal::cli::register_invert(app);
  fgmcal::cli::register_products(app);
  fgmcal::cli::register_keygen(app);
  fgmcal::cli::register_verdict(app);
  fgmcal::cli::register_report(app);
  fgmcal::cli::register_store(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fgmcal: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
