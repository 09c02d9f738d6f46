// Packet encoding/decoding (ICD §3) and the streaming reader's fault handling.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <tuple>

#include <unistd.h>

#include "fgmcal/telemetry/packets.hpp"
#include "fgmcal/telemetry/reader.hpp"

using namespace fgmcal::telemetry;
using fgmcal::time::Cuc;

namespace {

Packet make(Apid a, std::uint16_t seq, std::uint32_t coarse, std::uint16_t fine = 0) {
  Packet p;
  p.apid = a;
  p.sequence_count = seq;
  p.time = {coarse, fine};
  switch (a) {
    case Apid::fgm: p.payload = FgmPayload{{1000.5 + seq, -2000.25, 30000.125}, 21.5f, 19.25f, 0x8001}; break;
    case Apid::cdsm: p.payload = CdsmPayload{36000.0 + seq, 1}; break;
    case Apid::asc: p.payload = AscPayload{{0.5, -0.5, 0.5, -0.5}, 1}; break;
    case Apid::gps: p.payload = GpsPayload{{6.8e6, 1.0e5, -2.0e5}, {10.0, 7600.0, -3.5}, 1}; break;
    case Apid::vfm: p.payload = VfmPayload{{1.0, 2.0, 3.0}, 1}; break;
    case Apid::hk: p.payload = HkPayload{3.5f, -1.25f, {0.5f, -0.25f, 2.0f}, 0x0003}; break;
  }
  return p;
}

std::vector<std::uint8_t> stream(const std::vector<Packet>& ps) {
  std::vector<std::uint8_t> b;
  for (const auto& p : ps) encode(p, b);
  return b;
}

struct Collected {
  std::vector<Packet> packets;
  PacketReader reader;
  explicit Collected(ReaderOptions o = {}) : reader(o, [this](const Packet& p) { packets.push_back(p); }) {}
  void run(const std::vector<std::uint8_t>& bytes, std::size_t chunk = 4096) {
    for (std::size_t i = 0; i < bytes.size(); i += chunk) {
      reader.feed(std::span(bytes.data() + i, std::min(chunk, bytes.size() - i)), "test.bin");
    }
    reader.end_source();
    reader.flush();
  }
};

}  // namespace

TEST(Crc, CheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(crc16_ccitt_false(std::span(reinterpret_cast<const std::uint8_t*>(s), 9)), 0x29B1);
}

TEST(Crc, MatchesBitwiseDefinitionForAllLengths) {
  // CRC-16/CCITT-FALSE bit by bit (poly 0x1021, init 0xFFFF, MSB first), against the table-driven one.
  auto bitwise = [](const std::vector<std::uint8_t>& d) {
    std::uint16_t c = 0xFFFF;
    for (std::uint8_t b : d) {
      c ^= static_cast<std::uint16_t>(b << 8);
      for (int k = 0; k < 8; ++k) c = (c & 0x8000) ? static_cast<std::uint16_t>((c << 1) ^ 0x1021) : static_cast<std::uint16_t>(c << 1);
    }
    return c;
  };
  std::mt19937 rng(3);
  for (std::size_t len = 0; len < 80; ++len) {
    std::vector<std::uint8_t> d(len);
    for (auto& b : d) b = static_cast<std::uint8_t>(rng());
    EXPECT_EQ(crc16_ccitt_false(d), bitwise(d)) << "length " << len;
  }
}

TEST(Packets, LayoutOfAnFgmPacketByHand) {
  const auto b = encode(make(Apid::fgm, 5, 0x01020304, 0x0506));
  ASSERT_EQ(b.size(), 14u + 34u + 2u);
  EXPECT_EQ(b[0], 0x09);  // version 0, type 0, sec. header 1, APID 0x110 high bits
  EXPECT_EQ(b[1], 0x10);
  EXPECT_EQ(b[2], 0xC0);  // sequence flags 0b11, count 5
  EXPECT_EQ(b[3], 0x05);
  EXPECT_EQ((b[4] << 8) | b[5], static_cast<int>(b.size()) - 7);
  EXPECT_EQ(b[6], 0x01);
  EXPECT_EQ(b[9], 0x04);
  EXPECT_EQ(b[10], 0x05);
  EXPECT_EQ(b[11], 0x06);
  EXPECT_EQ(b[12], 1);
  EXPECT_EQ(b[13], 0);
  double f1;
  std::uint8_t be[8];
  for (int i = 0; i < 8; ++i) be[i] = b[14 + 7 - i];  // big-endian → host (little-endian)
  std::memcpy(&f1, be, 8);
  EXPECT_EQ(f1, 1005.5);
  EXPECT_EQ((b[46] << 8) | b[47], 0x8001);  // status preserved, all bits
}

