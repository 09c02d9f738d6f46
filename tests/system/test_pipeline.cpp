// System test: a recorded multi-day stream (with link faults) replayed through
// the four services over real sockets. The database history must equal what
// the batch CLIs compute on the same data, and every day must have its product.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../support/jcdf.hpp"
#include "../support/process.hpp"
#include "fgmcal/core/sha256.hpp"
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
  // Products for every day (ICD §7), as the users' reader sees them: the file of the day named
  // with its calibration version, each FGM sample once, the version and SHA-256 the store holds.
  const json prods = json::parse(run_command(fgmcal_bin() + " history --db " + db + " products --format json", false).out);
  ASSERT_EQ(prods.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string d = prods[i]["date"], compact = d.substr(0, 4) + d.substr(5, 2) + d.substr(8, 2);
    const fs::path f = prods[i]["path"].get<std::string>();
    // BBVV: baseline 02, the file version within it: in a database of one baseline, the day's
    // calibration version (the sets of inputs it went through).
    const std::string v = "02" + prods[i]["file_version"].get<std::string>();
    EXPECT_EQ(prods[i]["baseline"], "02");
    EXPECT_EQ(std::stol(prods[i]["file_version"].get<std::string>()), prods[i]["calibration_version"].get<long>());
    EXPECT_EQ(f.filename().string(), "MSS1A_FGM_LR_1B_" + compact + "T000000_" + compact + "T235959_" + v + ".cdf");
    const auto l = fgmcal::test::jcdf_list(f.string());
    EXPECT_EQ(l.globals.at("Data_version").at(0), v);
    const auto& ts = l.var("Timestamp").records;
    ASSERT_EQ(static_cast<long>(ts.size()), prods[i]["rows"].get<long>());
    EXPECT_EQ(ts.front().rfind(d, 0), 0u);
    for (std::size_t k = 1; k < ts.size(); ++k) ASSERT_LT(ts[k - 1], ts[k]) << d;
    EXPECT_EQ(prods[i]["sha256"], fgmcal::sha256::of_file(f.string()));
    EXPECT_TRUE(fs::exists(f.parent_path() / ("MSS1A_FGM_CAL_1B_" + compact + "T000000_" + compact + "T235959_" + v + ".json")));
  }
  // The verdict against the simulation's truth: every injected link fault found.
  const auto v = run_command(fgmcal_bin() + " verdict --db " + db + " --truth " + (dir / "truth.json").string());
  // (calibration.model = spline, the default: the daily results and the curves the products apply; over
  // three days the scalar curve, one cubic with knots 10 days apart, is not yet usable: ill-conditioned,
  // condition 1.1e6 with `calibrate-scalar --spline-knots-days 10` on this simulation)
  for (const char* line : {"scalar calibration, daily fits, 3 usable days", "Euler angles per segment",
                           "Euler angles, B-spline curve, 3 usable segments", "offsets b1 b2 b3", "alpha beta gamma",
                           "products: 3 days"})
    EXPECT_NE(v.out.find(line), std::string::npos) << line << "\n" << v.out;
  // Another run's truth (here: one day fewer) is said to be so, with exit 2, not measured as misses.
  {
    json other = fgmcal::test::read_json(dir / "truth.json");
    other["per_day"].erase(other["per_day"].size() - 1);
    std::ofstream(dir / "other-truth.json") << other.dump();
    const auto w = run_command(fgmcal_bin() + " verdict --db " + db + " --truth " + (dir / "other-truth.json").string());
    EXPECT_EQ(w.status, 2) << w.out;
    EXPECT_NE(w.out.find("is not this run's truth"), std::string::npos) << w.out;
    EXPECT_EQ(w.out.find("MISS"), std::string::npos) << w.out;
  }
  for (const char* fault : {"corrupted packets", "duplicated packets", "NaN samples"}) {
    const auto at = v.out.find(fault);
    ASSERT_NE(at, std::string::npos) << v.out;
    EXPECT_EQ(v.out.substr(at, v.out.find('\n', at) - at).find("MISS"), std::string::npos) << v.out;
  }
  // An export in batch into another folder, as CSV, from the database alone: the same rows and
  // calibration versions, and the pipeline's records and files untouched (the attack found the
  // records repointed at the export, and a summary saying the other days were up to date).
  const fs::path again = work / "exported";
  const auto rp = run_command(fgmcal_bin() + " products --db " + db + " --out " + again.string() + " --format csv");
  ASSERT_EQ(rp.status, 0) << rp.out;
  EXPECT_NE(rp.out.find("3 products exported to " + again.string() + " (the pipeline's records and products unchanged)"),
            std::string::npos) << rp.out;
  const json after = json::parse(run_command(fgmcal_bin() + " history --db " + db + " products --format json", false).out);
  EXPECT_EQ(after, prods) << "an export leaves the store's product records alone";
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_TRUE(fs::exists(prods[i]["path"].get<std::string>()));
    const std::string name = fs::path(prods[i]["path"].get<std::string>()).stem().string() + ".csv";
    const fs::path csv = again / name;
    ASSERT_TRUE(fs::exists(csv)) << csv << " (the same calibration version as the pipeline's)";
    std::ifstream in(csv);
    long rows = 0;
    for (std::string line; std::getline(in, line);) rows += line[0] != '#' && line.rfind("Timestamp,", 0) != 0;
    EXPECT_EQ(rows, prods[i]["rows"].get<long>());
  }
  // With --record the folder becomes the canonical one, explicitly.
  const fs::path moved = work / "canonical";
  const auto rec = run_command(fgmcal_bin() + " products --db " + db + " --out " + moved.string() + " --record");
  ASSERT_EQ(rec.status, 0) << rec.out;
  EXPECT_NE(rec.out.find("3 products written to " + moved.string() + " and recorded; 0 other days up to date"),
            std::string::npos) << rec.out;
  const json recorded = json::parse(run_command(fgmcal_bin() + " history --db " + db + " products --format json", false).out);
  ASSERT_EQ(recorded.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(fs::path(recorded[i]["path"].get<std::string>()).parent_path(), moved);
    EXPECT_EQ(recorded[i]["calibration_version"], prods[i]["calibration_version"]);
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
