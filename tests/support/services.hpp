// The pipeline configuration of a test: a simulated mission's inputs and a
// work folder, with local endpoints (tests only).
#pragma once

#include <filesystem>
#include <string>

#include "fgmcal/config/config.hpp"

namespace fgmcal::test {

enum class Sockets { ipc, inproc };

/// Inputs from the simulation folder `dir`, outputs in `work`; ipc:// sockets in
/// `work` (one process per service) or inproc:// (services sharing a context).
inline config::Config local_config(const std::filesystem::path& dir, const std::filesystem::path& work,
                                   Sockets sockets = Sockets::ipc) {
  config::Config c;
  c.paths.spool = (work / "spool").string();
  c.paths.archive = (work / "archive").string();
  c.paths.products = (work / "products").string();
  c.paths.database = (work / "fgmcal.db").string();
  c.paths.indices = (dir / "indices").string();
  c.paths.preflight = (dir / "preflight.json").string();
  c.paths.models = std::string(FGMCAL_SOURCE_DIR) + "/config/models";
  auto at = [&](const char* name) {
    return sockets == Sockets::inproc ? "inproc://" + std::string(name) : "ipc://" + (work / name).string() + ".sock";
  };
  c.endpoints.ingest = at("ingest");
  c.endpoints.scalar = at("scalar");
  c.endpoints.euler = at("euler");
  c.endpoints.products = at("products");
  c.endpoints.input = at("input");
  c.web.listen = "127.0.0.1:0";  // any free port: tests run side by side
  return c;
}

/// The simulation's telemetry files copied into the configuration's spool folder (created).
inline void spool_telemetry(const std::filesystem::path& dir, const config::Config& c) {
  std::filesystem::create_directories(c.paths.spool);
  for (const auto& e : std::filesystem::directory_iterator(dir / "telemetry"))
    std::filesystem::copy_file(e.path(), std::filesystem::path(c.paths.spool) / e.path().filename());
}

}  // namespace fgmcal::test
