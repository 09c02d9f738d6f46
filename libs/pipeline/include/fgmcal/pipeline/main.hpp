// The entry point shared by the service mains: `<name> --config FILE.json`
// (CLI11; unknown arguments are refused). Reads and validates the
// configuration, sets up logging (spdlog to stderr, UTC ISO time stamps) and
// the signal handlers, and runs the service until SIGTERM or SIGINT.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <string>

#include "fgmcal/config/config.hpp"
#include "fgmcal/pipeline/service.hpp"
#include "fgmcal/version.hpp"

namespace fgmcal::pipeline {

template <class S>
int service_main(int argc, char** argv, const char* name, const char* about) {
  CLI::App app{std::string(name) + ": " + about};
  std::string path;
  app.add_option("--config", path, "Pipeline configuration (JSON), e.g. config/mss1a.json")->required()->check(CLI::ExistingFile);
  app.set_version_flag("--version", kSoftware);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    const config::Config c = config::Config::read(path);
    spdlog::set_default_logger(spdlog::stderr_color_mt(name));
    spdlog::set_level(spdlog::level::from_str(c.logging.level));
    spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%eZ %n %l %v", spdlog::pattern_time_type::utc);
    install_signal_handlers();
    bound_heap(S::kHeapMmapOctets);
    S service(c);
    return service.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", name, e.what());
    return 1;
  }
}

}  // namespace fgmcal::pipeline
