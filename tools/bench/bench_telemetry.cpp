// Telemetry decoding and validation speed, one thread: a day of 1 Hz
// packets of all six APIDs (as the simulator writes it, or FILE... when
// given) through the streaming reader — CRC, header, length, version,
// non-finite checks, duplicate detection, re-ordering and gap accounting.
// Prints MB/s and packets/s.
//
// Usage: bench-telemetry [FILE...]
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include "fgmcal/telemetry/reader.hpp"

using namespace fgmcal::telemetry;

int main(int argc, char** argv) {
  std::vector<std::uint8_t> bytes;
  if (argc > 1) {
    for (int i = 1; i < argc; ++i) {
      std::ifstream in(argv[i], std::ios::binary);
      bytes.insert(bytes.end(), std::istreambuf_iterator<char>(in), {});
    }
  } else {
    std::mt19937 rng(1);
    std::normal_distribution<double> g(0.0, 1.0);
    std::array<std::uint16_t, 6> seq{};
    for (std::uint32_t s = 0; s < 86400; ++s) {
      const fgmcal::time::Cuc t{2079129637u + s, 0};
      auto add = [&](Apid a, Payload p) {
        Packet k;
        k.apid = a;
        k.sequence_count = seq[apid_index(a)]++ % kSequenceModulo;
        k.time = t;
        k.payload = std::move(p);
        encode(k, bytes);
      };
      add(Apid::fgm, FgmPayload{{20000 + g(rng), -3000 + g(rng), 35000 + g(rng)}, 20.5f, 24.0f, 1});
      add(Apid::cdsm, CdsmPayload{40000 + g(rng), 1});
      add(Apid::asc, AscPayload{{0.5, 0.5, -0.5, 0.5}, 1});
      add(Apid::gps, GpsPayload{{6.8e6, 1e5, 2e5}, {1.0, 7600.0, 3.0}, 1});
      add(Apid::vfm, VfmPayload{{1.0 + g(rng), 2.0, 3.0}, 1});
      add(Apid::hk, HkPayload{8.0f, 2.0f, {0.1f, 0.2f, 0.3f}, 1});
    }
  }
  double best = 1e30;
  std::uint64_t packets = 0;
  for (int rep = 0; rep < 5; ++rep) {
    std::uint64_t n = 0;
    PacketReader reader({}, [&](const Packet&) { ++n; });
    const auto t0 = std::chrono::steady_clock::now();
    constexpr std::size_t chunk = 1 << 20;
    for (std::size_t i = 0; i < bytes.size(); i += chunk) {
      reader.feed(std::span(bytes.data() + i, std::min(chunk, bytes.size() - i)), "bench");
    }
    reader.flush();
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    packets = n;
  }
  std::printf("telemetry decode + validation, one thread: %.1f MB in %.1f ms: %.0f MB/s, %.2f M packets/s (%llu packets)\n",
              bytes.size() / 1e6, best * 1e3, bytes.size() / 1e6 / best, packets / 1e6 / best,
              static_cast<unsigned long long>(packets));
  // From files (the given ones, or the day above written to a temporary file), as `dataset::load`
  // reads them: on the calling thread, and with the framing on a second thread.
  std::vector<std::string> files;
  std::string scratch;
  if (argc > 1) {
    files.assign(argv + 1, argv + argc);
  } else {
    scratch = (std::filesystem::temp_directory_path() / ("bench-telemetry-" + std::to_string(::getpid()) + ".bin")).string();
    std::ofstream(scratch, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()),
                                                  static_cast<std::streamsize>(bytes.size()));
    files.push_back(scratch);
  }
  for (const bool pipelined : {false, true}) {
    double t_best = 1e30;
    for (int rep = 0; rep < 5; ++rep) {
      std::uint64_t n = 0;
      PacketReader reader({}, [&](const Packet&) { ++n; });
      const auto t0 = std::chrono::steady_clock::now();
      read_paths(files, reader, {}, pipelined);
      t_best = std::min(t_best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::printf("from files, %s: %.1f ms: %.0f MB/s\n", pipelined ? "framing on a second thread" : "one thread",
                t_best * 1e3, bytes.size() / 1e6 / t_best);
  }
  if (!scratch.empty()) std::filesystem::remove(scratch);
  return 0;
}