TEST(Packets, RoundTripEveryApid) {
  for (Apid a : kAllApids) {
    const Packet p = make(a, 16383, 2000000000u, 65535);
    const auto b = encode(p);
    EXPECT_EQ(b.size(), packet_octets(a));
    Packet q;
    const DecodeResult r = decode(b, q);
    ASSERT_EQ(r.status, DecodeStatus::ok) << apid_name(a);
    EXPECT_EQ(q.apid, a);
    EXPECT_EQ(q.sequence_count, 16383);
    EXPECT_EQ(q.time, p.time);
    EXPECT_EQ(encode(q), b) << apid_name(a);  // every field came back bit for bit
  }
}

TEST(Packets, RejectsByReason) {
  auto b = encode(make(Apid::cdsm, 1, 100));
  Packet q;
  auto bad_crc = b;
  bad_crc[20] ^= 0x40;
  EXPECT_EQ(decode(bad_crc, q).status, DecodeStatus::crc);
  EXPECT_EQ(decode(std::span(b.data(), b.size() - 1), q).status, DecodeStatus::truncated);
  auto fix_crc = [](std::vector<std::uint8_t>& v) {
    const std::uint16_t c = crc16_ccitt_false(std::span(v.data(), v.size() - 2));
    v[v.size() - 2] = static_cast<std::uint8_t>(c >> 8);
    v[v.size() - 1] = static_cast<std::uint8_t>(c);
  };
  auto version = b;
  version[12] = 2;
  fix_crc(version);
  EXPECT_EQ(decode(version, q).status, DecodeStatus::version);
  auto apid = b;
  apid[1] = 0x55;  // APID 0x155
  fix_crc(apid);
  EXPECT_EQ(decode(apid, q).status, DecodeStatus::apid);
  auto length = b;  // a CDSM header claiming one more octet
  length.insert(length.end() - 2, 0);
  length[5] += 1;
  fix_crc(length);
  EXPECT_EQ(decode(length, q).status, DecodeStatus::length);
}

TEST(Reader, CleanStreamInTimeOrderAcrossChunkSizes) {
  std::vector<Packet> ps;
  for (std::uint16_t i = 0; i < 200; ++i)
    for (Apid a : kAllApids) ps.push_back(make(a, i, 1000 + i));
  const auto bytes = stream(ps);
  for (std::size_t chunk : {1u, 7u, 66u, 1000u, 1u << 20}) {
    Collected c;
    c.run(bytes, chunk);
    ASSERT_EQ(c.packets.size(), ps.size()) << "chunk " << chunk;
    for (Apid a : kAllApids) {
      EXPECT_EQ(c.reader.stats().of(a).valid, 200u);
      EXPECT_EQ(c.reader.stats().of(a).gaps, 0u);
    }
    EXPECT_EQ(c.reader.stats().rejected.total(), 0u);
    EXPECT_EQ(c.reader.stats().bytes, bytes.size());
  }
}

