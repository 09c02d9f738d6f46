// The streaming packet reader: resynchronisation, duplicates, re-ordering,
// gaps and counts by reason (see reader.hpp).
#include "fgmcal/telemetry/reader.hpp"

#include <algorithm>
#include <climits>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace fgmcal::telemetry {
namespace {

constexpr std::size_t kMaxPacket = 14 + 50 + 2;  // the longest packet (GPS)

std::int64_t ticks_of(const time::Cuc& c) { return (static_cast<std::int64_t>(c.coarse) << 16) | c.fine; }
time::TaiTime tai_of(std::int64_t ticks) { return time::TaiTime::from_seconds(ticks >> 16, (ticks & 0xFFFF) / 65536.0); }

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

constexpr std::size_t kWarmup = 5;  // packets judged together at the start of a stream

// Heap order: the smallest time tag on top.
bool later(const auto& a, const auto& b) { return a.ticks > b.ticks; }

}  // namespace

void ReaderOptions::validate() const {
  // Bounds in seconds that fit the 2^-16 s tick count with a wide margin.
  constexpr double kMaxSeconds = 1e9;
  auto in = [](double v, double lo, double hi, const char* name) {
    if (!(v >= lo && v <= hi)) {
      throw std::invalid_argument(std::string(name) + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                  "], got " + std::to_string(v));
    }
  };
  in(reorder_window_s, 0.0, 3600.0, "reorder_window_s");
  in(max_interval_s, 1e-3, kMaxSeconds, "max_interval_s");
  in(dedup_horizon_s, 0.0, 30 * 86400.0, "dedup_horizon_s");
  in(max_time_jump_s, 1.0, kMaxSeconds, "max_time_jump_s");
  in(mission_start_tai, 0.0, 4.3e9, "mission_start_tai");
  in(mission_end_tai, 0.0, 4.3e9, "mission_end_tai");
  if (mission_end_tai > 0.0 && mission_end_tai <= mission_start_tai) {
    throw std::invalid_argument("mission_end_tai must be after mission_start_tai");
  }
}

PacketReader::PacketReader(ReaderOptions options, Sink sink, RejectSink on_reject)
    : opt_(options), sink_(std::move(sink)), on_reject_(std::move(on_reject)) {
  opt_.validate();
  window_ticks_ = static_cast<std::int64_t>(std::llround(opt_.reorder_window_s * 65536.0));
  jump_ticks_ = static_cast<std::int64_t>(std::floor(opt_.max_time_jump_s * 65536.0));
  horizon_ticks_ = static_cast<std::int64_t>(std::llround(opt_.dedup_horizon_s * 65536.0));
}

PacketReader::Seen::Result PacketReader::Seen::insert(std::int64_t ticks, std::uint32_t content) {
  auto verdict = [&](std::uint32_t c) { return c == content ? Result::duplicate : Result::conflict; };
  const bool empty = blocks_.empty() || (blocks_.size() == 1 && start_ == blocks_.front().entries.size());
  if (empty || ticks > blocks_.back().last()) {
    const auto l = late_.find(ticks);
    if (l != late_.end()) return verdict(l->second);
    if (empty && !blocks_.empty()) {  // every tag of the only block pruned: it starts again here
      blocks_.back().entries.clear();
      blocks_.back().base = ticks;
      start_ = 0;
    } else if (blocks_.empty() || blocks_.back().entries.size() == kBlockEntries ||
               ticks - blocks_.back().base > std::int64_t{UINT32_MAX}) {
      // A new block when the last is full, or when this tag lies beyond the reach of its offsets.
      if (spare_.empty()) {
        blocks_.emplace_back().entries.reserve(kBlockEntries);
      } else {
        blocks_.push_back(std::move(spare_.back()));
        spare_.pop_back();
      }
      blocks_.back().entries.clear();
      blocks_.back().base = ticks;
    }
    Block& last = blocks_.back();
    last.entries.push_back({static_cast<std::uint32_t>(ticks - last.base), content});
    return Result::fresh;
  }
  // The first block whose last tag is ≥ ticks holds it if anything does.
  const auto blk = std::lower_bound(blocks_.begin(), blocks_.end(), ticks,
                                    [](const Block& v, std::int64_t t) { return v.last() < t; });
  if (blk != blocks_.end() && ticks >= blk->base) {
    const auto from = blk->entries.begin() + static_cast<std::ptrdiff_t>(blk == blocks_.begin() ? start_ : 0);
    const auto off = static_cast<std::uint32_t>(ticks - blk->base);
    const auto it = std::lower_bound(from, blk->entries.end(), off, [](const Entry& e, std::uint32_t o) { return e.offset < o; });
    if (it != blk->entries.end() && it->offset == off) return verdict(it->content);
  }
  const auto [l, fresh] = late_.emplace(ticks, content);
  return fresh ? Result::fresh : verdict(l->second);
}

