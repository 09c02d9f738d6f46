// The pipeline configuration: the shipped file, defaults, strict keys, values.
#include <gtest/gtest.h>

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

TEST(Config, RelativePathsResolveAgainstAFolder) {
  const Config c = Config{}.resolved("/srv/fgmcal");
  EXPECT_EQ(c.paths.database, "/srv/fgmcal/fgmcal.db");
  EXPECT_EQ(c.paths.spool, "/srv/fgmcal/spool");
  EXPECT_NE(c.hash(), Config{}.hash());
}