TEST(Reader, CorruptTruncatedDuplicatedReorderedCountsAreExact) {
  std::vector<Packet> ps;
  for (std::uint16_t i = 0; i < 100; ++i) {
    ps.push_back(make(Apid::fgm, i, 5000 + i));
    ps.push_back(make(Apid::cdsm, i, 5000 + i));
  }
  std::swap(ps[40], ps[42]);       // FGM 20 and 21 swapped: re-ordered within the window
  ps.insert(ps.begin() + 61, ps[60]);  // a duplicate of FGM 30
  std::vector<std::uint8_t> bytes;
  for (std::size_t k = 0; k < ps.size(); ++k) {
    auto b = encode(ps[k]);
    if (k == 10) b[30] ^= 0xFF;            // payload corruption: FGM 5 lost
    if (k == 92) b[1] ^= 0x01;             // header corruption (APID bits) of CDSM 45
    bytes.insert(bytes.end(), b.begin(), b.end());
    if (k == 150) bytes.insert(bytes.end(), {0xDE, 0xAD, 0xBE});  // junk between packets
  }
  auto last = encode(make(Apid::cdsm, 100, 5100));
  bytes.insert(bytes.end(), last.begin(), last.begin() + 20);  // truncated at the end
  Collected c;
  c.run(bytes, 333);
  const auto& s = c.reader.stats();
  EXPECT_EQ(s.rejected.crc, 3u);  // two corrupt packets and one junk stretch
  EXPECT_EQ(s.rejected.truncated, 1u);
  EXPECT_EQ(s.of(Apid::fgm).valid, 99u);
  EXPECT_EQ(s.of(Apid::cdsm).valid, 99u);
  EXPECT_EQ(s.of(Apid::fgm).duplicates, 1u);
  EXPECT_EQ(s.of(Apid::fgm).gaps, 1u);   // the lost FGM 5
  EXPECT_EQ(s.of(Apid::fgm).missing_packets, 1u);
  EXPECT_EQ(s.of(Apid::cdsm).gaps, 1u);  // the lost CDSM 45
  // Delivered in time order per APID.
  std::uint32_t prev = 0;
  for (const auto& p : c.packets) {
    if (p.apid != Apid::fgm) continue;
    EXPECT_GT(p.time.coarse, prev);
    prev = p.time.coarse;
  }
}

TEST(Reader, NonFiniteIsCountedNotDelivered) {
  std::vector<Packet> ps;
  for (std::uint16_t i = 0; i < 10; ++i) ps.push_back(make(Apid::fgm, i, 100 + i));
  std::get<FgmPayload>(ps[4].payload).f_raw_nT[1] = std::numeric_limits<double>::quiet_NaN();
  std::get<FgmPayload>(ps[6].payload).t_sensor_degC = std::numeric_limits<float>::infinity();
  Collected c;
  c.run(stream(ps));
  EXPECT_EQ(c.packets.size(), 8u);
  EXPECT_EQ(c.reader.stats().rejected.non_finite, 2u);
  EXPECT_EQ(c.reader.stats().of(Apid::fgm).gaps, 0u);  // the sequence itself is complete
}

TEST(Reader, LatePacketBeyondTheWindowIsStillDelivered) {
  std::vector<Packet> ps;
  for (std::uint16_t i = 0; i < 50; ++i) ps.push_back(make(Apid::gps, i, 100 + i));
  std::rotate(ps.begin() + 10, ps.begin() + 11, ps.begin() + 40);  // GPS 10 arrives 29 s late
  ReaderOptions o;
  o.reorder_window_s = 5.0;
  Collected c(o);
  c.run(stream(ps));
  EXPECT_EQ(c.packets.size(), 50u);
  EXPECT_EQ(c.reader.stats().of(Apid::gps).late, 1u);
  EXPECT_EQ(c.reader.stats().of(Apid::gps).duplicates, 0u);
}

TEST(Reader, SequenceWrapAndTimeGap) {
  std::vector<Packet> ps;
  for (int i = 0; i < 20; ++i) ps.push_back(make(Apid::hk, static_cast<std::uint16_t>((16380 + i) % 16384), 100 + i));
  ps.push_back(make(Apid::hk, static_cast<std::uint16_t>((16380 + 20) % 16384), 100 + 20 + 600));  // 10 min silence
  Collected c;
  c.run(stream(ps));
  EXPECT_EQ(c.reader.stats().of(Apid::hk).gaps, 1u);
  EXPECT_EQ(c.reader.stats().of(Apid::hk).missing_packets, 0u);
  ASSERT_EQ(c.reader.stats().gaps.size(), 1u);
  EXPECT_DOUBLE_EQ(c.reader.stats().gaps[0].before.seconds_after(c.reader.stats().gaps[0].after), 601.0);
}

namespace {
// n packets of the six APIDs in turn, then `hits` random octets overwritten (seeded).
std::vector<std::uint8_t> damaged_stream(std::uint16_t n, int hits, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<Packet> ps;
  for (std::uint16_t i = 0; i < n; ++i) ps.push_back(make(kAllApids[i % 6], static_cast<std::uint16_t>(i / 6), 10000 + i / 6));
  auto bytes = stream(ps);
  std::uniform_int_distribution<std::size_t> pos(0, bytes.size() - 1);
  for (int k = 0; k < hits; ++k) bytes[pos(rng)] = static_cast<std::uint8_t>(rng());
  return bytes;
}
}  // namespace