void PacketReader::Seen::prune_before(std::int64_t ticks) {
  while (!blocks_.empty()) {
    Block& f = blocks_.front();
    while (start_ < f.entries.size() && f.tag(start_) < ticks) ++start_;
    if (start_ < f.entries.size() || blocks_.size() == 1) break;
    f.entries.clear();  // every entry pruned: the block goes to the spares
    spare_.push_back(std::move(f));
    blocks_.pop_front();
    start_ = 0;
  }
  if (blocks_.size() == 1 && start_ == blocks_.front().entries.size()) {
    blocks_.front().entries.clear();
    start_ = 0;
  }
  late_.erase(late_.begin(), late_.lower_bound(ticks));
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
    case DecodeStatus::time: ++stats_.rejected.time; break;
  }
  if (on_reject_) on_reject_({source_, offset, why == DecodeStatus::header ? DecodeStatus::crc : why, apid});
}

// What framing finds, applied to the reader at once (feed) ...
struct PacketReader::Direct {
  PacketReader& r;
  void bytes(std::uint64_t n) { r.stats_.bytes += n; }
  void source(const std::string& name) { r.source_ = name; }
  void packet(const Packet& p, std::uint32_t content, std::uint64_t offset) { r.accept(p, content, offset); }
  void reject(DecodeStatus why, std::uint64_t offset) { r.reject(why, offset, std::nullopt); }
  void skip(std::uint64_t n) { r.stats_.rejected.skipped_octets += n; }
};

// ... or recorded on the framing thread and applied in the same order later (feed_files).
struct PacketReader::Batch {
  enum class Kind : std::uint8_t { bytes, source, packet, reject, skip };
  struct Event {
    Kind kind;
    DecodeStatus why;
    std::uint32_t content;
    std::uint64_t value;  // octets (bytes, skip), offset (packet, reject), index in `sources` (source)
  };
  std::vector<Event> events;
  std::vector<Packet> packets;  // those of the packet events, in order
  std::vector<std::string> sources;
  bool after_chunk = false;
  std::exception_ptr error;

  void bytes(std::uint64_t n) { events.push_back({Kind::bytes, DecodeStatus::ok, 0, n}); }
  void source(const std::string& name) {
    sources.push_back(name);
    events.push_back({Kind::source, DecodeStatus::ok, 0, sources.size() - 1});
  }
  void packet(const Packet& p, std::uint32_t content, std::uint64_t offset) {
    packets.push_back(p);
    events.push_back({Kind::packet, DecodeStatus::ok, content, offset});
  }
  void reject(DecodeStatus why, std::uint64_t offset) { events.push_back({Kind::reject, why, 0, offset}); }
  void skip(std::uint64_t n) {  // a run of junk octets is one event
    if (!events.empty() && events.back().kind == Kind::skip) {
      events.back().value += n;
    } else {
      events.push_back({Kind::skip, DecodeStatus::ok, 0, n});
    }
  }
  void clear() {
    events.clear();
    packets.clear();
    sources.clear();
    after_chunk = false;
    error = nullptr;
  }
};

void PacketReader::apply(const Batch& b) {
  std::size_t k = 0;
  for (const auto& e : b.events) {
    switch (e.kind) {
      case Batch::Kind::bytes: stats_.bytes += e.value; break;
      case Batch::Kind::source: source_ = b.sources[e.value]; break;
      case Batch::Kind::packet: accept(b.packets[k++], e.content, e.value); break;
      case Batch::Kind::reject: reject(e.why, e.value, std::nullopt); break;
      case Batch::Kind::skip: stats_.rejected.skipped_octets += e.value; break;
    }
  }
}

