// The four presets of the source paper (config/invert/24a–24d.json) on a
// simulated November 2023 – April 2024 mission: each converges, recovers the
// angles, and the four sets of angles agree within their uncertainties.
//
// The mission is simulated at 0.1 Hz (the inversion keeps one sample in 30 s
// anyway), with the full truth field — CHAOS-7.18 core and the CHAOS-7
// lithosphere to degree 60, magnetospheric and Dst-driven fields, dayside
// ionosphere, faults — except that the core is frozen at 2024-01-15: the
// presets' model has one epoch and no secular variation, and over three
// months the core's secular variation alone moves the angles by about 1″
// (see docs/inversion.md).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>

#include "../support/process.hpp"
#include "../support/sim.hpp"

namespace fs = std::filesystem;
using namespace fgmcal;
using nlohmann::json;

TEST(InvertPresets, FourPaperModelsGiveConsistentAngles) {
  const fs::path dir = test::run_sim("invert-presets", 170, 0.1, 5, {{"field", {{"core_epoch", "2024-01-15"}}}}, "2023-11-01");
  const json truth = test::read_json(dir / "truth.json");
  std::map<std::string, json> out;
  for (const char* p : {"24a", "24b", "24c", "24d"}) {
    const auto r = test::run_command(test::fgmcal_bin() + " invert --json --config " + FGMCAL_SOURCE_DIR + "/config/invert/" +
                                         p + ".json --root " + dir.string(),
                                     false);
    ASSERT_EQ(r.status, 0) << p;
    out[p] = json::parse(r.out);
    EXPECT_TRUE(out[p]["converged"].get<bool>()) << p;
    EXPECT_TRUE(fs::exists(dir / (std::string("invert-") + p) / "model.shc")) << p;
    for (int k = 0; k < 3; ++k) {
      const double err = (out[p]["euler_deg"][k].get<double>() - truth["euler_deg"][k].get<double>()) * 3600.0;
      EXPECT_LT(std::abs(err), 5.0) << p << " angle " << k;
    }
  }
  // 24c and 24d add Swarm vector data below 41°, nothing else.
  EXPECT_GT(out["24c"]["n_data"]["swarm_vector"].get<int>(), 1.5 * out["24a"]["n_data"]["swarm_vector"].get<int>());
  EXPECT_EQ(out["24c"]["n_data"]["mss1_vector"], out["24a"]["n_data"]["mss1_vector"]);
  EXPECT_EQ(out["24d"]["n_data"]["mss1_vector"], out["24b"]["n_data"]["mss1_vector"]);
  // Pairwise agreement: 18 comparisons (6 pairs × 3 angles) of estimates with errors that
  // are not independent (24a/24c, 24b/24d share their MSS-1 data): 3 combined σ keeps the
  // chance of a false alarm below 5 % while a real 1″ inconsistency (σ ≈ 0.08″) fails it.
  const char* names[] = {"24a", "24b", "24c", "24d"};
  for (int i = 0; i < 4; ++i) {
    for (int j = i + 1; j < 4; ++j) {
      for (int k = 0; k < 3; ++k) {
        const json& a = out[names[i]];
        const json& b = out[names[j]];
        const double d = (a["euler_deg"][k].get<double>() - b["euler_deg"][k].get<double>()) * 3600.0;
        const double s = std::hypot(a["sigma_arcsec"][k].get<double>(), b["sigma_arcsec"][k].get<double>());
        EXPECT_LT(std::abs(d), 3.0 * s) << names[i] << " vs " << names[j] << " angle " << k << ": " << d << "″, σ " << s << "″";
      }
    }
  }
  fs::remove_all(dir);
}
