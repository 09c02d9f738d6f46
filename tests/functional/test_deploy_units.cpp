// The systemd units of the four services and the dashboard carry the sandbox and resource
// bounds an always-on service needs (each key checked in each unit).
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <sstream>
#include <string>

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
                                            {"TasksMax", "64"}, {"StartLimitBurst", "10"}}) {
      ASSERT_TRUE(k.count(key)) << svc << " lacks " << key;
      EXPECT_EQ(k.at(key), value) << svc << " " << key;
    }
    ASSERT_TRUE(k.count("MemoryMax")) << svc;
    ASSERT_TRUE(k.count("StartLimitIntervalSec")) << svc;
  }
}