void PacketReader::feed(std::span<const std::uint8_t> bytes, const std::string& source) {
  Direct out{*this};
  frame_feed(frame_, bytes, source, out);
}

void PacketReader::end_source() {
  Direct out{*this};
  frame_end(frame_, out);
}

template <class Out>
void PacketReader::frame_feed(Frame& f, std::span<const std::uint8_t> bytes, const std::string& source, Out& out) {
  if (source != f.source) {
    if (f.pos < f.buf.size()) frame_end(f, out);
    f.source = source;
    out.source(source);
    f.source_offset = 0;
    f.buf.clear();
    f.pos = 0;
    f.in_junk = false;
  }
  out.bytes(bytes.size());
  // Drop consumed octets.
  if (f.pos > 0) {
    f.buf.erase(f.buf.begin(), f.buf.begin() + static_cast<std::ptrdiff_t>(f.pos));
    f.source_offset += f.pos;
    f.pos = 0;
  }
  if (!f.buf.empty()) {
    // Octets held back (a packet's start, the look-ahead): joined with the start of the new
    // ones only. The scan stops in the last 2 kMaxPacket octets it has, so it ends inside the
    // new octets, and carries on over them in place.
    constexpr std::size_t kJoin = 4 * kMaxPacket;
    const std::size_t held = f.buf.size();
    const std::size_t take = std::min(bytes.size(), kJoin);
    f.buf.insert(f.buf.end(), bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(take));
    scan(f, f.buf.data(), f.buf.size(), f.pos, false, out);
    if (take == bytes.size()) return;
    if (f.pos < held) {  // (not reached: the scan stops within the joined octets) keep it all
      f.buf.insert(f.buf.end(), bytes.begin() + static_cast<std::ptrdiff_t>(take), bytes.end());
      scan(f, f.buf.data(), f.buf.size(), f.pos, false, out);
      return;
    }
    const std::size_t resume = f.pos - held;
    f.source_offset += f.pos;
    f.buf.clear();
    f.pos = 0;
    bytes = bytes.subspan(resume);
  }
  // Nothing held back: scan the caller's octets where they are, keep only the unconsumed tail.
  std::size_t pos = 0;
  scan(f, bytes.data(), bytes.size(), pos, false, out);
  f.buf.assign(bytes.begin() + static_cast<std::ptrdiff_t>(pos), bytes.end());
  f.source_offset += pos;
}

template <class Out>
void PacketReader::frame_end(Frame& f, Out& out) {
  scan(f, f.buf.data(), f.buf.size(), f.pos, true, out);
  f.buf.clear();
  f.pos = 0;
  f.in_junk = false;
}

