// Live input on disk (see live_input.hpp).
#include "fgmcal/pipeline/live_input.hpp"

#include <filesystem>
#include <span>

#include "fgmcal/core/files.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/telemetry/packets.hpp"

namespace fgmcal::pipeline {
namespace fs = std::filesystem;

namespace {
// The whole packets (and octets that cannot start one) at the start of `b`: what follows is the
// start of a packet whose end has not arrived.
struct Prefix {
  std::size_t octets = 0, junk = 0;  // junk: octets of the prefix that are no packet
};
Prefix whole_prefix(std::span<const std::uint8_t> b) {
  telemetry::Packet p;
  Prefix out;
  while (out.octets < b.size()) {
    const auto r = telemetry::decode(b.subspan(out.octets), p);
    if (r.status == telemetry::DecodeStatus::ok) {
      out.octets += r.octets;
    } else if (r.status == telemetry::DecodeStatus::truncated) {
      return out;  // a header whose packet goes on past the end
    } else {
      ++out.octets;  // not a packet here: the reader resynchronises over it
      ++out.junk;
    }
  }
  return out;
}
}  // namespace

LiveInput::LiveInput(const config::Config& c) : cfg_(c) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(cfg_.paths.spool, ec))
    if (e.is_regular_file() && is_segment(e.path().filename().string())) on_disk_ += e.file_size();
}

bool LiveInput::is_segment(const std::string& name) {
  return name.rfind("live-", 0) == 0 && name.size() > 9 && name.substr(name.size() - 4) == ".bin";
}

bool LiveInput::is_open(const std::string& name) const {
  for (const auto& [peer, s] : streams_)
    if (s.name == name) return true;
  return false;
}

std::string LiveInput::new_segment_name() {
  // UTC time to the millisecond, then a sequence: names sort in the order segments were opened.
  std::string t = time::now_utc();  // YYYY-MM-DDTHH:MM:SS.sssZ
  std::erase_if(t, [](char ch) { return ch == '-' || ch == ':'; });
  for (;;) {
    char seq[16];
    std::snprintf(seq, sizeof seq, "%06u", sequence_++ % 1000000u);
    const std::string name = "live-" + t + "-" + seq + ".bin";
    std::error_code ec;
    if (!fs::exists(fs::path(cfg_.paths.spool) / name, ec)) return name;
  }
}

void LiveInput::append(Stream& s, const std::uint8_t* data, std::size_t n) {
  if (n == 0) return;
  if (s.name.empty()) {
    s.name = new_segment_name();
    s.size = 0;
    s.opened = Clock::now();
  }
  files::append_durable((fs::path(cfg_.paths.spool) / s.name).string(), data, n);
  s.size += n;
  on_disk_ += n;
}

std::string LiveInput::take(const std::string& peer, const std::uint8_t* data, std::size_t n) {
  Stream& s = streams_[peer];
  std::vector<std::uint8_t> joined;
  std::span<const std::uint8_t> all(data, n);
  if (!s.carry.empty()) {
    joined = s.carry;
    joined.insert(joined.end(), data, data + n);
    all = joined;
  }
  const Prefix whole = whole_prefix(all);
  // Octets that are no packet cost the peer's budget; packets never do.
  if (whole.junk > 0) {
    const auto now = Clock::now();
    const double rate = static_cast<double>(cfg_.ingest.live_peer_junk_octets_per_s);
    auto [b, fresh] = buckets_.try_emplace(peer, Bucket{2.0 * rate, now});
    if (!fresh) {
      b->second.tokens = std::min(2.0 * rate, b->second.tokens + rate * std::chrono::duration<double>(now - b->second.at).count());
      b->second.at = now;
    }
    if (b->second.tokens < static_cast<double>(whole.junk)) return "live_rate";
    b->second.tokens -= static_cast<double>(whole.junk);
  }
  append(s, all.data(), whole.octets);
  s.carry.assign(all.begin() + static_cast<std::ptrdiff_t>(whole.octets), all.end());
  if (s.carry.empty()) {
    s.carried = {};
  } else if (whole.octets > 0 || s.carried == Clock::time_point{}) {
    s.carried = Clock::now();  // waiting for the rest of a packet since
  }
  return "";
}

void LiveInput::rotate_due() {
  const auto now = Clock::now();
  const auto age = std::chrono::duration<double>(cfg_.ingest.live_rotate_s);
  // A carry is written as it is only when its peer has been silent for a while although ingest
  // was receiving: while receiving pauses at the disk bound, the rest of the packet waits in the
  // queue, and writing the carry would cut a good packet in two.
  if (full()) paused_at_ = now;
  const auto wait = std::max<Clock::duration>(std::chrono::duration_cast<Clock::duration>(age), std::chrono::seconds(30));
  for (auto it = streams_.begin(); it != streams_.end();) {
    Stream& s = it->second;
    if (!s.carry.empty() && now - std::max(s.carried, paused_at_) > wait) {  // the rest of the packet never came
      append(s, s.carry.data(), s.carry.size());
      s.carry.clear();
      s.carried = {};
    }
    if (!s.name.empty() && (now - s.opened > age || s.size >= cfg_.ingest.live_rotate_octets)) s.name.clear();
    // A peer silent for a while: its stream is forgotten (its bucket too, refilled by then).
    if (s.name.empty() && s.carry.empty()) {
      buckets_.erase(it->first);
      it = streams_.erase(it);
    } else {
      ++it;
    }
  }
}

}  // namespace fgmcal::pipeline
