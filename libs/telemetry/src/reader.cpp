// The streaming packet reader: resynchronisation, duplicates, re-ordering,
// gaps and counts by reason (see reader.hpp).
#include "fgmcal/telemetry/reader.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace fgmcal::telemetry {
namespace {

constexpr std::size_t kMaxPacket = 14 + 50 + 2;  // the longest packet (GPS)

std::int64_t ticks_of(const time::Cuc& c) { return (static_cast<std::int64_t>(c.coarse) << 16) | c.fine; }

// True when a packet of a known APID with its exact length starts at p (header fields only).
bool plausible_header(const std::uint8_t* p, std::size_t avail) {
  if (avail < kPrimaryHeaderOctets) return false;
  const std::uint16_t w0 = static_cast<std::uint16_t>((p[0] << 8) | p[1]);
  const std::uint16_t w1 = static_cast<std::uint16_t>((p[2] << 8) | p[3]);
  const std::size_t total = static_cast<std::size_t>((p[4] << 8) | p[5]) + 7;
  if ((w0 & 0xF800) != 0x0800 || (w1 & 0xC000) != 0xC000) return false;
  const auto apid = apid_from_code(w0 & 0x7FF);
  return apid && total == packet_octets(*apid);
}

}  // namespace

PacketReader::PacketReader(ReaderOptions options, Sink sink, RejectSink on_reject)
    : opt_(options), sink_(std::move(sink)), on_reject_(std::move(on_reject)) {
  if (!(opt_.reorder_window_s >= 0.0)) throw std::invalid_argument("reorder_window_s must be ≥ 0");
  if (!(opt_.max_interval_s > 0.0)) throw std::invalid_argument("max_interval_s must be > 0");
}

void PacketReader::reject(DecodeStatus why, std::uint64_t offset, std::optional<Apid> apid) {
  switch (why) {
    case DecodeStatus::crc:
    case DecodeStatus::header: ++stats_.rejected.crc; break;
    case DecodeStatus::apid: ++stats_.rejected.apid; break;
    case DecodeStatus::length: ++stats_.rejected.length; break;
    case DecodeStatus::version: ++stats_.rejected.version; break;
    case DecodeStatus::truncated: ++stats_.rejected.truncated; break;
    case DecodeStatus::ok: ++stats_.rejected.non_finite; break;
  }
  if (on_reject_) on_reject_({source_, offset, why == DecodeStatus::header ? DecodeStatus::crc : why, apid});
}

void PacketReader::feed(std::span<const std::uint8_t> bytes, const std::string& source) {
  if (source != source_) {
    if (pos_ < buf_.size()) end_source();
    source_ = source;
    source_offset_ = 0;
    buf_.clear();
    pos_ = 0;
    in_junk_ = false;
  }
  stats_.bytes += bytes.size();
  // Drop consumed octets, then append.
  if (pos_ > 0) {
    buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(pos_));
    source_offset_ += pos_;
    pos_ = 0;
  }
  buf_.insert(buf_.end(), bytes.begin(), bytes.end());
  scan(false);
}

void PacketReader::end_source() {
  scan(true);
  buf_.clear();
  pos_ = 0;
  in_junk_ = false;
}

void PacketReader::scan(bool final) {
  Packet p;
  const std::uint8_t* data = buf_.data();
  const std::size_t n = buf_.size();
  while (pos_ < n) {
    const std::size_t avail = n - pos_;
    // Keep enough look-ahead to judge a corrupt packet by what follows it.
    if (!final && avail < 2 * kMaxPacket) break;
    const DecodeResult r = decode(std::span(data + pos_, avail), p);
    const std::uint64_t offset = source_offset_ + pos_;
    switch (r.status) {
      case DecodeStatus::ok:
        in_junk_ = false;
        pos_ += r.octets;
        accept(p);
        continue;
      case DecodeStatus::apid:
      case DecodeStatus::length:
      case DecodeStatus::version:
        // The CRC vouches for the octets: a real packet of a kind we must not guess at.
        in_junk_ = false;
        reject(r.status, offset, std::nullopt);
        pos_ += r.octets;
        continue;
      case DecodeStatus::truncated:
        if (plausible_header(data + pos_, avail)) {
          if (!final) return;  // wait for the rest of the packet
          if (!in_junk_) reject(DecodeStatus::truncated, offset, std::nullopt);
          stats_.rejected.skipped_octets += avail;
          pos_ = n;
          return;
        }
        if (final && avail < kPrimaryHeaderOctets) {  // a few octets left at the end of a source
          if (!in_junk_) reject(DecodeStatus::truncated, offset, std::nullopt);
          stats_.rejected.skipped_octets += avail;
          pos_ = n;
          return;
        }
        // A corrupt header claiming more octets than are here: junk, scan on.
        [[fallthrough]];
      case DecodeStatus::crc:
      case DecodeStatus::header: {
        // A packet with an intact header and a valid packet (or the end)
        // right after it: one corrupt packet, skipped whole.
        if (!in_junk_ && plausible_header(data + pos_, avail) && r.octets <= avail) {
          Packet next;
          const std::size_t after = pos_ + r.octets;
          const bool at_end = after == n;
          if (at_end || decode(std::span(data + after, n - after), next).status == DecodeStatus::ok) {
            reject(DecodeStatus::crc, offset, std::nullopt);
            stats_.rejected.skipped_octets += r.octets;
            pos_ = after;
            continue;
          }
        }
        if (!in_junk_) {
          reject(DecodeStatus::crc, offset, std::nullopt);
          in_junk_ = true;
        }
        ++stats_.rejected.skipped_octets;
        ++pos_;
        continue;
      }
    }
  }
}

