// The ingest service's archive index of a day (DayIndex) against a std::map doing the same
// bookkeeping: streams in order, out of order, with duplicates, conflicts and undone batches,
// and an index read back from an archive file.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <unistd.h>

#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/telemetry/packets.hpp"

namespace {

using fgmcal::pipeline::DayIndex;
using Verdict = DayIndex::Verdict;

// The truth: every key ever committed with its content.
struct Truth {
  std::map<std::uint64_t, std::uint32_t> m;
  Verdict insert(std::uint64_t k, std::uint32_t c) {
    const auto [it, fresh] = m.emplace(k, c);
    return fresh ? Verdict::fresh : (it->second == c ? Verdict::duplicate : Verdict::conflict);
  }
};

std::uint64_t key(int apid_index, std::uint32_t second, std::uint16_t fine = 0) {
  return (static_cast<std::uint64_t>(apid_index) << 48) | (static_cast<std::uint64_t>(second) << 16) | fine;
}

TEST(DayIndex, AgreesWithAMapOnMixedStreams) {
  for (std::uint32_t seed : {1u, 2u, 3u, 4u, 5u}) {
    std::mt19937 rng(seed);
    DayIndex idx;
    Truth truth;
    // Six APIDs at 1 Hz, interleaved; a fraction shuffled within a few hundred packets,
    // repeated (same content: duplicate) or altered (other content: conflict).
    std::vector<std::pair<std::uint64_t, std::uint32_t>> stream;
    for (std::uint32_t s = 0; s < 8000; ++s)
      for (int a = 0; a < 6; ++a) stream.emplace_back(key(a, 1000 + s), static_cast<std::uint32_t>(s * 7 + a));
    for (std::size_t i = 0; i + 300 < stream.size(); i += 997) std::shuffle(stream.begin() + i, stream.begin() + i + 300, rng);
    std::uniform_int_distribution<std::size_t> pick(0, stream.size() - 1);
    for (int r = 0; r < 1500; ++r) {
      auto p = stream[pick(rng)];
      if (r % 3 == 0) p.second ^= 1u;  // a conflict
      stream.insert(stream.begin() + static_cast<std::ptrdiff_t>(pick(rng)), p);
    }
    // Batches of 5000; every fourth is undone (as a failed commit is) and sent again.
    for (std::size_t b0 = 0; b0 < stream.size(); b0 += 5000) {
      const std::size_t b1 = std::min(stream.size(), b0 + 5000);
      const bool undo = (b0 / 5000) % 4 == 1;
      for (int pass = 0; pass < (undo ? 2 : 1); ++pass) {
        Truth t = truth;
        std::vector<std::uint64_t> inserted;
        for (std::size_t i = b0; i < b1; ++i) {
          const auto [k, c] = stream[i];
          const Verdict want = t.insert(k, c), got = idx.insert(k, c);
          ASSERT_EQ(static_cast<int>(got), static_cast<int>(want)) << "seed " << seed << " packet " << i;
          if (got == Verdict::fresh) inserted.push_back(k);
        }
        if (undo && pass == 0) {
          for (auto u = inserted.rbegin(); u != inserted.rend(); ++u) idx.erase(*u);  // newest first, as ingest does
          continue;
        }
        truth = t;
        idx.compact();
      }
    }
    // Every key the truth holds is known, with its content.
    for (const auto& [k, c] : truth.m) {
      ASSERT_EQ(idx.insert(k, c), Verdict::duplicate) << "seed " << seed;
      ASSERT_EQ(idx.insert(k, c ^ 2u), Verdict::conflict) << "seed " << seed;
    }
  }
}

TEST(DayIndex, ReadBackFromAnArchive) {
  // Three FGM packets written out of time order: read back, each is a duplicate of itself.
  namespace tm = fgmcal::telemetry;
  const auto dir = std::filesystem::temp_directory_path() / ("fgmcal_day_index_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = (dir / "archive.bin").string();
  std::vector<std::uint8_t> bytes;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keys;
  for (std::uint32_t s : {5000u, 4000u, 6000u}) {
    tm::Packet p;
    p.apid = tm::Apid::fgm;
    p.time = {s, 0};
    p.payload = tm::FgmPayload{{1.0 * s, 2.0, 3.0}, 20.0f, 21.0f, tm::kStatusValid};
    std::vector<std::uint8_t> one;
    tm::encode(p, one);
    keys.emplace_back(tm::packet_key(p.apid, p.time), tm::payload_hash(one));
    bytes.insert(bytes.end(), one.begin(), one.end());
  }
  {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  }
  DayIndex idx;
  idx.load(path, bytes.size());
  for (const auto& [k, c] : keys) {
    EXPECT_EQ(idx.insert(k, c), Verdict::duplicate);
    EXPECT_EQ(idx.insert(k, c + 1), Verdict::conflict);
  }
  EXPECT_EQ(idx.insert(keys[0].first + 1, 7u), Verdict::fresh);  // 1/65536 s later: another packet
  std::filesystem::remove_all(dir);
}

}  // namespace
