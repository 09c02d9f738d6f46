// The bus: framing, version check, topic filtering, loss accounting, over
// inproc and an ephemeral loopback TCP port (waits bounded by time-outs).
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <thread>
#include <zmq_addon.hpp>

#include "fgmcal/bus/bus.hpp"
#include "fgmcal/bus/curve.hpp"

using namespace fgmcal::bus;
using namespace std::chrono_literals;

namespace {
// PUB/SUB joins asynchronously: publish heartbeats until the subscriber hears one (bounded).
bool handshake(Publisher& pub, Subscriber& sub) {
  for (int i = 0; i < 200; ++i) {
    pub.send_json(topic::heartbeat, {{"state", "up"}});
    if (auto m = sub.receive(10ms)) return true;
  }
  return false;
}
}  // namespace

TEST(Bus, FramesRoundTrip) {
  Message m;
  m.topic = topic::day_complete;
  m.header = {"ingest", 7, 2079129637.5, "2023-11-20T00:00:01.000Z"};
  const std::string p = R"({"date":"2023-11-20"})";
  m.payload.assign(p.begin(), p.end());
  auto f = encode(m);
  ASSERT_EQ(f.size(), 4u);
  EXPECT_EQ(f[0].to_string(), "day.complete");
  EXPECT_EQ(f[1].to_string(), "fgmcal-bus/1");
  const auto back = decode(f);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->topic, m.topic);
  EXPECT_EQ(back->header.sequence, 7u);
  EXPECT_DOUBLE_EQ(back->header.sample_time, 2079129637.5);
  EXPECT_EQ(back->json()["date"], "2023-11-20");
}

TEST(Bus, RejectsOtherVersionsAndMalformedHeaders) {
  Message m;
  m.topic = topic::heartbeat;
  auto f = encode(m);
  f[1] = zmq::message_t(std::string("fgmcal-bus/2"));
  std::string why;
  EXPECT_FALSE(decode(f, &why));
  EXPECT_NE(why.find("fgmcal-bus/2"), std::string::npos);
  auto g = encode(m);
  g[2] = zmq::message_t(std::string("{not json"));
  EXPECT_FALSE(decode(g, &why));
  EXPECT_NE(why.find("malformed header"), std::string::npos);
}

TEST(Bus, InprocTopicsFilterAndBadMessagesAreCounted) {
  zmq::context_t ctx;
  Publisher pub(ctx, "inproc://bus-test", "ingest");
  Subscriber sub(ctx, {"inproc://bus-test"}, {topic::heartbeat, "day."});
  ASSERT_TRUE(handshake(pub, sub));
  pub.send_json(topic::scalar_done, {{"date", "x"}});  // not subscribed
  pub.send_json(topic::day_complete, {{"date", "2023-11-20"}}, 123.0);
  auto m = sub.receive(1000ms);
  ASSERT_TRUE(m);
  EXPECT_EQ(m->topic, topic::day_complete);
  EXPECT_EQ(m->header.producer, "ingest");
  EXPECT_DOUBLE_EQ(m->header.sample_time, 123.0);
  // A foreign message on a subscribed topic: counted and skipped, the next one still arrives.
  zmq::socket_t raw(ctx, zmq::socket_type::pub);
  raw.bind("inproc://bus-test-raw");
  Subscriber sub2(ctx, {"inproc://bus-test-raw"}, {"day."});
  std::array<zmq::const_buffer, 2> bad{zmq::str_buffer("day.complete"), zmq::str_buffer("other/9")};
  bool got = false;
  for (int i = 0; i < 200 && !got; ++i) {
    zmq::send_multipart(raw, bad);
    Message ok;
    ok.topic = topic::late_data;
    ok.header.producer = "raw";
    ok.header.sequence = static_cast<std::uint64_t>(i + 1);
    auto frames = encode(ok);
    zmq::send_multipart(raw, frames);
    got = sub2.receive(10ms).has_value();
  }
  EXPECT_TRUE(got);
  EXPECT_GE(sub2.stats().rejected, 1u);
}

TEST(Bus, LoopbackTcpCarriesPacketPayloads) {
  zmq::context_t ctx;
  Publisher pub(ctx, "tcp://127.0.0.1:*", "ingest");  // an ephemeral loopback port
  Subscriber sub(ctx, {pub.endpoint()}, {topic::heartbeat, topic::packets});
  ASSERT_TRUE(handshake(pub, sub));
  std::vector<std::uint8_t> payload(5000);
  for (std::size_t i = 0; i < payload.size(); ++i) payload[i] = static_cast<std::uint8_t>(i * 7);
  for (int k = 0; k < 50; ++k) pub.send(topic::packets, payload, 1000.0 + k);
  int n = 0;
  while (n < 50) {
    auto m = sub.receive(2000ms);
    ASSERT_TRUE(m) << "timed out after " << n;
    if (m->topic != topic::packets) continue;
    EXPECT_EQ(m->payload, payload);
    ++n;
  }
  EXPECT_EQ(sub.stats().sequence_gaps, 0u);
}

// A key pair is never replaced by mistake: the second write of a name is refused, naming
// the file, and leaves the first pair as it was; overwrite (keygen --force) replaces it.
TEST(Bus, AKeyPairIsNotOverwrittenUnlessAsked) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("fgmcal-test-keys-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const auto first = fgmcal::bus::generate_key_pair();
  const auto [pub, sec] = fgmcal::bus::write_key_pair(dir.string(), "gs", first);
  try {
    fgmcal::bus::write_key_pair(dir.string(), "gs", fgmcal::bus::generate_key_pair());
    ADD_FAILURE() << "a second key pair of the same name was written";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(pub + ": exists"), std::string::npos) << e.what();
  }
  EXPECT_EQ(fgmcal::bus::read_key_pair(sec).secret_z85, first.secret_z85);
  const auto second = fgmcal::bus::generate_key_pair();
  fgmcal::bus::write_key_pair(dir.string(), "gs", second, true);
  EXPECT_EQ(fgmcal::bus::read_key_pair(sec).secret_z85, second.secret_z85);
  EXPECT_EQ(fgmcal::bus::read_public_key(pub), second.public_z85);
  fs::remove_all(dir);
}

// The bypass an attack found: a loopback source before ';' made tcp://127.0.0.1:5699;0.0.0.0:5600
// pass for local, and libzmq bound every interface without keys. The bus refuses it (and a
// name) without CURVE keys, before any socket is bound.
TEST(Bus, AnEndpointNotProvablyLocalIsRefusedWithoutKeys) {
  zmq::context_t ctx;
  for (const char* e : {"tcp://127.0.0.1:5699;0.0.0.0:5600", "tcp://0.0.0.0:5600", "tcp://*:5600", "tcp://lo:5600"}) {
    EXPECT_THROW(fgmcal::bus::Publisher(ctx, e, "test"), std::invalid_argument) << e;
  }
  EXPECT_NO_THROW(fgmcal::bus::Publisher(ctx, "tcp://127.0.0.2:5697;127.0.0.1:5698", "test"));
}
