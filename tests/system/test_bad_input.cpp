// Bad input through the running pipeline: a corrupt file, a truncated file, a
// stream with a time jump and a malformed index file. The services keep
// running, the errors are counted and logged, and the good data are processed.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../support/process.hpp"
#include "../support/sim.hpp"
#include "fgmcal/telemetry/reader.hpp"

using nlohmann::json;
using fgmcal::test::fgmcal_bin;
using fgmcal::test::run_command;
namespace fs = std::filesystem;

TEST(BadInput, ServicesKeepRunningAndGoodDataIsProcessed) {
  json sc;
  sc["swarm"] = {{"enabled", false}};
  sc["faults"] = fgmcal::test::no_faults();
  const auto dir = fgmcal::test::run_sim("bad-input", 2, 0.5, 23, sc);
  const fs::path in = dir / "input";
  fs::create_directories(in);
  auto read = [](const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::vector<char>((std::istreambuf_iterator<char>(f)), {});
  };
  auto write = [](const fs::path& p, const std::vector<char>& b) { std::ofstream(p, std::ios::binary).write(b.data(), static_cast<std::streamsize>(b.size())); };
  // Day 1 with 2 kB of junk in the middle; day 2 cut in the middle of its last packet.
  auto d1 = read(dir / "telemetry" / "MSS1A_TM_20231120.bin");
  d1.insert(d1.begin() + static_cast<std::ptrdiff_t>(d1.size() / 2), 2048, '\x5a');
  write(in / "a_20231120.bin", d1);
  auto d2 = read(dir / "telemetry" / "MSS1A_TM_20231121.bin");
  d2.resize(d2.size() - 20);
  write(in / "b_20231121.bin", d2);
  // A stream jumping two years ahead (after an outage, say): 50 valid packets of day 2 re-tagged.
  // Two years on is still before the wall clock; a tag beyond it is rejected whatever the
  // stream (ingest.max_future_s: test_ingest_reliability).
  std::vector<std::uint8_t> jump;
  int n = 0;
  fgmcal::telemetry::PacketReader r({}, [&](const fgmcal::telemetry::Packet& p) {
    if (n++ >= 50) return;
    auto q = p;
    q.time.coarse += 2u * 365u * 86400u;
    fgmcal::telemetry::encode(q, jump);
  });
  fgmcal::telemetry::read_paths({(in / "b_20231121.bin").string()}, r);
  write(in / "c_jump.bin", std::vector<char>(jump.begin(), jump.end()));
  // The index folder with a file in no known format and a Dst file with a broken line.
  const fs::path idx = dir / "indices-bad";
  fs::copy(dir / "indices", idx);
  std::ofstream(idx / "README.txt") << "index files for the test\n";
  {
    std::ofstream bad(idx / "dst_broken.txt");
    bad << "DST2311*20  X220   0  1x  12  13  14  15  16  17  18  19  20  21  22  23  24  25  26  27  28  29  30  31  32  33  34  35\n";
  }
  const fs::path work = dir / "work";
  const auto p = run_command(fgmcal_bin() + " pipeline --telemetry " + in.string() + " --indices " + idx.string() +
                             " --preflight " + (dir / "preflight.json").string() + " --workdir " + work.string() +
                             " --timeout 300");
  ASSERT_EQ(p.status, 0) << p.out;
  EXPECT_NE(p.out.find("services stopped cleanly"), std::string::npos);
  const std::string db = (work / "fgmcal.db").string();
  const json scal = json::parse(run_command(fgmcal_bin() + " history --db " + db + " scalar --format json", false).out);
  ASSERT_EQ(scal.size(), 3u);  // the two real days and the day the jump landed on
  EXPECT_TRUE(scal[0]["usable"].get<bool>());
  EXPECT_TRUE(scal[1]["usable"].get<bool>());
  EXPECT_FALSE(scal[2]["usable"].get<bool>());  // 50 packets: too few pairs, reported, not used
  EXPECT_NE(scal[2].value("reason", std::string()).find("too few"), std::string::npos);
  const json ing = json::parse(run_command(fgmcal_bin() + " history --db " + db + " ingest --format json", false).out);
  ASSERT_GE(ing.size(), 2u);
  // The junk is counted on the day its file brought, the cut packet on the next.
  EXPECT_EQ(ing[0]["date"], "2023-11-20");
  EXPECT_GE(ing[0]["rejected"]["crc"].get<int>(), 1);
  EXPECT_EQ(ing[1]["date"], "2023-11-21");
  EXPECT_GE(ing[1]["rejected"]["truncated"].get<int>(), 1);
  // Both good days have usable Euler segments and products; the jump's day is reported unusable.
  const json eul = json::parse(run_command(fgmcal_bin() + " history --db " + db + " euler --format json", false).out);
  ASSERT_EQ(eul.size(), 3u);
  EXPECT_TRUE(eul[0]["usable"].get<bool>());
  EXPECT_TRUE(eul[1]["usable"].get<bool>());
  EXPECT_FALSE(eul[2]["usable"].get<bool>());
  // Every day has a product; the jump's day applies its neighbour's angles (Flags_B bit 3).
  const json prods = json::parse(run_command(fgmcal_bin() + " history --db " + db + " products --format json", false).out);
  ASSERT_EQ(prods.size(), 3u);
  for (const auto& p : prods) EXPECT_TRUE(fs::exists(p["path"].get<std::string>())) << p;
  // The problems are in the logs, by event name.
  auto log = [&](const char* svc) {
    std::ifstream f(work / "logs" / (std::string(svc) + ".log"));
    return std::string((std::istreambuf_iterator<char>(f)), {});
  };
  EXPECT_NE(log("ingest").find("event=packet_rejected"), std::string::npos);
  EXPECT_NE(log("euler").find("event=index_file_problem"), std::string::npos);
  EXPECT_NE(log("ingest").find("event=index_file_problem"), std::string::npos);
  // The ingest service recorded every index file it read, with what was wrong.
  const json ix = json::parse(run_command(fgmcal_bin() + " history --db " + db + " indices --format json", false).out);
  bool broken_reported = false, unknown_reported = false;
  for (const auto& f : ix) {
    if (f["path"].get<std::string>().find("dst_broken.txt") != std::string::npos) broken_reported = !f["problems"].empty();
    if (f["path"].get<std::string>().find("README.txt") != std::string::npos) unknown_reported = f["format"] == "unknown";
  }
  EXPECT_TRUE(broken_reported);
  EXPECT_TRUE(unknown_reported);
  fs::remove_all(dir);
}
