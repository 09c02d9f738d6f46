// System test: a recorded multi-day stream (with link faults) replayed through
// the four services over real sockets. The database history must equal what
// the batch CLIs compute on the same data, and every day must have its product.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../support/process.hpp"
#include "../support/sim.hpp"

using nlohmann::json;
using fgmcal::test::fgmcal_bin;
using fgmcal::test::run_command;
namespace fs = std::filesystem;

TEST(Pipeline, ReplayThroughTheServicesEqualsTheBatchTools) {
  json sc;
  sc["swarm"] = {{"enabled", false}};
  const auto dir = fgmcal::test::run_sim("pipeline", 3, 0.5, 13, sc);
  const std::string tm = (dir / "telemetry").string(), ix = (dir / "indices").string(), pf = (dir / "preflight.json").string();
  const fs::path work = dir / "work";
  const auto p = run_command(fgmcal_bin() + " pipeline --telemetry " + tm + " --indices " + ix + " --preflight " + pf +
                             " --workdir " + work.string() + " --timeout 300");
  ASSERT_EQ(p.status, 0) << p.out;
  EXPECT_NE(p.out.find("services stopped cleanly"), std::string::npos) << p.out;
  const std::string db = (work / "fgmcal.db").string();

  // Scalar: the stored days are the batch CLI's days, record for record.
  const json batch = json::parse(run_command(fgmcal_bin() + " calibrate-scalar --telemetry " + tm + " --preflight " + pf + " --json", false).out);
  const json hist = json::parse(run_command(fgmcal_bin() + " history --db " + db + " scalar --format json", false).out);
  ASSERT_EQ(hist.size(), 3u);
  EXPECT_EQ(hist, batch["days"]);

  // Euler: the same segments and angles as estimate-euler with the pipeline's defaults (night, dst, 1-day segments).
  const json eb = json::parse(run_command(fgmcal_bin() + " estimate-euler --telemetry " + tm + " --preflight " + pf +
                                              " --indices " + ix + " --select night --external dst --json", false).out);
  const json eh = json::parse(run_command(fgmcal_bin() + " history --db " + db + " euler --format json", false).out);
  ASSERT_EQ(eh.size(), eb["segments"].size());
  for (std::size_t i = 0; i < eh.size(); ++i) {
    EXPECT_EQ(eh[i]["start_utc"], eb["segments"][i]["start_utc"]);
    for (int k = 0; k < 3; ++k) {
      // Same data, same code: equal to rounding.
      EXPECT_NEAR(eh[i]["euler_deg"][k].get<double>(), eb["segments"][i]["euler_deg"][k].get<double>(), 1e-10);
    }
  }
  // Products for every day, each naming its calibration version.
  for (const char* d : {"2023-11-20", "2023-11-21", "2023-11-22"}) {
    const fs::path f = work / "products" / (std::string("MSS1A_FGM_CAL_") + d + ".csv");
    ASSERT_TRUE(fs::exists(f)) << f;
    std::ifstream in(f);
    std::string comment, header, first;
    std::getline(in, comment);
    std::getline(in, header);
    std::getline(in, first);
    EXPECT_NE(comment.find("calibration version"), std::string::npos);
    EXPECT_EQ(header.rfind("time_utc,mjd2000,lat_deg,lon_deg,r_km,B_FGM_1", 0), 0u);
    EXPECT_EQ(first.rfind(d, 0), 0u);
  }
  // Each day processed exactly once: no late data in an in-order replay.
  const json ing = json::parse(run_command(fgmcal_bin() + " history --db " + db + " ingest --format json", false).out);
  ASSERT_EQ(ing.size(), 3u);
  for (const auto& d : ing) EXPECT_TRUE(d["complete"].get<bool>());
  std::ifstream log(work / "logs" / "scalar.log");
  const std::string text((std::istreambuf_iterator<char>(log)), {});
  std::size_t n = 0;
  for (std::size_t pos = 0; (pos = text.find("event=scalar_done", pos)) != std::string::npos; ++pos) ++n;
  EXPECT_EQ(n, 3u);
  fs::remove_all(dir);
}