// Scans data[pos ..) where data[0] is at f.source_offset in the source (the held octets, or
// the fed ones when nothing was held); pos ends at the first octet not consumed.
template <class Out>
void PacketReader::scan(Frame& f, const std::uint8_t* data, std::size_t n, std::size_t& pos, bool final, Out& out) {
  Packet p;
  while (pos < n) {
    const std::size_t avail = n - pos;
    // Keep enough look-ahead to judge a corrupt packet by what follows it.
    if (!final && avail < 2 * kMaxPacket) break;
    const DecodeResult r = decode(std::span(data + pos, avail), p);
    const std::uint64_t offset = f.source_offset + pos;
    switch (r.status) {
      case DecodeStatus::ok:
        f.in_junk = false;
        out.packet(p, payload_hash(std::span(data + pos, r.octets)), offset);
        pos += r.octets;
        continue;
      case DecodeStatus::apid:
      case DecodeStatus::length:
      case DecodeStatus::version:
      case DecodeStatus::time:  // (not a decode() verdict)
        // The CRC vouches for the octets: a real packet of a kind we must not guess at.
        f.in_junk = false;
        out.reject(r.status, offset);
        pos += r.octets;
        continue;
      case DecodeStatus::truncated:
        if (plausible_header(data + pos, avail)) {
          if (!final) return;  // wait for the rest of the packet
          if (!f.in_junk) out.reject(DecodeStatus::truncated, offset);
          out.skip(avail);
          pos = n;
          return;
        }
        if (final && avail < kPrimaryHeaderOctets) {  // a few octets left at the end of a source
          if (!f.in_junk) out.reject(DecodeStatus::truncated, offset);
          out.skip(avail);
          pos = n;
          return;
        }
        // A corrupt header claiming more octets than are here: junk, scan on.
        [[fallthrough]];
      case DecodeStatus::crc:
      case DecodeStatus::header: {
        // A packet with an intact header and a valid packet (or the end)
        // right after it: one corrupt packet, skipped whole.
        if (!f.in_junk && plausible_header(data + pos, avail) && r.octets <= avail) {
          Packet next;
          const std::size_t after = pos + r.octets;
          const bool at_end = after == n;
          if (at_end || decode(std::span(data + after, n - after), next).status == DecodeStatus::ok) {
            out.reject(DecodeStatus::crc, offset);
            out.skip(r.octets);
            pos = after;
            continue;
          }
        }
        if (!f.in_junk) {
          out.reject(DecodeStatus::crc, offset);
          f.in_junk = true;
        }
        out.skip(1);
        ++pos;
        continue;
      }
    }
  }
}

bool PacketReader::plausible(std::int64_t t) const {
  const double s = static_cast<double>(t) / 65536.0;
  if (opt_.mission_start_tai > 0.0 && s < opt_.mission_start_tai) return false;
  if (opt_.mission_end_tai > 0.0 && s >= opt_.mission_end_tai) return false;
  // |t − median| ≤ J without sorting: with the n recent tags sorted as v[0..n), the median
  // v[n/2] is ≥ t − J exactly when at most n/2 tags lie below t − J, and ≤ t + J exactly
  // when at most n − n/2 − 1 lie above t + J. The tags are whole ticks below 2^48, held
  // as doubles, exact (as are t ± ⌊J⌋); for an integer difference d, d > J exactly when d > ⌊J⌋.
  const std::size_t n = std::min(recent_n_, recent_.size());
  const double lo = static_cast<double>(t - jump_ticks_), hi = static_cast<double>(t + jump_ticks_);
  std::size_t below = 0, above = 0;
  for (std::size_t i = 0; i < n; ++i) {
    below += recent_[i] < lo;
    above += recent_[i] > hi;
  }
  return below <= n / 2 && above + n / 2 + 1 <= n;
}

// A CRC-valid packet: its time judged against the stream's recent time (the first
// kWarmup packets together, once there are that many), then admitted.
void PacketReader::accept(const Packet& p, std::uint32_t content, std::uint64_t offset) {
  const std::int64_t t = ticks_of(p.time);
  recent_[recent_n_++ % recent_.size()] = static_cast<double>(t);
  if (!settled_) {
    warmup_.push_back({p, content, offset});
    if (warmup_.size() >= kWarmup) settle();
    return;
  }
  if (!plausible(t)) {
    suspects_.push_back({p, content, offset});
    if (suspects_.size() > recent_.size()) {
      reject(DecodeStatus::time, suspects_.front().offset, suspects_.front().packet.apid);
      suspects_.erase(suspects_.begin());
    }
    return;
  }
  admit(p, content, offset);
  if (!suspects_.empty()) judge_suspects(false);
}

void PacketReader::judge_suspects(bool final) {
  std::vector<Held> keep;
  for (const auto& h : suspects_) {
    if (plausible(ticks_of(h.packet.time))) {
      admit(h.packet, h.content, h.offset);
    } else if (final) {
      reject(DecodeStatus::time, h.offset, h.packet.apid);
    } else {
      keep.push_back(h);
    }
  }
  suspects_.swap(keep);
}

void PacketReader::settle() {
  settled_ = true;
  std::vector<Held> held;
  held.swap(warmup_);
  for (const auto& h : held) {
    if (!plausible(ticks_of(h.packet.time))) {
      reject(DecodeStatus::time, h.offset, h.packet.apid);
    } else {
      admit(h.packet, h.content, h.offset);
    }
  }
}