TEST(Reader, RandomCorruptionNeverCrashesAndKeepsGoodPackets) {
  const auto bytes = damaged_stream(2000, 300, 77);
  Collected c;
  c.run(bytes, 1000);
  // ≤ 300 packets damaged; every delivered packet is one that was sent.
  EXPECT_GE(c.packets.size(), 2000u - 300u);
  for (const auto& p : c.packets) EXPECT_GE(p.time.coarse, 10000u);
}

// ---- exactly once, plausible time, bounded work (regressions) ---------------------------------------

namespace {
constexpr std::uint32_t kT0 = 2'078'000'000u;  // 2023-11-05, TAI seconds since 1958
std::vector<Packet> fgm_series(std::size_t n, std::uint32_t t0 = kT0) {
  std::vector<Packet> v;
  for (std::size_t i = 0; i < n; ++i) v.push_back(make(Apid::fgm, static_cast<std::uint16_t>(i % 16384), t0 + static_cast<std::uint32_t>(i)));
  return v;
}
}  // namespace

TEST(Reader, TheSameFileDeliveredTwiceIsTakenOnce) {
  const auto once = stream(fgm_series(10000));
  Collected c;
  for (int k = 0; k < 2; ++k) {
    c.reader.feed(std::span(once.data(), once.size()), k == 0 ? "pass.bin" : "pass-resent.bin");
    c.reader.end_source();
  }
  c.reader.flush();
  EXPECT_EQ(c.packets.size(), 10000u);
  EXPECT_EQ(c.reader.stats().of(Apid::fgm).valid, 10000u);
  EXPECT_EQ(c.reader.stats().of(Apid::fgm).duplicates, 10000u);
  EXPECT_EQ(c.reader.stats().of(Apid::fgm).conflicts, 0u);
}

TEST(Reader, SameTimeTagOtherPayloadIsAConflictNotADuplicate) {
  auto ps = fgm_series(100);
  Packet other = ps[50];
  std::get<FgmPayload>(other.payload).f_raw_nT[0] += 1.0;
  ps.push_back(other);
  std::vector<RejectEvent> events;
  std::vector<Packet> got;
  PacketReader r({}, [&](const Packet& p) { got.push_back(p); }, [&](const RejectEvent& e) { events.push_back(e); });
  const auto b = stream(ps);
  r.feed(std::span(b.data(), b.size()), "x");
  r.flush();
  EXPECT_EQ(got.size(), 100u);
  EXPECT_EQ(r.stats().of(Apid::fgm).conflicts, 1u);
  EXPECT_EQ(r.stats().of(Apid::fgm).duplicates, 0u);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_TRUE(events[0].conflict);
  // The first one stands: the delivered packet is the original.
  EXPECT_EQ(std::get<FgmPayload>(got[50].payload).f_raw_nT[0], std::get<FgmPayload>(ps[50].payload).f_raw_nT[0]);
}

TEST(Reader, AnImplausibleTimeTagIsRejectedAndMovesNothing) {
  for (std::uint32_t bad : {kT0 + 70u * 365u * 86400u, 1000u}) {  // 2094, and 1958
    auto ps = fgm_series(200);
    ps.insert(ps.begin() + 100, make(Apid::cdsm, 7, bad));
    ps.insert(ps.begin() + 2, make(Apid::asc, 8, bad));  // among the first packets too
    Collected c;
    c.run(stream(ps));
    EXPECT_EQ(c.reader.stats().rejected.time, 2u) << bad;
    EXPECT_EQ(c.packets.size(), 200u) << bad;
    for (const auto& p : c.packets) EXPECT_NE(p.time.coarse, bad);
    EXPECT_EQ(c.reader.stats().of(Apid::fgm).last->seconds_since_1958(), kT0 + 199.0);
  }
}

TEST(Reader, MissionWindowBoundsTheTimeTags) {
  ReaderOptions o;
  o.mission_start_tai = kT0 + 50.0;
  o.mission_end_tai = kT0 + 150.0;
  Collected c(o);
  c.run(stream(fgm_series(200)));
  EXPECT_EQ(c.packets.size(), 100u);
  EXPECT_EQ(c.reader.stats().rejected.time, 100u);
}