void PacketReader::accept(const Packet& p) {
  const std::int64_t t = ticks_of(p.time);
  PerApid& a = per_[apid_index(p.apid)];
  ApidStats& s = stats_.apids[apid_index(p.apid)];
  // Duplicate of something still pending? (search from the back: arrivals are mostly in order)
  std::size_t i = a.pending.size();
  while (i > a.head && a.pending[i - 1].ticks > t) --i;
  if (i > a.head && a.pending[i - 1].ticks == t) {
    ++s.duplicates;
    return;
  }
  // Duplicate of something already released?
  if (a.last_released && t <= *a.last_released) {
    const std::size_t k = std::min<std::size_t>(a.recent_n, a.recent.size());
    for (std::size_t j = 0; j < k; ++j) {
      if (a.recent[j] == t) {
        ++s.duplicates;
        return;
      }
    }
  }
  a.pending.insert(a.pending.begin() + static_cast<std::ptrdiff_t>(i), Pending{t, p});
  newest_ticks_ = std::max(newest_ticks_, t);
  const auto window = static_cast<std::int64_t>(std::llround(opt_.reorder_window_s * 65536.0));
  release_older_than(newest_ticks_ - window);
}

void PacketReader::emit(std::size_t idx) {
  PerApid& a = per_[idx];
  ApidStats& s = stats_.apids[idx];
  const Pending& e = a.pending[a.head];
  const Packet& p = e.packet;
  if (a.last_released && e.ticks < *a.last_released) ++s.late;
  // Gaps: sequence count breaks and long time steps between consecutive CRC-valid packets.
  if (a.seq_started) {
    const std::uint16_t expected = static_cast<std::uint16_t>((a.last_seq + 1) % kSequenceModulo);
    const double dt = a.last_released ? static_cast<double>(e.ticks - *a.last_released) / 65536.0 : 0.0;
    if (p.sequence_count != expected || dt > opt_.max_interval_s) {
      const auto missing = static_cast<std::uint32_t>((p.sequence_count - expected + kSequenceModulo) % kSequenceModulo);
      ++s.gaps;
      s.missing_packets += missing;
      if (stats_.gaps.size() < opt_.max_gap_records) {
        stats_.gaps.push_back({p.apid, time::TaiTime::from_seconds(*a.last_released >> 16, (*a.last_released & 0xFFFF) / 65536.0),
                               time::TaiTime::from_cuc(p.time), missing});
      }
    }
  }
  a.seq_started = true;
  a.last_seq = p.sequence_count;
  if (!a.last_released || e.ticks > *a.last_released) a.last_released = e.ticks;
  a.recent[a.recent_n++ % a.recent.size()] = e.ticks;
  if (p.has_non_finite()) {
    reject(DecodeStatus::ok, 0, p.apid);
  } else {
    ++s.valid;
    if (!(p.status() & kStatusValid)) ++s.status_invalid;
    const time::TaiTime t = time::TaiTime::from_cuc(p.time);
    if (!s.first || t < *s.first) s.first = t;
    if (!s.last || t > *s.last) s.last = t;
    if (sink_) sink_(p);
  }
  ++a.head;
  if (a.head > 4096 && a.head * 2 > a.pending.size()) {
    a.pending.erase(a.pending.begin(), a.pending.begin() + static_cast<std::ptrdiff_t>(a.head));
    a.head = 0;
  }
}

void PacketReader::release_older_than(std::int64_t ticks) {
  // Merge the APIDs' queues in time order.
  while (true) {
    std::size_t best = per_.size();
    std::int64_t best_t = ticks;
    for (std::size_t k = 0; k < per_.size(); ++k) {
      const PerApid& a = per_[k];
      if (a.head < a.pending.size() && a.pending[a.head].ticks < best_t) {
        best_t = a.pending[a.head].ticks;
        best = k;
      }
    }
    if (best == per_.size()) return;
    emit(best);
  }
}

void PacketReader::release_decoded() { release_older_than(INT64_MAX); }

void PacketReader::flush() {
  if (pos_ < buf_.size()) end_source();
  release_older_than(INT64_MAX);
}

std::vector<std::string> expand_paths(const std::vector<std::string>& paths) {
  namespace fs = std::filesystem;
  std::vector<std::string> out;
  for (const auto& p : paths) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      std::vector<std::string> files;
      for (const auto& e : fs::directory_iterator(p)) {
        if (e.is_regular_file()) files.push_back(e.path().string());
      }
      std::sort(files.begin(), files.end());
      out.insert(out.end(), files.begin(), files.end());
    } else if (fs::exists(p, ec)) {
      out.push_back(p);
    } else {
      throw std::runtime_error(p + ": no such file or folder");
    }
  }
  return out;
}

void read_paths(const std::vector<std::string>& paths, PacketReader& reader, const std::function<void()>& after_chunk) {
  std::vector<std::uint8_t> chunk(1 << 20);
  for (const auto& path : expand_paths(paths)) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open telemetry file");
    while (in) {
      in.read(reinterpret_cast<char*>(chunk.data()), static_cast<std::streamsize>(chunk.size()));
      const auto got = static_cast<std::size_t>(in.gcount());
      if (got == 0) break;
      reader.feed(std::span(chunk.data(), got), path);
      if (after_chunk) after_chunk();
    }
    if (in.bad()) throw std::runtime_error(path + ": read error");
    reader.end_source();
  }
  reader.flush();
}

}  // namespace fgmcal::telemetry
