// The acceptance run: `fgmcal simulate` for two days at 1 Hz, checked
// by the independent ICD checker and by `fgmcal inspect` against truth.json.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <nlohmann/json.hpp>

#include "../support/capability.hpp"
#include "../support/process.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
std::pair<int, std::string> run(const std::string& cmd) {
  const auto r = fgmcal::test::run_command(cmd, true);
  return {r.status, r.out};
}
}  // namespace

TEST(CliSimulate, TwoDaysPassTheIcdCheckerAndInspectMatchesTruth) {
  const fs::path dir = fs::temp_directory_path() / "fgmcal-test-cli-sim";
  fs::remove_all(dir);
  const std::string bin = std::string(FGMCAL_BIN_DIR) + "/fgmcal";
  const auto [st, out] = run(bin + " simulate --start 2023-11-20 --days 2 --out " + dir.string());
  ASSERT_EQ(st, 0) << out;
  for (const char* f : {"truth.json", "preflight.json", "scenario.json", "telemetry/MSS1A_TM_20231120.bin",
                        "telemetry/MSS1A_TM_20231121.bin", "indices/Kp_ap_since_1932.txt", "indices/dst2311.txt",
                        "indices/omni2_2023.dat", "swarm/SW_SIM_A_20231120.csv"}) {
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  }
  std::ifstream tin(dir / "truth.json");
  const json truth = json::parse(tin);
  for (const char* k : {"euler_deg", "vfm_euler_deg", "per_day", "faults"}) EXPECT_TRUE(truth.contains(k)) << k;
  ASSERT_EQ(truth.at("per_day").size(), 2u);
  for (const char* k : {"date", "offsets_nT", "sensitivities", "nonorthogonality_deg"}) {
    EXPECT_TRUE(truth.at("per_day")[0].contains(k)) << k;
  }
  std::map<std::string, std::map<std::string, int>> c = truth.at("fault_counts").get<decltype(c)>();
  auto count = [&](const std::string& t, const std::string& a) { return c.count(t) && c[t].count(a) ? c[t][a] : 0; };

  // The independent checker: every packet valid except the injected NaN payloads;
  // skipped octets only where packets were corrupted; duplicates as injected.
  const std::string checker = std::string(FGMCAL_SHARED_DATA_DIR) + "/../tools/icd_check.py";
  const auto [cst, cout] = run("python3 " + checker + " --json " + (dir / "telemetry").string() + "/*.bin");
  const json chk = json::parse(cout.substr(cout.find('{')));
  int nan = 0, corrupt = 0, dups = 0;
  for (const auto& [type, per] : c)
    for (const auto& [apid, n] : per) {
      if (type == "nan") nan += n;
      if (type == "corrupt") corrupt += n;
      if (type == "duplicate") dups += n;
    }
  ASSERT_GT(corrupt, 0);
  EXPECT_EQ(chk.at("invalid").size(), nan > 0 ? 1u : 0u) << chk.dump();
  if (nan > 0) {
    EXPECT_EQ(chk.at("invalid").at("non_finite").get<int>(), nan);
  }
  EXPECT_GT(chk.at("skipped_bytes").get<int>(), 0);
  EXPECT_LE(chk.at("skipped_bytes").get<int>(), corrupt * 66);  // at most one packet's octets per corruption
  EXPECT_EQ(chk.at("duplicates").get<int>(), dups);

  // fgmcal inspect: the same counts, per APID, against the truth.
  const auto [ist, iout] = run(bin + " inspect --json " + (dir / "telemetry").string());
  ASSERT_EQ(ist, 0) << iout;
  const json insp = json::parse(iout);
  for (const auto& [name, a] : insp.at("apids").items()) {
    EXPECT_EQ(a.at("gaps").get<int>(), count("gap", name) + count("corrupt", name)) << name;
    EXPECT_EQ(a.at("duplicates").get<int>(), count("duplicate", name)) << name;
    // Valid packets: what the checker counts as valid minus the duplicates we drop.
    const int checker_valid = chk.at("apids").at(name).at("valid").get<int>();
    EXPECT_EQ(a.at("valid").get<int>(), checker_valid - count("duplicate", name)) << name;
    EXPECT_EQ(a.at("first_utc").get<std::string>(), "2023-11-20T00:00:00.000Z");
    EXPECT_EQ(a.at("last_utc").get<std::string>(), "2023-11-21T23:59:59.000Z");
  }
  EXPECT_EQ(insp.at("rejected").at("crc").get<int>(), corrupt);
  EXPECT_EQ(insp.at("rejected").at("non_finite").get<int>(), nan);
  EXPECT_EQ(insp.at("bytes").get<std::uint64_t>(), chk.at("bytes").get<std::uint64_t>());
}

// Progress: one log line a day on stderr when it is not a terminal, nothing with --quiet;
// stdout stays the output. (On a terminal, a bar: the next test.)
std::string progress_command(const std::string& out) {
  return std::string(FGMCAL_BIN_DIR) + "/fgmcal simulate --start 2023-11-20 --days 3 --rate 0.05 --out " + out;
}

