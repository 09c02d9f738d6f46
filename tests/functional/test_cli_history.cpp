// Operators' tools: results stored with --db are read back read-only by
// `fgmcal history`, `trend` and `periodogram` with the keys of the batch CLIs.
#include <gtest/gtest.h>

#include <sstream>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "../support/process.hpp"
#include "../support/sim.hpp"

using nlohmann::json;
using fgmcal::test::fgmcal_bin;
using fgmcal::test::run_command;

TEST(CliHistory, StoredResultsReadBackWithTheSameKeys) {
  json sc;
  sc["swarm"] = {{"enabled", false}};
  const auto dir = fgmcal::test::run_sim("cli-history", 7, 0.1, 5, sc);
  const std::string tm = (dir / "telemetry").string(), pf = (dir / "preflight.json").string(), db = (dir / "p.db").string();
  const auto c = run_command(fgmcal_bin() + " calibrate-scalar --telemetry " + tm + " --preflight " + pf + " --json --db " + db, false);
  ASSERT_EQ(c.status, 0);
  const json batch = json::parse(c.out);
  const auto h = run_command(fgmcal_bin() + " history --db " + db + " scalar --format json", false);
  ASSERT_EQ(h.status, 0) << h.out;
  EXPECT_EQ(json::parse(h.out), batch["days"]);  // the stored records are the batch CLI's days, key for key

  const auto e = run_command(fgmcal_bin() + " estimate-euler --telemetry " + tm + " --preflight " + pf + " --indices " +
                                 (dir / "indices").string() + " --select paper --json --db " + db, false);
  ASSERT_EQ(e.status, 0);
  const json ej = json::parse(e.out);
  const json he = json::parse(run_command(fgmcal_bin() + " history --db " + db + " euler --format json", false).out);
  ASSERT_EQ(he.size(), ej["segments"].size());
  EXPECT_EQ(he[0], ej["segments"][0]);

  const json tr = json::parse(run_command(fgmcal_bin() + " trend --db " + db + " --param S1 --json", false).out);
  EXPECT_EQ(tr["n"].get<int>(), 7);
  EXPECT_NEAR(tr["mean"].get<double>(), batch["stability"]["sensitivities"]["mean"][0].get<double>(), 1e-12);
  EXPECT_NEAR(tr["slope_per_day"].get<double>(), batch["stability"]["sensitivities"]["slope_per_day"][0].get<double>(), 1e-15);
  // The periodograms stored with the segments are those `fgmcal periodogram` computes (one rule).
  const json stored = json::parse(run_command(fgmcal_bin() + " history --db " + db + " periodogram --format json", false).out);
  ASSERT_EQ(stored.size(), 3u);
  for (const auto& st : stored) {
    const auto pg = run_command(fgmcal_bin() + " periodogram --db " + db + " --param " + st["param"].get<std::string>() + " --json", false);
    ASSERT_EQ(pg.status, 0);
    const json p = json::parse(pg.out);
    EXPECT_EQ(p["period_days"], st["period_days"]) << st;
    EXPECT_EQ(p["power"], st["power"]) << st;
    EXPECT_EQ(p["false_alarm"], st["false_alarm"]) << st;
    EXPECT_EQ(p["n"], st["n"]) << st;
  }
  // An unknown kind is named as such, in both formats.
  for (const char* fmt : {"table", "json"}) {
    const auto u = run_command(fgmcal_bin() + " history --db " + db + " bogus --format " + fmt);
    EXPECT_NE(u.status, 0) << fmt;
    EXPECT_NE(u.out.find("unknown"), std::string::npos) << u.out;
    EXPECT_NE(u.out.find("'bogus'"), std::string::npos) << u.out;
  }
  const auto bad = run_command(fgmcal_bin() + " trend --db " + db + " --param S7");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.out.find("--param"), std::string::npos);
  // The tables for people wrap by design into blocks of at most 100 columns, each keyed by the date.
  for (const char* what : {"scalar", "euler", "ingest"}) {
    const auto t = run_command(fgmcal_bin() + " history --db " + db + " " + what, false);
    ASSERT_EQ(t.status, 0) << t.out;
    std::istringstream in(t.out);
    std::size_t headers = 0;
    for (std::string line; std::getline(in, line);) {
      EXPECT_LE(line.size(), 100u) << what << ": " << line;
      headers += line.rfind("date", 0) == 0 || line.rfind("start_utc", 0) == 0 ? 1 : 0;
    }
    EXPECT_GE(headers, 1u) << t.out;
  }
  // Every other kind's table too (those this database has none of: their headers).
  for (const char* what : {"residuals", "periodogram", "indices", "inversions", "products", "applied", "failures", "status"}) {
    const auto t = run_command(fgmcal_bin() + " history --db " + db + " " + what, false);
    ASSERT_EQ(t.status, 0) << what << ": " << t.out;
    std::istringstream in(t.out);
    for (std::string line; std::getline(in, line);) EXPECT_LE(line.size(), 100u) << what << ": " << line;
  }
  std::filesystem::remove_all(dir);
}