void PacketReader::admit(const Packet& p, std::uint32_t content, std::uint64_t offset) {
  const std::int64_t t = ticks_of(p.time);
  PerApid& a = per_[apid_index(p.apid)];
  ApidStats& s = stats_.apids[apid_index(p.apid)];
  switch (a.seen.insert(t, content)) {
    case Seen::Result::duplicate: ++s.duplicates; return;
    case Seen::Result::conflict:
      ++s.conflicts;
      if (on_reject_) on_reject_({source_, offset, DecodeStatus::ok, p.apid, true});
      return;
    case Seen::Result::fresh: break;
  }
  std::uint32_t slot;
  if (a.free_slots.empty()) {
    slot = static_cast<std::uint32_t>(a.slots.size());
    a.slots.push_back(p);
  } else {
    slot = a.free_slots.back();
    a.free_slots.pop_back();
    a.slots[slot] = p;
  }
  a.pending.push_back(Pending{t, slot});
  std::push_heap(a.pending.begin(), a.pending.end(), [](const Pending& x, const Pending& y) { return later(x, y); });
  newest_ticks_ = std::max(newest_ticks_, t);
  release_older_than(newest_ticks_ - window_ticks_);
  // The duplicate index reaches dedup_horizon_s back from the newest time (pruned every ~minute of data).
  if (pruned_at_ == INT64_MIN || newest_ticks_ - pruned_at_ > (std::int64_t{60} << 16)) {
    for (auto& x : per_) x.seen.prune_before(newest_ticks_ - horizon_ticks_);
    pruned_at_ = newest_ticks_;
  }
}

void PacketReader::emit(std::size_t idx) {
  PerApid& a = per_[idx];
  ApidStats& s = stats_.apids[idx];
  std::pop_heap(a.pending.begin(), a.pending.end(), [](const Pending& x, const Pending& y) { return later(x, y); });
  const Pending e = a.pending.back();
  a.pending.pop_back();
  const Packet& p = a.slots[e.slot];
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
        stats_.gaps.push_back({p.apid, tai_of(*a.last_released), time::TaiTime::from_cuc(p.time), missing});
      }
    }
  }
  a.seq_started = true;
  a.last_seq = p.sequence_count;
  if (!a.last_released || e.ticks > *a.last_released) a.last_released = e.ticks;
  if (p.has_non_finite()) {
    reject(DecodeStatus::ok, 0, p.apid);
  } else {
    ++s.valid;
    if (!(p.status() & kStatusValid)) ++s.status_invalid;
    a.first_ticks = std::min(a.first_ticks, e.ticks);
    a.last_ticks = std::max(a.last_ticks, e.ticks);
    if (sink_) sink_(p);
  }
  a.free_slots.push_back(e.slot);
}

const ReaderStats& PacketReader::stats() const {
  for (std::size_t k = 0; k < per_.size(); ++k) {
    const PerApid& a = per_[k];
    if (a.first_ticks > a.last_ticks) continue;  // nothing delivered
    stats_.apids[k].first = tai_of(a.first_ticks);
    stats_.apids[k].last = tai_of(a.last_ticks);
  }
  return stats_;
}

void PacketReader::release_older_than(std::int64_t ticks) {
  // Merge the APIDs' queues in time order.
  while (true) {
    std::size_t best = per_.size();
    std::int64_t best_t = ticks;
    for (std::size_t k = 0; k < per_.size(); ++k) {
      const PerApid& a = per_[k];
      if (!a.pending.empty() && a.pending.front().ticks < best_t) {
        best_t = a.pending.front().ticks;
        best = k;
      }
    }
    if (best == per_.size()) return;
    emit(best);
  }
}

void PacketReader::seed_recent(std::span<const double> tai) {
  for (const double t : tai) recent_[recent_n_++ % recent_.size()] = std::floor(t * 65536.0);
  if (recent_n_ >= kWarmup && warmup_.empty()) settled_ = true;
}

void PacketReader::release_decoded() {
  if (!settled_) settle();
  judge_suspects(true);
  release_older_than(INT64_MAX);
}