TEST(Reader, ARealJumpInTimeAfterAnOutageLosesNothing) {
  auto ps = fgm_series(100);
  const auto later = fgm_series(100, kT0 + 3u * 86400u);  // three days of silence, then the stream resumes
  ps.insert(ps.end(), later.begin(), later.end());
  Collected c;
  c.run(stream(ps));
  EXPECT_EQ(c.packets.size(), 200u);
  EXPECT_EQ(c.reader.stats().rejected.time, 0u);
}

TEST(Reader, DescendingTimeTagsAreAllDeliveredInOrderOfRelease) {
  auto ps = fgm_series(80000);
  std::reverse(ps.begin(), ps.end());
  Collected c;
  c.run(stream(ps), 1 << 16);
  ASSERT_EQ(c.packets.size(), 80000u);
  EXPECT_EQ(c.reader.stats().of(Apid::fgm).duplicates, 0u);
  // Within the 5 s window the first packets come out in order; the rest arrive too late to re-order.
  EXPECT_GT(c.reader.stats().of(Apid::fgm).late, 79000u);
}

TEST(Reader, OptionsOutOfRangeAreRefused) {
  ReaderOptions o;
  o.reorder_window_s = 1e300;
  EXPECT_THROW(PacketReader{o}, std::invalid_argument);
  o = {};
  o.max_time_jump_s = 0.0;
  EXPECT_THROW(PacketReader{o}, std::invalid_argument);
  o = {};
  o.mission_start_tai = 2e9;
  o.mission_end_tai = 1e9;
  EXPECT_THROW(PacketReader{o}, std::invalid_argument);
}

// The duplicate index over many of its blocks (4096 tags each): copies and altered copies of
// packets from anywhere in the last dedup_horizon_s are duplicates and conflicts, exactly;
// older ones than the horizon (pruned, with the pruning's minute of slack) are taken again.
TEST(Reader, DuplicatesAcrossTheWholeHorizonAndNoneBeyondIt) {
  constexpr int kN = 30000;
  const auto ps = fgm_series(kN);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> any(0, kN - 1), old(0, 20000), recent(kN - 3000, kN - 1);
  for (const double horizon : {86400.0, 3600.0}) {
    auto all = ps;
    std::size_t copies = 0, altered = 0, beyond = 0;
    std::vector<bool> used(kN, false);
    auto pick = [&](auto& dist) {
      int i;
      do i = dist(rng); while (used[i]);
      used[i] = true;
      return i;
    };
    for (int k = 0; k < 400; ++k) {
      const bool far = horizon < 86400.0 && k % 2 == 0;
      const int i = far ? pick(old) : pick(horizon < 86400.0 ? recent : any);
      Packet p = ps[i];
      if (far) {
        ++beyond;
      } else if (k % 3 == 0) {
        std::get<FgmPayload>(p.payload).f_raw_nT[1] += 0.5;
        ++altered;
      } else {
        ++copies;
      }
      all.push_back(p);
    }
    ReaderOptions o;
    o.dedup_horizon_s = horizon;
    Collected c(o);
    c.run(stream(all), 1 << 14);
    const auto& s = c.reader.stats().of(Apid::fgm);
    EXPECT_EQ(s.duplicates, copies) << horizon;
    EXPECT_EQ(s.conflicts, altered) << horizon;
    EXPECT_EQ(c.packets.size(), kN + beyond) << horizon;
    EXPECT_EQ(s.late, beyond) << horizon;
  }
}

