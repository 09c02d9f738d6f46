// The authenticated bus across hosts: the pipeline in this network namespace,
// a ground-station sender and a monitoring subscriber each in a namespace of
// its own (ip netns, veth pairs; addresses inside those namespaces only),
// over CURVE-authenticated tcp. The keyed sender's telemetry is ingested and
// the keyed subscriber hears product.done; an unkeyed (or wrongly keyed)
// peer in a third namespace can neither push telemetry nor receive a topic.
// The peers are written against libzmq directly. Needs root.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <thread>

#include <nlohmann/json.hpp>

#include "../support/capability.hpp"
#include "../support/process.hpp"
#include "../support/services.hpp"
#include "../support/sim.hpp"
#include "fgmcal/bus/curve.hpp"
#include "fgmcal/store/store.hpp"

using fgmcal::test::run_command;
namespace fs = std::filesystem;
using namespace std::chrono_literals;

namespace {

const char* kNs[] = {"fgmcal-gs", "fgmcal-mon", "fgmcal-x"};  // ground station, monitoring, intruder

// Three namespaces, each joined to this one by a veth pair: 10.213.k.1 here, 10.213.k.2 there.
struct Namespaces {
  bool ok = true;
  std::string failed;  ///< the first command that failed, with its output
  Namespaces() {
    down();
    for (int k = 0; k < 3; ++k) {
      const std::string ns = kNs[k], here = "fgm" + std::to_string(k) + "h", there = "fgm" + std::to_string(k) + "t";
      const std::string net = "10.213." + std::to_string(k + 1) + ".";
      for (const std::string& c :
           {"ip netns add " + ns, "ip link add " + here + " type veth peer name " + there, "ip link set " + there + " netns " + ns,
            "ip addr add " + net + "1/30 dev " + here, "ip link set " + here + " up",
            "ip netns exec " + ns + " ip addr add " + net + "2/30 dev " + there,
            "ip netns exec " + ns + " ip link set " + there + " up", "ip netns exec " + ns + " ip link set lo up",
            "ip netns exec " + ns + " ip route add default via " + net + "1"}) {
        if (!ok) break;
        const auto r = run_command(c);
        if (r.status != 0) {
          ok = false;
          failed = c + ": " + r.out;
        }
      }
    }
  }
  ~Namespaces() { down(); }
  static void down() {
    for (const char* ns : kNs) run_command(std::string("ip netns del ") + ns + " 2>/dev/null");
    for (int k = 0; k < 3; ++k) run_command("ip link del fgm" + std::to_string(k) + "h 2>/dev/null");
  }
};

std::string peer() { return std::string(FGMCAL_BIN_DIR) + "/test-zmq-peer"; }
std::string in_ns(int k, const std::string& cmd) { return std::string("ip netns exec ") + kNs[k] + " " + cmd; }

}  // namespace

