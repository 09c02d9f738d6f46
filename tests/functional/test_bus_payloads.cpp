// The typed payloads of the bus: every topic's struct round-trips through
// JSON and through a real message; decoding is strict (missing, mistyped and
// unknown fields are errors naming the topic and key); docs/architecture.md
// lists the topics exactly as the structs describe them.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "fgmcal/bus/bus.hpp"

using namespace fgmcal::bus;
using nlohmann::json;

namespace {

template <class T>
void round_trip(const T& p) {
  const json j = to_json(p);
  const T back = from_json<T>(j);
  EXPECT_EQ(to_json(back), j) << T::topic;
  // Through the framing as well: publish() puts exactly these fields under T::topic.
  Message m;
  m.topic = T::topic;
  const std::string s = j.dump();
  m.payload.assign(s.begin(), s.end());
  auto frames = encode(m);
  const auto d = decode(frames);
  ASSERT_TRUE(d);
  EXPECT_EQ(to_json(d->template as<T>()), j) << T::topic;
}

}  // namespace

TEST(BusPayloads, EveryTopicRoundTrips) {
  round_trip(DayComplete{"2023-11-20"});
  round_trip(LateData{"2023-11-21"});
  round_trip(IndicesUpdated{"/data/indices/kp.txt", "kp", 248, 2});
  round_trip(ScalarDone{"2023-11-20", true});
  round_trip(EulerDone{"2023-11-20T00:00:00Z", "2023-11-21T00:00:00Z", false});
  round_trip(CurveDone{"euler", "2023-11-20", "2023-12-20", 513, true});
  round_trip(ProductDone{"2023-11-20", "/products/MSS1A_FGM_CAL_2023-11-20.csv", 12});
  round_trip(Heartbeat{"scalar", "up"});
  // The values survive, not only the shape.
  const auto e = from_json<EulerDone>(to_json(EulerDone{"a", "b", true}));
  EXPECT_EQ(e.start_utc, "a");
  EXPECT_EQ(e.end_utc, "b");
  EXPECT_TRUE(e.usable);
}

TEST(BusPayloads, DecodingIsStrictAndNamesTheKey) {
  auto message_of = [](auto f) {
    try {
      f();
    } catch (const PayloadError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message_of([] { (void)from_json<ScalarDone>(json{{"date", "2023-11-20"}}); }),
            "scalar.done: field 'usable' is missing");
  EXPECT_EQ(message_of([] { (void)from_json<ScalarDone>(json{{"date", "2023-11-20"}, {"usable", 1}}); }),
            "scalar.done: field 'usable' has the wrong type");
  EXPECT_EQ(message_of([] { (void)from_json<DayComplete>(json{{"date", "2023-11-20"}, {"end_utc", "x"}}); }),
            "day.complete: unknown field 'end_utc'");
  EXPECT_EQ(message_of([] { (void)from_json<IndicesUpdated>(json{{"path", "p"}, {"format", "kp"}, {"values", -1}, {"problems", 0}}); }),
            "indices.updated: field 'values' has the wrong type");
  EXPECT_EQ(message_of([] { (void)from_json<Heartbeat>(json::array()); }), "hb: payload is not a JSON object");
  Message m;
  m.topic = topic::scalar_done;
  const std::string s = "{not json";
  m.payload.assign(s.begin(), s.end());
  EXPECT_NE(message_of([&] { (void)m.as<ScalarDone>(); }).find("scalar.done: payload is not JSON"), std::string::npos);
  EXPECT_EQ(message_of([&] { (void)m.as<DayComplete>(); }), "message of topic 'scalar.done' read as 'day.complete'");
}

TEST(BusPayloads, ArchitectureDocListsEveryTopicFromTheStructs) {
  std::ifstream in(std::string(FGMCAL_SOURCE_DIR) + "/docs/architecture.md");
  ASSERT_TRUE(in);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string doc = ss.str();
  const std::string table = topics_markdown();
  EXPECT_NE(doc.find(table), std::string::npos) << "docs/architecture.md must hold the topic table; it is now:\n" << table;
  // Every topic constant is in the table.
  for (const char* t : {topic::packets, topic::raw, topic::day_complete, topic::late_data, topic::indices, topic::scalar_done,
                        topic::euler_done, topic::curve_done, topic::product_done, topic::heartbeat}) {
    EXPECT_NE(table.find(std::string("| `") + t + "` |"), std::string::npos) << t;
  }
}