// The duplicate index keeps a tag as an offset of 32 bits from its block's first tag: tags
// more than 2^32 ticks (65 536 s) apart go to separate blocks. Tags 0, 30 000, 60 000 and then
// 70 000 s (4.6e9 ticks after the first) and 70 001 s; then copies of the last three, another
// payload at 30 000 s and a new tag at 50 000 s, between the blocks, with its copy.
TEST(Reader, DuplicatesAreFoundAcrossTagsFarApartInTime) {
  constexpr std::uint32_t t0 = 2'100'000'000;
  std::vector<Packet> ps;
  std::uint16_t seq = 0;
  for (const std::uint32_t dt : {0u, 30000u, 60000u, 70000u, 70001u}) ps.push_back(make(Apid::fgm, seq++, t0 + dt));
  ps.push_back(ps[2]);
  ps.push_back(ps[3]);
  ps.push_back(ps[4]);
  Packet other = ps[1];
  std::get<FgmPayload>(other.payload).f_raw_nT[0] += 1.0;
  ps.push_back(other);
  ps.push_back(make(Apid::fgm, seq++, t0 + 50000));
  ps.push_back(ps.back());
  Collected c;
  c.run(stream(ps));
  const auto& s = c.reader.stats().of(Apid::fgm);
  EXPECT_EQ(s.duplicates, 4u);
  EXPECT_EQ(s.conflicts, 1u);
  EXPECT_EQ(s.late, 1u);  // the tag at 50 000 s, released after 60 000 s (70 000 s waits in the window)
  ASSERT_EQ(c.packets.size(), 6u);
  std::vector<std::uint32_t> got;
  for (const auto& p : c.packets) got.push_back(p.time.coarse - t0);
  EXPECT_EQ(got, (std::vector<std::uint32_t>{0, 30000, 60000, 50000, 70000, 70001}));
  EXPECT_EQ(s.first->whole_seconds(), t0);
  EXPECT_EQ(s.last->whole_seconds(), t0 + 70001);
}

// The reader scans fed octets in place and joins only what it held back with the next chunk:
// a damaged stream gives the same packets, counts and rejected offsets whatever the chunking
// (one whole chunk is the reference: nothing is ever held back there but the end).
TEST(Reader, ChunkingChangesNoPacketCountOrOffset) {
  auto bytes = damaged_stream(6000, 400, 78);
  bytes.erase(bytes.end() - 20, bytes.end());  // a cut packet at the end
  struct Run {
    std::vector<Packet> packets;
    std::vector<std::pair<std::uint64_t, DecodeStatus>> rejects;
    ReaderStats stats;
  };
  auto run = [&](std::size_t chunk) {
    Run r;
    PacketReader reader({}, [&](const Packet& p) { r.packets.push_back(p); },
                        [&](const RejectEvent& e) { r.rejects.emplace_back(e.offset, e.reason); });
    for (std::size_t i = 0; i < bytes.size(); i += chunk)
      reader.feed(std::span(bytes.data() + i, std::min(chunk, bytes.size() - i)), "damaged.bin");
    reader.end_source();
    reader.flush();
    r.stats = reader.stats();
    return r;
  };
  const Run whole = run(bytes.size());
  ASSERT_GT(whole.rejects.size(), 100u);
  ASSERT_GT(whole.packets.size(), 5000u);
  for (std::size_t chunk : {1u, 13u, 131u, 264u, 265u, 4096u, 65536u}) {
    const Run r = run(chunk);
    ASSERT_EQ(r.packets.size(), whole.packets.size()) << chunk;
    for (std::size_t i = 0; i < r.packets.size(); ++i) {
      EXPECT_EQ(encode(r.packets[i]), encode(whole.packets[i])) << chunk << " packet " << i;
    }
    EXPECT_EQ(r.rejects, whole.rejects) << chunk;
    EXPECT_EQ(r.stats.rejected.skipped_octets, whole.stats.rejected.skipped_octets) << chunk;
    EXPECT_EQ(r.stats.rejected.total(), whole.stats.rejected.total()) << chunk;
  }
}

