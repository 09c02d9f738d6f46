// dataset::load_archive, the services' reader of the ingest archive, against dataset::load
// (the full stream reader) on an archive written as ingest writes it: one simulated day
// with the default faults, passed through the stream reader and re-encoded.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "../support/sim.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/telemetry/packets.hpp"
#include "fgmcal/telemetry/reader.hpp"

using namespace fgmcal;

namespace {

template <class S>
bool same(const std::vector<S>& a, const std::vector<S>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(S)) == 0);
}

void write(const std::filesystem::path& p, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

}  // namespace

TEST(ArchiveLoad, EqualsTheStreamReaderOnAnIngestArchive) {
  const auto dir = test::run_sim("archive-load", 1, 1.0, 41, {{"swarm", {{"enabled", false}}}});
  // The archive: every packet the stream reader accepts (duplicates, corrupt and
  // implausible packets of the simulated faults removed), encoded again, in its order.
  std::vector<std::uint8_t> archive, one;
  telemetry::PacketReader reader({}, [&](const telemetry::Packet& p) {
    one.clear();
    telemetry::encode(p, one);
    archive.insert(archive.end(), one.begin(), one.end());
  });
  telemetry::read_paths({(dir / "telemetry").string()}, reader);
  ASSERT_GT(reader.stats().rejected.total(), 0u) << "the simulated day should carry faults";
  const auto path = dir / "MSS1A_20231120.bin";
  // An append in progress at the end: the first 30 octets of a packet.
  std::vector<std::uint8_t> with_tail = archive;
  with_tail.insert(with_tail.end(), archive.begin(), archive.begin() + 30);
  write(path, with_tail);

  const dataset::Dataset full = dataset::load({path.string()});
  const dataset::Dataset fast = dataset::load_archive({path.string()});
  EXPECT_GT(fast.fgm.size(), 80000u);
  EXPECT_TRUE(same(full.fgm, fast.fgm));
  EXPECT_TRUE(same(full.cdsm, fast.cdsm));
  EXPECT_TRUE(same(full.asc, fast.asc));
  EXPECT_TRUE(same(full.gps, fast.gps));
  EXPECT_TRUE(same(full.vfm, fast.vfm));
  EXPECT_TRUE(same(full.hk, fast.hk));
  EXPECT_EQ(full.status_invalid, fast.status_invalid);

  // A damaged octet inside: an error that names the file and the packet's octet.
  std::vector<std::uint8_t> damaged = archive;
  const std::size_t at = 1000 * 50;  // well inside the file
  // The start of the packet holding `at`: walk the packets from the start.
  std::size_t start = 0;
  while (true) {
    const std::size_t len = static_cast<std::size_t>((damaged[start + 4] << 8) | damaged[start + 5]) + 7;
    if (start + len > at) break;
    start += len;
  }
  damaged[at] ^= 0x5A;
  write(path, damaged);
  try {
    (void)dataset::load_archive({path.string()});
    FAIL() << "a damaged archive was read";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path.string()), std::string::npos) << m;
    EXPECT_NE(m.find("octet " + std::to_string(start)), std::string::npos) << m;
  }
  EXPECT_THROW((void)dataset::load_archive({(dir / "missing.bin").string()}), std::runtime_error);
  std::filesystem::remove_all(dir);
}