TEST(CliSimulate, ProgressIsLogLinesOffATerminalAndQuietSilencesIt) {
  const std::string out = (std::filesystem::temp_directory_path() / "fgmcal-test-progress-log").string();
  const std::string cmd = progress_command(out);
  const auto logged = fgmcal::test::run_command("(" + cmd + " 2>&1 >/dev/null)", false);
  ASSERT_EQ(logged.status, 0) << logged.out;
  std::size_t lines = 0;
  for (std::size_t at = 0; (at = logged.out.find("event=progress command=simulate", at)) != std::string::npos; ++at) ++lines;
  EXPECT_EQ(lines, 3u) << logged.out;
  EXPECT_NE(logged.out.find("done=3/3 days step=\"2023-11-22\""), std::string::npos) << logged.out;
  std::istringstream lines_of(logged.out);
  for (std::string l; std::getline(lines_of, l);) EXPECT_LE(l.size(), 100u) << l;
  const auto quiet = fgmcal::test::run_command("(" + cmd + " --quiet 2>&1 >/dev/null)", false);
  EXPECT_EQ(quiet.status, 0);
  EXPECT_EQ(quiet.out, "");
  std::filesystem::remove_all(out);
}

// On a terminal the progress is a bar redrawn in place, with the time left, and no log
// lines. util-linux `script` (bsdutils, essential in Debian) gives the command a
// pseudo-terminal; where none can be made (a chroot or container without /dev/pts) the
// bar cannot be seen and the test says so.
TEST(CliSimulate, ProgressIsABarOnATerminal) {
  if (const std::string why = fgmcal::test::pty_unavailable(); !why.empty()) {
    GTEST_SKIP() << why << ": the progress bar a person sees on a terminal cannot be checked without one";
  }
  ASSERT_EQ(fgmcal::test::run_command("command -v script", false).status, 0)
      << "util-linux `script` is missing (Debian's bsdutils): it gives the command its terminal";
  const std::string out = (std::filesystem::temp_directory_path() / "fgmcal-test-progress-bar").string();
  const auto tty = fgmcal::test::run_command("script -qec '" + progress_command(out) + " >/dev/null' /dev/null", false);
  EXPECT_EQ(tty.status, 0) << tty.out;
  EXPECT_NE(tty.out.find("\rsimulate [##############################] 3/3 days"), std::string::npos) << tty.out;
  EXPECT_NE(tty.out.find(" left "), std::string::npos) << "the bar shows the time left";
  EXPECT_EQ(tty.out.find("event=progress"), std::string::npos) << "no log lines on a terminal";
  std::filesystem::remove_all(out);
}

// Every subcommand's --help ends with an example of itself from the project folder (and the
// dashboard's too); the examples were run by hand after the main job (README).
TEST(CliHelp, EverySubcommandHasAnExampleOfItself) {
  const std::string bin = std::string(FGMCAL_BIN_DIR) + "/fgmcal";
  const auto top = fgmcal::test::run_command(bin + " --help", false);
  ASSERT_EQ(top.status, 0);
  const auto at = top.out.find("Subcommands:");
  ASSERT_NE(at, std::string::npos);
  std::istringstream in(top.out.substr(at));
  std::string line;
  std::getline(in, line);
  // Every help in at most 100 columns (descriptions wrapped beside their column).
  auto narrow = [](const std::string& what, const std::string& text) {
    std::istringstream lines(text);
    for (std::string l; std::getline(lines, l);) EXPECT_LE(l.size(), 100u) << what << ": " << l;
  };
  narrow("fgmcal --help", top.out);
  std::size_t n = 0;
  while (std::getline(in, line)) {
    // A subcommand's line starts its name at the third column; wrapped descriptions are indented.
    if (line.size() < 3 || line[0] != ' ' || line[1] != ' ' || line[2] == ' ') continue;
    std::istringstream w(line);
    std::string sub;
    if (!(w >> sub)) continue;
    const auto h = fgmcal::test::run_command(bin + " " + sub + " --help", false);
    EXPECT_EQ(h.status, 0) << sub;
    narrow(sub + " --help", h.out);
    const auto ex = h.out.find("Example: ");
    ASSERT_NE(ex, std::string::npos) << sub << ":\n" << h.out;
    EXPECT_NE(h.out.find("build/bin/fgmcal " + sub + " ", ex), std::string::npos) << sub << ":\n" << h.out;
    ++n;
  }
  EXPECT_GE(n, 17u);
  narrow("store rebuild --help", fgmcal::test::run_command(bin + " store rebuild --help", false).out);
  for (const char* svc : {"ingest", "scalar", "euler", "products", "web"})
    narrow(std::string("fgmcal-") + svc + " --help",
           fgmcal::test::run_command(std::string(FGMCAL_BIN_DIR) + "/fgmcal-" + svc + " --help", false).out);
  const auto web = fgmcal::test::run_command(std::string(FGMCAL_BIN_DIR) + "/fgmcal-web --help", false);
  EXPECT_NE(web.out.find("Example: build/bin/fgmcal-web --db "), std::string::npos) << web.out;
}
