// The systemd units of the four services and the dashboard carry the sandbox and resource
// bounds an always-on service needs (each key checked in each unit); the alerting rules for
// the centre's Prometheus pass promtool's check and their own tests, each alert firing.
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "../support/process.hpp"

namespace {
std::map<std::string, std::string> keys_of(const std::string& path) {
  std::ifstream in(path);
  std::map<std::string, std::string> k;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line[0] == '[') continue;
    const auto eq = line.find('=');
    if (eq != std::string::npos) k[line.substr(0, eq)] = line.substr(eq + 1);
  }
  return k;
}
}  // namespace

TEST(DeployUnits, EveryServiceIsSandboxedAndBounded) {
  for (const char* svc : {"ingest", "scalar", "euler", "products", "web"}) {
    const auto k = keys_of(std::string(FGMCAL_SOURCE_DIR) + "/deploy/systemd/fgmcal-" + svc + ".service");
    ASSERT_FALSE(k.empty()) << svc;
    EXPECT_EQ(k.at("ExecStart").rfind(std::string("/usr/local/bin/fgmcal-") + svc + " --config ", 0), 0u) << svc;
    for (const auto& [key, value] :
         std::map<std::string, std::string>{{"UMask", "0027"}, {"CapabilityBoundingSet", ""}, {"LockPersonality", "true"},
                                            {"RestrictRealtime", "true"}, {"RestrictSUIDSGID", "true"},
                                            {"ProtectClock", "true"}, {"ProtectHostname", "true"},
                                            {"ProtectProc", "invisible"}, {"SystemCallArchitectures", "native"},
                                            {"IPAddressDeny", "any"}, {"IPAddressAllow", "localhost"},
                                            {"NoNewPrivileges", "true"}, {"ProtectSystem", "strict"},
                                            {"StartLimitBurst", "10"}}) {
      ASSERT_TRUE(k.count(key)) << svc << " lacks " << key;
      EXPECT_EQ(k.at(key), value) << svc << " " << key;
    }
    ASSERT_TRUE(k.count("MemoryMax")) << svc;
    ASSERT_TRUE(k.count("TasksMax")) << svc;
    EXPECT_LE(std::stoi(k.at("TasksMax")), 128) << svc;
    EXPECT_EQ(k.at("Group"), "fgmcal") << svc;
    if (std::string(svc) == "web") {
      // The dashboard: its own account, nothing writable (the attack found it able to write the database).
      EXPECT_EQ(k.at("User"), "fgmcal-web");
      EXPECT_FALSE(k.count("ReadWritePaths"));
      EXPECT_FALSE(k.count("StateDirectory")) << "StateDirectory would hand the services' folder to the dashboard's account";
      EXPECT_EQ(k.at("ReadOnlyPaths"), "/var/lib/fgmcal");
    } else {
      EXPECT_EQ(k.at("User"), "fgmcal") << svc;
    }
    ASSERT_TRUE(k.count("StartLimitIntervalSec")) << svc;
  }
}

// The documented drop-in for a remote CURVE feed admits one more address to the ingest service
// alone, within its [Service] section, and leaves the unit's deny-by-default in place.
TEST(DeployUnits, TheRemoteFeedDropInAddsOneAddressToIngestOnly) {
  const std::string path = std::string(FGMCAL_SOURCE_DIR) + "/deploy/systemd/fgmcal-ingest.service.d/remote-feed.conf.example";
  std::ifstream in(path);
  ASSERT_TRUE(in) << path;
  std::string line, section;
  std::map<std::string, std::string> k;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (line[0] == '[') {
      section = line;
      continue;
    }
    const auto eq = line.find('=');
    ASSERT_NE(eq, std::string::npos) << line;
    EXPECT_EQ(section, "[Service]") << line;
    k[line.substr(0, eq)] = line.substr(eq + 1);
  }
  ASSERT_TRUE(k.count("IPAddressAllow"));
  EXPECT_NE(k.at("IPAddressAllow"), "") << "an empty assignment would reset the unit's list";
  EXPECT_NE(k.at("IPAddressAllow"), "any");
  EXPECT_FALSE(k.count("IPAddressDeny")) << "the unit's IPAddressDeny=any stays";
  const auto unit = keys_of(std::string(FGMCAL_SOURCE_DIR) + "/deploy/systemd/fgmcal-ingest.service");
  EXPECT_EQ(unit.at("IPAddressDeny"), "any");
}

// deploy/prometheus/: the rules load (promtool check rules) and each alert fires on the series
// its test file gives, with its labels and text, and not before its `for` (promtool test rules;
// a wrong expression, threshold or annotation fails it).
TEST(DeployPrometheus, TheAlertingRulesCheckAndFireAsTheirTestsSay) {
  const std::string dir = std::string(FGMCAL_SOURCE_DIR) + "/deploy/prometheus/";
  const auto check = fgmcal::test::run_command("promtool check rules " + dir + "fgmcal-rules.yml");
  EXPECT_EQ(check.status, 0) << check.out;
  EXPECT_NE(check.out.find("SUCCESS: 7 rules found"), std::string::npos) << check.out;
  // promtool resolves rule_files against the test file's folder.
  const auto test = fgmcal::test::run_command("cd " + dir + " && promtool test rules fgmcal-rules.test.yml");
  EXPECT_EQ(test.status, 0) << test.out;
  for (const char* alert : {"FgmcalScrapeFailing", "FgmcalServiceDown", "FgmcalServiceSilent", "FgmcalBehindIngest",
                            "FgmcalProductsNotWritten", "FgmcalUnitsFailing", "FgmcalRejectRateHigh"}) {
    std::ifstream in(dir + "fgmcal-rules.test.yml");
    const std::string text((std::istreambuf_iterator<char>(in)), {});
    EXPECT_NE(text.find(std::string("alertname: ") + alert + "\n        exp_alerts:\n          - exp_labels"), std::string::npos)
        << alert << " is never tested firing";
  }
}