void PacketReader::flush() {
  if (frame_.pos < frame_.buf.size()) end_source();
  if (!settled_) settle();
  judge_suspects(true);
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

void PacketReader::feed_files(const std::vector<std::string>& files, const std::function<void()>& after_chunk,
                              bool pipelined) {
  constexpr std::size_t kChunk = std::size_t{1} << 20;
  // Reads one file in chunks, handing each to `chunk` and then the end of the source to `end`.
  auto read_file = [](const std::string& path, std::vector<std::uint8_t>& buf, const auto& chunk, const auto& end) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open telemetry file");
    while (in) {
      in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
      const auto got = static_cast<std::size_t>(in.gcount());
      if (got == 0) break;
      if (!chunk(std::span<const std::uint8_t>(buf.data(), got))) return false;
    }
    if (in.bad()) throw std::runtime_error(path + ": read error");
    return end();
  };
  if (!pipelined) {
    std::vector<std::uint8_t> buf(kChunk);
    for (const auto& path : files) {
      read_file(
          path, buf,
          [&](std::span<const std::uint8_t> bytes) {
            feed(bytes, path);
            if (after_chunk) after_chunk();
            return true;
          },
          [&] {
            end_source();
            return true;
          });
    }
    flush();
    return;
  }
  // Two threads: the framing one fills batches (a few in flight, recycled), this one applies them in order.
  // A batch is a whole chunk: handing over costs a thread wake-up, so fewer and larger is faster.
  // The batches are made with room for a chunk's packets, so they never regrow.
  constexpr std::size_t kInFlight = 3;
  constexpr std::size_t kChunkPackets = kChunk / 26 + 2;  // the shortest packet (CDSM) is 26 octets
  std::mutex m;
  std::condition_variable cv;
  std::deque<Batch> full, spare(kInFlight + 2);
  for (Batch& b : spare) {
    b.packets.reserve(kChunkPackets);
    b.events.reserve(kChunkPackets + 64);
  }
  bool done = false, stop = false;
  auto take_spare = [&] {
    std::lock_guard l(m);
    Batch b;
    if (!spare.empty()) {
      b = std::move(spare.front());
      spare.pop_front();
    }
    return b;
  };
  auto hand_over = [&](Batch&& b) {
    std::unique_lock l(m);
    cv.wait(l, [&] { return full.size() < kInFlight || stop; });
    if (stop) return false;
    full.push_back(std::move(b));
    cv.notify_all();
    return true;
  };
  std::thread framer([&] {
    try {
      std::vector<std::uint8_t> buf(kChunk);
      for (const auto& path : files) {
        const bool go_on = read_file(
            path, buf,
            [&](std::span<const std::uint8_t> bytes) {
              Batch b = take_spare();
              b.after_chunk = true;
              frame_feed(frame_, bytes, path, b);
              return hand_over(std::move(b));
            },
            [&] {
              Batch b = take_spare();
              frame_end(frame_, b);
              return hand_over(std::move(b));
            });
        if (!go_on) break;
      }
    } catch (...) {
      Batch b;
      b.error = std::current_exception();
      hand_over(std::move(b));
    }
    std::lock_guard l(m);
    done = true;
    cv.notify_all();
  });
  try {
    for (;;) {
      Batch b;
      {
        std::unique_lock l(m);
        cv.wait(l, [&] { return !full.empty() || done; });
        if (full.empty()) break;
        b = std::move(full.front());
        full.pop_front();
        cv.notify_all();
      }
      if (b.error) std::rethrow_exception(b.error);
      apply(b);
      if (b.after_chunk && after_chunk) after_chunk();
      b.clear();
      std::lock_guard l(m);
      spare.push_back(std::move(b));
    }
  } catch (...) {
    {
      std::lock_guard l(m);
      stop = true;
      cv.notify_all();
    }
    framer.join();
    throw;
  }
  framer.join();
  flush();
}

void read_paths(const std::vector<std::string>& paths, PacketReader& reader, const std::function<void()>& after_chunk,
                bool pipelined) {
  reader.feed_files(expand_paths(paths), after_chunk, pipelined);
}

}  // namespace fgmcal::telemetry
