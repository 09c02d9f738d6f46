// The pipeline configuration: the shipped file, defaults, strict keys, values.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "fgmcal/config/config.hpp"

using namespace fgmcal::config;
using nlohmann::json;

namespace {
std::string error_of(const json& j) {
  try {
    Config::from_json(j);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Config, ShippedFileIsValidAndEqualsTheDefaults) {
  const Config c = Config::read(std::string(FGMCAL_SOURCE_DIR) + "/config/mss1a.json");
  EXPECT_EQ(c.to_json(), Config{}.to_json());
  EXPECT_EQ(c.hash(), Config{}.hash());
  EXPECT_EQ(Config::from_json(c.to_json()).to_json(), c.to_json());
}

TEST(Config, UnknownKeysAndBadValuesNameTheKey) {
  EXPECT_NE(error_of({{"endpoints", {{"ingset", "tcp://127.0.0.1:1"}}}}).find("'endpoints.ingset'"), std::string::npos);
  EXPECT_NE(error_of({{"extra", 1}}).find("'extra'"), std::string::npos);
  EXPECT_NE(error_of({{"endpoints", {{"ingest", "http://x"}}}}).find("endpoints.ingest"), std::string::npos);
  EXPECT_NE(error_of({{"euler", {{"selection", "dayside"}}}}).find("euler.selection"), std::string::npos);
  EXPECT_NE(error_of({{"ingest", {{"poll_ms", "fast"}}}}).find("wrong type"), std::string::npos);
  EXPECT_NE(error_of({{"logging", {{"level", "loud"}}}}).find("logging.level"), std::string::npos);
  EXPECT_EQ(error_of({{"euler", {{"segment_days", 3.0}}}}), "");
}

// Values that once were taken and then broke a service: each is refused, naming the key.
TEST(Config, ValuesOutOfRangeOrOfTheWrongKindAreRefused) {
  EXPECT_NE(error_of({{"scalar", {{"min_pairs", -1}}}}).find("'scalar.min_pairs' has the wrong type"), std::string::npos);
  EXPECT_NE(error_of({{"ingest", {{"poll_ms", true}}}}).find("'ingest.poll_ms' has the wrong type"), std::string::npos);
  EXPECT_NE(error_of({{"ingest", {{"poll_ms", 2.5}}}}).find("'ingest.poll_ms' has the wrong type"), std::string::npos);
  EXPECT_NE(error_of({{"scalar", {{"time_shift", 1}}}}).find("'scalar.time_shift' has the wrong type"), std::string::npos);
  EXPECT_NE(error_of({{"euler", {{"segment_days", 1e-300}}}}).find("'euler.segment_days' must be in [0.0416667, 366]"),
            std::string::npos);
  EXPECT_NE(error_of({{"ingest", {{"reorder_window_s", 1e300}}}}).find("'ingest.reorder_window_s' must be in [0, 3600]"),
            std::string::npos);
  EXPECT_NE(error_of({{"ingest", {{"poll_ms", 5000}}}}).find("'ingest.poll_ms' must be in [1, 1000]"), std::string::npos);
  EXPECT_NE(error_of({{"euler", {{"geometry_cache_days", -1}}}}).find("'euler.geometry_cache_days' must be in [0, 100000]"),
            std::string::npos);
  EXPECT_NE(error_of({{"products", {{"settle_s", -1.0}}}}).find("'products.settle_s' must be in [0, 3600]"),
            std::string::npos);
  // The curves are one linear solve each (no thread count since): an old key is named as unknown.
  EXPECT_NE(error_of({{"calibration", {{"threads", 0}}}}).find("key 'calibration.threads'"), std::string::npos);
  EXPECT_NE(error_of({{"ingest", {{"mission_start", "2023-13-01"}}}}).find("'ingest.mission_start'"), std::string::npos);
  EXPECT_NE(error_of({{"ingest", {{"mission_end", "2020-01-01"}}}}).find("'ingest.mission_end' must be after"), std::string::npos);
  // Sockets stay on this host.
  EXPECT_NE(error_of({{"endpoints", {{"input", "tcp://0.0.0.0:5600"}}}}).find("'endpoints.input'"), std::string::npos);
  EXPECT_NE(error_of({{"endpoints", {{"ingest", "tcp://192.0.2.7:5601"}}}}).find("not on this host"), std::string::npos);
  EXPECT_EQ(error_of({{"endpoints", {{"ingest", "tcp://127.0.0.1:5601"}}}}), "");
  // ZeroMQ's tcp://SOURCE;DESTINATION form: a loopback source does not make 0.0.0.0 local
  // (the attack that bound every interface without keys).
  const std::string both = error_of({{"endpoints", {{"input", "tcp://127.0.0.1:5699;0.0.0.0:5600"}}}});
  EXPECT_NE(both.find("'endpoints.input'"), std::string::npos) << both;
  EXPECT_NE(both.find("not on this host"), std::string::npos) << both;
  EXPECT_NE(error_of({{"endpoints", {{"ingest", "tcp://0.0.0.0:5699;127.0.0.1:5601"}}}}).find("not on this host"),
            std::string::npos);
  EXPECT_EQ(error_of({{"endpoints", {{"ingest", "tcp://127.0.0.2;127.0.0.1:5601"}}}}), "");
  // A host name passes for local and then fails at bind ("No such device"): refused here, naming the key.
  const std::string name = error_of({{"endpoints", {{"input", "tcp://localhost:5600"}}}});
  EXPECT_NE(name.find("'endpoints.input'"), std::string::npos) << name;
  EXPECT_NE(name.find("names the host 'localhost'"), std::string::npos) << name;
  EXPECT_EQ(error_of({{"endpoints", {{"ingest", "tcp://[::1]:5601"}}}}), "");
  EXPECT_NE(error_of({{"endpoints", {{"ingest", "tcp://127.0.0.1"}}}}).find("no ':PORT'"), std::string::npos);
  EXPECT_NE(error_of({{"endpoints", {{"ingest", "tcp://*:5601"}}}}).find("not on this host"), std::string::npos);
}

// A key given twice: nlohmann keeps the last, a person reading the file sees the first.
// Refused, naming the file and the key's path.
TEST(Config, ADuplicateKeyIsAnErrorNamingIt) {
  namespace fs = std::filesystem;
  const fs::path f = fs::temp_directory_path() / ("fgmcal-test-dup-" + std::to_string(::getpid()) + ".json");
  std::ofstream(f) << R"({"ingest": {"poll_ms": 50, "day_grace_s": 10, "poll_ms": 5}})";
  try {
    Config::read(f.string());
    ADD_FAILURE() << "a duplicate key was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(f.string() + ": the key 'ingest.poll_ms' is given twice"), std::string::npos)
        << e.what();
  }
  std::ofstream(f) << R"({"ingest": {"poll_ms": 50}, "ingest": {"day_grace_s": 10}})";
  EXPECT_THROW(Config::read(f.string()), ConfigError);
  // The same key in two objects is no duplicate.
  std::ofstream(f) << R"({"ingest": {"poll_ms": 50}, "endpoints": {"heartbeat_s": 2}})";
  EXPECT_NO_THROW(Config::read(f.string()));
  fs::remove(f);
}

TEST(Config, RelativePathsResolveAgainstAFolder) {
  const Config c = Config{}.resolved("/srv/fgmcal");
  EXPECT_EQ(c.paths.database, "/srv/fgmcal/fgmcal.db");
  EXPECT_EQ(c.paths.spool, "/srv/fgmcal/spool");
  EXPECT_NE(c.hash(), Config{}.hash());
}
