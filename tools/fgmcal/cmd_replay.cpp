// `fgmcal replay`: feeds a recorded telemetry stream into the pipeline's
// spool folder, in time order, at X times real time or as fast as possible.
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <thread>

#include "commands.hpp"
#include "progress.hpp"
#include "fgmcal/bus/bus.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/telemetry/reader.hpp"

#include <zmq_addon.hpp>

namespace fgmcal::cli {
namespace {
namespace fs = std::filesystem;

// The pace of a replay: the median of the last packets' time tags, never going back,
// so that one packet with an implausible time tag (dated 2094, or 1958) moves nothing.
class Pacer {
 public:
  /// Seconds of stream time since the start for a packet tagged t.
  double operator()(double t) {
    ring_[n_++ % ring_.size()] = t;
    std::array<double, 15> v{};
    const std::size_t k = std::min(n_, ring_.size());
    std::copy(ring_.begin(), ring_.begin() + static_cast<std::ptrdiff_t>(k), v.begin());
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k / 2), v.begin() + static_cast<std::ptrdiff_t>(k));
    if (n_ <= 5) first_ = v[k / 2];  // anchored on the median of the first few tags
    pace_ = std::max(pace_, v[k / 2] - first_);
    return pace_;
  }

 private:
  std::array<double, 15> ring_{};
  std::size_t n_ = 0;
  double first_ = 0.0, pace_ = 0.0;
};

struct ReplayArgs {
  std::vector<std::string> input;
  std::string spool, to;
  double speed = 0.0;
  bool max = false, quiet = false;
};

void run_replay(const ReplayArgs& a) {
  if (a.spool.empty() == a.to.empty()) throw std::invalid_argument("replay: give one of --spool DIR or --to ENDPOINT");
  if (!a.max && !(a.speed > 0.0)) throw std::invalid_argument("replay: give --speed X (> 0) or --max");
  const auto files = telemetry::expand_paths(a.input);
  std::uint64_t bytes = 0;
  ProgressBar bar("replay", "files", a.quiet);
  std::size_t files_done = 0;
  if (!a.to.empty()) {
    // To the ingest service's live input: PUSH blocks at the high-water mark, so nothing is dropped.
    zmq::context_t ctx;
    zmq::socket_t push(ctx, zmq::socket_type::push);
    push.set(zmq::sockopt::sndhwm, 1000);
    push.set(zmq::sockopt::linger, -1);  // deliver everything before closing
    push.connect(a.to);
    std::uint64_t seq = 0;
    for (const auto& f : files) {
      std::ifstream in(f, std::ios::binary);
      const std::vector<std::uint8_t> raw((std::istreambuf_iterator<char>(in)), {});
      const auto wall0 = std::chrono::steady_clock::now();
      Pacer pace;
      telemetry::Packet p;
      constexpr std::size_t chunk = 64 * 1024;
      for (std::size_t at = 0; at < raw.size(); at += chunk) {
        const std::size_t n = std::min(chunk, raw.size() - at);
        if (!a.max) {  // pace by the first packet that starts in the chunk
          for (std::size_t k = at; k < at + n; ++k) {
            if (telemetry::decode(std::span(raw.data() + k, raw.size() - k), p).status != telemetry::DecodeStatus::ok) continue;
            const double t = static_cast<double>(p.time.coarse) + p.time.fine / 65536.0;
            std::this_thread::sleep_until(wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                      std::chrono::duration<double>(pace(t) / a.speed)));
            break;
          }
        }
        bus::Message m;
        m.topic = bus::topic::raw;
        m.header = {"replay", ++seq, 0.0, time::now_utc()};
        m.payload.assign(raw.begin() + static_cast<std::ptrdiff_t>(at), raw.begin() + static_cast<std::ptrdiff_t>(at + n));
        auto frames = bus::encode(m);
        zmq::send_multipart(push, frames);
        bytes += n;
      }
      bar.update(++files_done, files.size(), fs::path(f).filename().string());
    }
    bar.finish();
    std::printf("replayed %zu file(s), %.1f MB to %s\n", files.size(), bytes / 1e6, a.to.c_str());
    return;
  }
  fs::create_directories(a.spool);
  for (const auto& f : files) {
    const fs::path dst = fs::path(a.spool) / fs::path(f).filename();
    if (a.max) {
      // As fast as the pipeline takes it: each file appears whole (dot name, then rename).
      std::string hidden = ".";
      hidden += fs::path(f).filename().string();
      fs::copy_file(f, fs::path(a.spool) / hidden, fs::copy_options::overwrite_existing);
      fs::rename(fs::path(a.spool) / hidden, dst);
      bytes += fs::file_size(dst);
      bar.update(++files_done, files.size(), dst.filename().string());
      continue;
    }
    // Paced: the recorded octets, faults and all, appear as their packets' time
    // tags come due (speed × real time); octets that are no packet go with the next one.
    std::ifstream in(f, std::ios::binary);
    const std::vector<std::uint8_t> raw((std::istreambuf_iterator<char>(in)), {});
    std::ofstream out(dst, std::ios::binary | std::ios::app);
    const auto wall0 = std::chrono::steady_clock::now();
    Pacer pace;
    std::size_t pos = 0, written = 0;
    telemetry::Packet p;
    while (pos < raw.size()) {
      const auto r = telemetry::decode(std::span(raw.data() + pos, raw.size() - pos), p);
      if (r.status != telemetry::DecodeStatus::ok) {
        ++pos;
        continue;
      }
      const double t = static_cast<double>(p.time.coarse) + p.time.fine / 65536.0;
      const auto due = wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                   std::chrono::duration<double>(pace(t) / a.speed));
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
    bar.update(++files_done, files.size(), dst.filename().string());
  }
  bar.finish();
  std::printf("replayed %zu file(s), %.1f MB into %s\n", files.size(), bytes / 1e6, a.spool.c_str());
}

}  // namespace

void register_replay(CLI::App& app) {
  auto a = std::make_shared<ReplayArgs>();
  CLI::App* sub = app.add_subcommand("replay", "Feed a recorded telemetry stream into a pipeline spool folder");
  sub->footer("Example: build/bin/fgmcal replay --input build/demo/telemetry --spool /tmp/spool --max");
  sub->add_option("--input", a->input, "Packet files or folders")->required();
  sub->add_option("--spool", a->spool, "The ingest service's spool folder");
  sub->add_option("--to", a->to, "The ingest service's live input endpoint (endpoints.input)");
  sub->add_option("--speed", a->speed, "Times real time");
  sub->add_flag("--max", a->max, "As fast as possible (whole files)");
  sub->callback([a] { run_replay(*a); });
}

}  // namespace fgmcal::cli
