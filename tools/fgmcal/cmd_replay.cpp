// `fgmcal replay`: feeds a recorded telemetry stream into the pipeline's
// spool folder, in time order, at X times real time or as fast as possible.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <thread>

#include "commands.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::cli {
namespace {
namespace fs = std::filesystem;

struct ReplayArgs {
  std::vector<std::string> input;
  std::string spool;
  double speed = 0.0;
  bool max = false;
};

void run_replay(const ReplayArgs& a) {
  if (a.spool.empty()) throw std::invalid_argument("replay: --spool DIR is required (the live socket input is not available yet)");
  if (!a.max && !(a.speed > 0.0)) throw std::invalid_argument("replay: give --speed X (> 0) or --max");
  fs::create_directories(a.spool);
  const auto files = telemetry::expand_paths(a.input);
  std::uint64_t bytes = 0;
  for (const auto& f : files) {
    const fs::path dst = fs::path(a.spool) / fs::path(f).filename();
    if (a.max) {
      // As fast as the pipeline takes it: each file appears whole (dot name, then rename).
      std::string hidden = ".";
      hidden += fs::path(f).filename().string();
      fs::copy_file(f, fs::path(a.spool) / hidden, fs::copy_options::overwrite_existing);
      fs::rename(fs::path(a.spool) / hidden, dst);
      bytes += fs::file_size(dst);
      continue;
    }
    // Paced: the recorded octets, faults and all, appear as their packets' time
    // tags come due (speed × real time); octets that are no packet go with the next one.
    std::ifstream in(f, std::ios::binary);
    const std::vector<std::uint8_t> raw((std::istreambuf_iterator<char>(in)), {});
    std::ofstream out(dst, std::ios::binary | std::ios::app);
    const auto wall0 = std::chrono::steady_clock::now();
    double t_first = -1.0;
    std::size_t pos = 0, written = 0;
    telemetry::Packet p;
    while (pos < raw.size()) {
      const auto r = telemetry::decode(std::span(raw.data() + pos, raw.size() - pos), p);
      if (r.status != telemetry::DecodeStatus::ok) {
        ++pos;
        continue;
      }
      const double t = static_cast<double>(p.time.coarse) + p.time.fine / 65536.0;
      if (t_first < 0.0) t_first = t;
      const auto due = wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                   std::chrono::duration<double>((t - t_first) / a.speed));
      if (std::chrono::steady_clock::now() < due && pos > written) {
        out.write(reinterpret_cast<const char*>(raw.data() + written), static_cast<std::streamsize>(pos - written));
        out.flush();
        written = pos;
        std::this_thread::sleep_until(due);
      }
      pos += r.octets;
    }
    out.write(reinterpret_cast<const char*>(raw.data() + written), static_cast<std::streamsize>(raw.size() - written));
    bytes += raw.size();
  }
  std::printf("replayed %zu file(s), %.1f MB into %s\n", files.size(), bytes / 1e6, a.spool.c_str());
}

}  // namespace

void register_replay(CLI::App& app) {
  auto a = std::make_shared<ReplayArgs>();
  CLI::App* sub = app.add_subcommand("replay", "Feed a recorded telemetry stream into a pipeline spool folder");
  sub->add_option("--input", a->input, "Packet files or folders")->required();
  sub->add_option("--spool", a->spool, "The ingest service's spool folder");
  sub->add_option("--speed", a->speed, "Times real time");
  sub->add_flag("--max", a->max, "As fast as possible (whole files)");
  sub->callback([a] { run_replay(*a); });
}

}  // namespace fgmcal::cli