TEST(CurveAcrossNamespaces, OnlyAdmittedKeysPushTelemetryOrHearTopics) {
  // The other hosts are network namespaces: a machine that may not make them cannot show
  // the bus's authentication across hosts (skipped, saying why); one that may, must.
  if (const std::string why = fgmcal::test::netns_unavailable(); !why.empty()) {
    GTEST_SKIP() << why << ": the peers on other hosts are network namespaces";
  }
  ASSERT_EQ(run_command("command -v ip", false).status, 0)
      << "`ip` is missing (Debian's iproute2, installed by deploy/setup-debian.sh): it makes the namespaces";
  nlohmann::json sc;
  sc["swarm"] = {{"enabled", false}};
  const fs::path dir = fgmcal::test::run_sim("curve", 2, 0.2, 51, sc);
  const Namespaces nets;
  ASSERT_TRUE(nets.ok) << "this process may create network namespaces, but `ip netns`/`ip link` failed: " << nets.failed;

  // Keys: the pipeline's, the two admitted peers', and one nobody admitted.
  const fs::path keys = dir / "keys";
  std::map<std::string, fgmcal::bus::KeyPair> k;
  for (const char* name : {"pipeline", "ground-station", "monitor", "intruder"}) {
    ASSERT_EQ(run_command(fgmcal::test::fgmcal_bin() + " keygen " + keys.string() + " --name " + name).status, 0);
    k[name] = fgmcal::bus::read_key_pair((keys / (std::string(name) + ".key_secret")).string());
    EXPECT_EQ((fs::status(keys / (std::string(name) + ".key_secret")).permissions() & fs::perms::others_read), fs::perms::none);
  }
  // The pipeline: its live input on the ground station's link, its product notifications on the monitor's.
  const fs::path work = dir / "work", control = dir / "control";
  fs::create_directories(work / "spool");
  fs::create_directories(control);
  auto c = fgmcal::test::local_config(dir, work);
  c.endpoints.input = "tcp://10.213.1.1:5700";
  c.endpoints.products = "tcp://10.213.2.1:5704";
  c.security.key = (keys / "pipeline.key_secret").string();
  c.security.authorized_keys = {(keys / "ground-station.key").string(), (keys / "monitor.key").string()};
  c.ingest.idle_complete_s = 3.0;
  c.validate();
  const std::string cfg = (control / "config.json").string();
  std::ofstream(cfg) << c.to_json().dump(2);
  const std::string script = std::string(FGMCAL_SOURCE_DIR) + "/deploy/run-local.sh";
  ASSERT_EQ(run_command(script + " start " + cfg + " " + std::string(FGMCAL_BIN_DIR)).status, 0);
  std::this_thread::sleep_for(1s);

  const std::string server = k["pipeline"].public_z85;
  // Z85 has shell metacharacters (no single quote): each key is quoted.
  auto keyed = [&](const char* who) { return " '" + server + "' '" + k[who].public_z85 + "' '" + k[who].secret_z85 + "'"; };
  // Subscribers first: the monitor (admitted), and in the third namespace one without keys and one with a key nobody admitted.
  auto sub = [&](int ns, const std::string& keyargs) {
    return std::async(std::launch::async, [=] {
      const auto r = run_command(in_ns(ns, peer() + " sub tcp://10.213.2.1:5704 product.done 40" + keyargs));
      return r.out + " (exit " + std::to_string(r.status) + ")";
    });
  };
  auto monitor = sub(1, keyed("monitor"));
  auto bare = sub(2, "");
  auto wrong = sub(2, keyed("intruder"));
  std::this_thread::sleep_for(1s);
  // Telemetry: day 1 from the ground station (admitted); day 2 pushed by the intruder, with and without its key.
  const std::string day1 = (dir / "telemetry" / "MSS1A_TM_20231120.bin").string();
  const std::string day2 = (dir / "telemetry" / "MSS1A_TM_20231121.bin").string();
  EXPECT_EQ(run_command(in_ns(2, peer() + " push tcp://10.213.1.1:5700 " + day2)).status, 0);
  EXPECT_EQ(run_command(in_ns(2, peer() + " push tcp://10.213.1.1:5700 " + day2 + keyed("intruder"))).status, 0);
  EXPECT_EQ(run_command(in_ns(0, peer() + " push tcp://10.213.1.1:5700 " + day1 + keyed("ground-station"))).status, 0);

  const std::string m = monitor.get();
  run_command(script + " stop " + cfg);
  EXPECT_NE(m.find("received 1"), std::string::npos) << "the admitted monitor hears product.done: " << m;
  // The unadmitted subscribers ran as long (their 40 s, or until the monitor was done and the pipeline stopped).
  EXPECT_NE(bare.get().find("received 0"), std::string::npos);
  EXPECT_NE(wrong.get().find("received 0"), std::string::npos);
  // Only the ground station's day was ingested.
  fgmcal::store::Store s(c.paths.database, fgmcal::store::Store::Mode::read_only);
  const auto days = s.ingest_days();
  ASSERT_FALSE(days.empty());
  for (const auto& d : days) EXPECT_EQ(d.date, "2023-11-20");
  EXPECT_EQ(s.products().size(), 1u);
  // And counted for /metrics: the unkeyed pusher on ingest's input, the unkeyed subscriber on the
  // products service's publisher.
  const auto input = nlohmann::json::parse(s.cursor("ingest", "live_rejected").value_or("{}"));
  EXPECT_GE(input.value("curve_unauthenticated", 0), 1) << input;
  EXPECT_GE(std::stoi(s.cursor("products", "curve_unauthenticated").value_or("0")), 1);
  // Every refusal is logged by the services that bind on those links.
  std::ifstream log(control / "run" / "ingest.log");
  const std::string text((std::istreambuf_iterator<char>(log)), {});
  EXPECT_NE(text.find("event=curve_refused"), std::string::npos);
  // The peer without keys never reaches the ZAP handler: its failed handshakes are counted and logged too.
  // (libzmq reports a mechanism mismatch, or a handshake without detail when the peer hung up first.)
  EXPECT_NE(text.find("event=curve_unauthenticated service=ingest endpoint=tcp://10.213.1.1:5700 reason="), std::string::npos)
      << text.substr(0, 4000);
}
