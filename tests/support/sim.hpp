// Running the simulator into a temporary folder (tests only).
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <nlohmann/json.hpp>
#include <string>

#include "fgmcal/sim/simulator.hpp"

namespace fgmcal::test {

/// The simulations a test process made, removed when it exits (a whole suite run leaves no
/// gigabytes behind in /tmp), unless FGMCAL_KEEP_TEST_DATA is set (to look at them).
struct MadeFolders {
  std::set<std::filesystem::path> paths;
  ~MadeFolders() {
    if (std::getenv("FGMCAL_KEEP_TEST_DATA") != nullptr) return;
    std::error_code ec;
    for (const auto& p : paths) std::filesystem::remove_all(p, ec);
  }
};
inline MadeFolders& made_folders() {
  static MadeFolders m;
  return m;
}

inline std::filesystem::path run_sim(const std::string& name, int days, double rate, std::uint64_t seed,
                                     const nlohmann::json& scenario = nlohmann::json::object(),
                                     const std::string& start = "2023-11-20") {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("fgmcal-test-sim-" + name);
  std::filesystem::remove_all(dir);
  made_folders().paths.insert(dir);
  sim::SimulationRequest r;
  r.start_date = start;
  r.days = days;
  r.out_dir = dir.string();
  r.seed = seed;
  r.rate_hz = rate;
  r.model_dir = std::string(FGMCAL_SOURCE_DIR) + "/config/models";
  r.scenario = sim::Scenario::from_json(scenario);
  sim::simulate(r);
  return dir;
}

inline nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

/// Scenario fragments.
inline nlohmann::json no_faults() {
  return {{"corrupt_per_day", 0}, {"duplicate_per_day", 0}, {"reorder_per_day", 0}, {"gaps_per_day", 0}, {"nan_per_day", 0}};
}

}  // namespace fgmcal::test