// Reading files with the framing on a second thread (what dataset::load does) is the same
// reading: on damaged files, with a packet cut at a file's end, duplicates and conflicts
// across files, packets out of order and implausible time tags, the same packets, reject
// events (source, offset, reason) and counts in the same order as on one thread; and a file
// that cannot be opened stops both at the same point with the same message.
TEST(Reader, FramingOnASecondThreadChangesNothing) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("fgmcal-pipelined-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  auto write = [&](const std::string& name, const std::vector<std::uint8_t>& b) {
    std::ofstream(dir / name, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    return (dir / name).string();
  };
  // 1: ~2.4 MB (three chunks), damaged, its last packet cut.
  auto a = damaged_stream(60000, 3000, 5);
  {
    const auto tail = stream({make(Apid::gps, 1, 20001), make(Apid::gps, 2, 20002)});
    a.insert(a.end(), tail.begin(), tail.end() - 20);
  }
  // 2: junk, then the second half of file 1 again (duplicates), one packet altered (a conflict).
  std::vector<std::uint8_t> b(333, 0x5A);
  {
    std::vector<Packet> ps;
    for (std::uint16_t i = 30000; i < 60000; ++i) ps.push_back(make(kAllApids[i % 6], static_cast<std::uint16_t>(i / 6), 10000 + i / 6));
    std::get<FgmPayload>(ps[6].payload).f_raw_nT[1] += 1.0;
    const auto s = stream(ps);
    b.insert(b.end(), s.begin(), s.end());
  }
  // 3: later packets in descending order, and one time tag a year away.
  std::vector<Packet> late;
  for (std::uint32_t i = 0; i < 3000; ++i) late.push_back(make(Apid::cdsm, static_cast<std::uint16_t>(i), 30000 - i));
  late.insert(late.begin() + 1500, make(Apid::cdsm, 9999, 30000 + 365 * 86400));
  const std::vector<std::string> files = {write("1.bin", a), write("2.bin", b), write("3.bin", stream(late))};

  struct Run {
    std::vector<std::vector<std::uint8_t>> packets;
    std::vector<std::tuple<std::string, std::uint64_t, DecodeStatus, int, bool>> rejects;
    ReaderStats stats;
    int chunks = 0;
    std::string error;
  };
  auto run = [&](const std::vector<std::string>& fs_, bool pipelined) {
    Run r;
    PacketReader reader({}, [&](const Packet& p) { r.packets.push_back(encode(p)); },
                        [&](const RejectEvent& e) {
                          r.rejects.emplace_back(e.source, e.offset, e.reason, e.apid ? static_cast<int>(*e.apid) : -1, e.conflict);
                        });
    try {
      read_paths(fs_, reader, [&] { ++r.chunks; }, pipelined);
    } catch (const std::runtime_error& e) {
      r.error = e.what();
    }
    r.stats = reader.stats();
    return r;
  };
  auto same = [](const Run& x, const Run& y) {
    EXPECT_EQ(x.packets, y.packets);
    EXPECT_EQ(x.rejects, y.rejects);
    EXPECT_EQ(x.chunks, y.chunks);
    EXPECT_EQ(x.error, y.error);
    EXPECT_EQ(x.stats.bytes, y.stats.bytes);
    EXPECT_EQ(x.stats.rejected.skipped_octets, y.stats.rejected.skipped_octets);
    EXPECT_EQ(x.stats.rejected.by_reason(), y.stats.rejected.by_reason());
    EXPECT_EQ(x.stats.gaps.size(), y.stats.gaps.size());
    for (std::size_t k = 0; k < 6; ++k) {
      const ApidStats &p = x.stats.apids[k], &q = y.stats.apids[k];
      EXPECT_EQ(std::make_tuple(p.valid, p.duplicates, p.conflicts, p.gaps, p.missing_packets, p.late, p.status_invalid),
                std::make_tuple(q.valid, q.duplicates, q.conflicts, q.gaps, q.missing_packets, q.late, q.status_invalid))
          << k;
      EXPECT_EQ(p.first.has_value(), q.first.has_value()) << k;
      if (p.first && q.first) {
        EXPECT_TRUE(*p.first == *q.first && *p.last == *q.last) << k;
      }
    }
  };
  const Run one = run(files, false);
  // The case is what it says: every kind of event happened.
  ASSERT_GT(one.packets.size(), 50000u);
  ASSERT_GE(one.chunks, 4);
  const auto& s = one.stats;
  ASSERT_GT(s.rejected.crc, 100u);
  ASSERT_EQ(s.rejected.truncated, 1u);
  ASSERT_EQ(s.rejected.time, 1u);
  ASSERT_GT(s.of(Apid::fgm).duplicates, 1000u);
  ASSERT_EQ(s.of(Apid::fgm).conflicts, 1u);
  ASSERT_GT(s.of(Apid::cdsm).late, 0u);
  same(one, run(files, true));

  const std::vector<std::string> broken = {files[0], (dir / "missing.bin").string(), files[1]};
  const Run stopped = run(broken, false);
  ASSERT_NE(stopped.error.find("missing.bin"), std::string::npos);
  same(stopped, run(broken, true));
  fs::remove_all(dir);
}
