// Streaming telemetry reader: packets out of a byte stream that may be
// corrupt, truncated, duplicated, out of order or incomplete (ICD §3).
//
// Bytes are fed in chunks of any size (a file read piecewise, a socket);
// the reader never holds more than a reorder window of packets.
//  * Resynchronisation: where no valid packet starts, the reader moves one
//    octet on until one does. A stretch of octets between valid packets is
//    one rejected (corrupt) packet, counted under `crc`; a packet whose CRC
//    is right but whose APID, length or payload version is wrong is counted
//    under that reason and skipped whole; a packet cut by the end of a
//    source is `truncated`.
//  * Duplicates (same APID, time tag and payload) are dropped and counted,
//    within `dedup_horizon_s` of the newest time seen (across sources and
//    chunks); a second packet with the same APID and time tag but another
//    payload is a `conflict`: counted, reported, not delivered.
//  * Implausible time tags: outside the mission window, or further than
//    `max_time_jump_s` from the stream's recent time (the median of the
//    last CRC-valid tags; the first few packets of a stream are judged
//    together), are rejected as `time`; they move nothing. A suspect is
//    judged again while the next 15 packets arrive, so a real jump in time
//    (after an outage) costs no data.
//  * Packets are released in time order once they are older than the
//    newest time seen minus the reorder window (a heap per APID: O(log n)
//    per packet whatever the arrival order); a packet arriving after its
//    APID has moved past it is still delivered ("late"), never lost.
//  * Gaps per APID: a break in the 14-bit sequence count, or a time step
//    above `max_interval_s`, among the CRC-valid packets.
//  * Packets with NaN or infinite payload values are counted under
//    `non_finite` and not delivered.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "fgmcal/telemetry/packets.hpp"

namespace fgmcal::telemetry {

struct ReaderOptions {
  double reorder_window_s = 5.0;  ///< how far back in time packets are re-ordered
  double max_interval_s = 10.0;   ///< a time step above this is a gap even with a continuous count
  std::size_t max_gap_records = 10000;
  double dedup_horizon_s = 86400.0;  ///< duplicates are recognised this far back from the newest time
  /// Mission window [TAI s since 1958]: tags outside are rejected as `time` (0: no bound).
  double mission_start_tai = 0.0, mission_end_tai = 0.0;
  double max_time_jump_s = 86400.0;  ///< a tag this far from the stream's recent time is rejected as `time`
  /// Throws std::invalid_argument naming the first value out of range.
  void validate() const;
};

struct Gap {
  Apid apid;
  time::TaiTime after;   ///< last packet before the gap
  time::TaiTime before;  ///< first packet after it
  std::uint32_t missing_packets;  ///< from the sequence count (mod 16384)
};

struct ApidStats {
  std::uint64_t valid = 0;       ///< delivered packets
  std::uint64_t duplicates = 0;  ///< dropped as duplicates (same time tag and payload)
  std::uint64_t conflicts = 0;   ///< dropped: same time tag as an accepted packet, other payload
  std::uint64_t gaps = 0;
  std::uint64_t missing_packets = 0;
  std::uint64_t late = 0;             ///< delivered out of time order (beyond the window)
  std::uint64_t status_invalid = 0;   ///< delivered with status bit 0 clear
  std::optional<time::TaiTime> first, last;
};

struct RejectStats {
  std::uint64_t crc = 0, length = 0, version = 0, apid = 0, truncated = 0, non_finite = 0, time = 0;
  std::uint64_t skipped_octets = 0;  ///< octets outside any accepted or counted packet
  [[nodiscard]] std::uint64_t total() const { return crc + length + version + apid + truncated + non_finite + time; }
  /// Every reason with its count, in a fixed order (the names of inspect, the store and the logs).
  [[nodiscard]] std::array<std::pair<const char*, std::uint64_t>, 7> by_reason() const {
    return {{{"crc", crc}, {"length", length}, {"version", version}, {"apid", apid}, {"truncated", truncated},
             {"non_finite", non_finite}, {"time", time}}};
  }
};

struct ReaderStats {
  std::uint64_t bytes = 0;
  std::array<ApidStats, 6> apids{};  ///< in the order of kAllApids
  RejectStats rejected;
  std::vector<Gap> gaps;  ///< the first max_gap_records gaps
  [[nodiscard]] const ApidStats& of(Apid a) const { return apids[apid_index(a)]; }
};

/// A rejected stretch, for logging: where it was and why.
struct RejectEvent {
  std::string source;
  std::uint64_t offset;  ///< octet offset in the source
  DecodeStatus reason;   ///< ok is used for non_finite payloads, time for implausible time tags
  std::optional<Apid> apid;
  bool conflict = false;  ///< a packet with the time tag of an accepted one and another payload
};

class PacketReader {
 public:
  using Sink = std::function<void(const Packet&)>;
  using RejectSink = std::function<void(const RejectEvent&)>;

  explicit PacketReader(ReaderOptions options = {}, Sink sink = {}, RejectSink on_reject = {});

  /// Feeds the next bytes of `source` (bytes of one source are fed in order).
  void feed(std::span<const std::uint8_t> bytes, const std::string& source = "stream");
  /// The current source ended: a partial packet left over is truncated.
  void end_source();
  /// Releases every buffered packet (end of input).
  void flush();
  /// Releases every decoded packet but keeps the octets of a packet not yet
  /// complete (a file that may still grow): feed its continuation later.
  void release_decoded();
  /// Starts the stream's recent time from the tags of the stream before (TAI seconds since 1958,
  /// the newest last; at most the last 15 count): a batch of a continuing stream is judged
  /// against what came before it, not against its own first packets.
  void seed_recent(std::span<const double> tai);
  /// Octets fed but not yet consumed (the start of an incomplete packet).
  [[nodiscard]] std::size_t unconsumed_octets() const { return frame_.buf.size() - frame_.pos; }
  /// Feeds whole files in chunks, ending each file's source, and flushes. With `pipelined`,
  /// one thread reads and frames the octets (CRC, decoding) while the calling thread judges,
  /// re-orders and delivers the packets: the same packets, counts and reject events in the
  /// same order as feeding the chunks one by one, with the sinks called on the calling thread.
  /// `after_chunk` runs (on the calling thread) after each chunk's packets are judged.
  /// Throws std::runtime_error naming a file that cannot be read, after the files before it.
  void feed_files(const std::vector<std::string>& files, const std::function<void()>& after_chunk = {},
                  bool pipelined = false);

  [[nodiscard]] const ReaderStats& stats() const;

 private:
  // Framing: octets to packets, rejects and skipped octets, a function of each source's
  // octets alone. Its results go to an `Out` (the reader itself, or a batch applied later).
  struct Frame {
    std::string source;
    std::uint64_t source_offset = 0;  // offset of buf[0] in the source
    std::vector<std::uint8_t> buf;
    std::size_t pos = 0;
    bool in_junk = false;
  };
  struct Direct;
  struct Batch;
  template <class Out>
  static void frame_feed(Frame& f, std::span<const std::uint8_t> bytes, const std::string& source, Out& out);
  template <class Out>
  static void frame_end(Frame& f, Out& out);
  template <class Out>
  static void scan(Frame& f, const std::uint8_t* data, std::size_t n, std::size_t& pos, bool final, Out& out);
  void apply(const Batch& b);
  void accept(const Packet& p, std::uint32_t content, std::uint64_t offset);
  void admit(const Packet& p, std::uint32_t content, std::uint64_t offset);
  bool plausible(std::int64_t ticks) const;
  void settle();
  void release_older_than(std::int64_t ticks);
  void emit(std::size_t apid_idx);
  void reject(DecodeStatus why, std::uint64_t offset, std::optional<Apid> apid);

  ReaderOptions opt_;
  std::int64_t window_ticks_ = 0, horizon_ticks_ = 0;  // reorder_window_s, dedup_horizon_s in 2^-16 s
  std::int64_t jump_ticks_ = 0;                          // ⌊max_time_jump_s in 2^-16 s⌋
  Sink sink_;
  RejectSink on_reject_;
  mutable ReaderStats stats_;  // its first and last times are set from per_ when asked for
  Frame frame_;
  std::string source_;  // the source named in reject events (that of the packets being judged)

  struct Pending {
    std::int64_t ticks;  // CUC time in 2^-16 s
    std::uint32_t slot;  // where the packet waits, in PerApid::slots
  };
  /// Time tags and payload hashes of the packets taken (pending or released):
  /// ascending tags in fixed blocks (a block pruned at the front is reused at the
  /// back, so a stream in steady state allocates and faults in nothing; 8 octets a tag), the few
  /// that arrive out of order in a map.
  class Seen {
   public:
    enum class Result { fresh, duplicate, conflict };
    Result insert(std::int64_t ticks, std::uint32_t content);
    void prune_before(std::int64_t ticks);

   private:
    struct Entry {
      std::uint32_t offset;  // ticks after the block's base
      std::uint32_t content;
    };
    struct Block {
      std::int64_t base = 0;  // the first tag's ticks
      std::vector<Entry> entries;
      [[nodiscard]] std::int64_t tag(std::size_t i) const { return base + entries[i].offset; }
      [[nodiscard]] std::int64_t last() const { return base + entries.back().offset; }
    };
    static constexpr std::size_t kBlockEntries = 8192;  // 64 KiB
    std::deque<Block> blocks_;  // each holds ≤ kBlockEntries ascending tags
    std::vector<Block> spare_;  // emptied blocks, capacity kept
    std::size_t start_ = 0;     // entries of the first block before start_ are pruned
    std::map<std::int64_t, std::uint32_t> late_;
  };
  struct PerApid {
    std::vector<Pending> pending;  // a min-heap on ticks: a sift moves 16 octets, never a packet
    std::vector<Packet> slots;     // the pending packets, each in a slot it keeps until released
    std::vector<std::uint32_t> free_slots;
    std::int64_t first_ticks = INT64_MAX, last_ticks = INT64_MIN;  // of the delivered packets
    std::optional<std::int64_t> last_released;
    std::uint16_t last_seq = 0;
    bool seq_started = false;
    Seen seen;
  };
  std::array<PerApid, 6> per_;
  std::int64_t newest_ticks_ = INT64_MIN;
  std::int64_t pruned_at_ = INT64_MIN;
  // The stream's recent time: the last CRC-valid tags; the first packets wait until there are a few.
  std::array<double, 15> recent_{};  // whole ticks (exact: below 2^48)
  std::size_t recent_n_ = 0;
  struct Held {
    Packet packet;
    std::uint32_t content;
    std::uint64_t offset;
  };
  std::vector<Held> warmup_;
  bool settled_ = false;
  // Packets whose time looked implausible: judged again as the recent time moves (a real
  // jump, after a long outage, moves the median within a few packets); dropped when
  // pushed out or at the end of the input.
  std::vector<Held> suspects_;
  void judge_suspects(bool final);
};

/// Feeds whole files (or every file of a folder, sorted by name) through a
/// reader in chunks; throws std::runtime_error naming a file that cannot be read.
/// `after_chunk` (optional) runs after each chunk fed, e.g. to process what the reader has released.
/// `pipelined`: framing on a second thread, with the same result (PacketReader::feed_files).
void read_paths(const std::vector<std::string>& paths, PacketReader& reader,
                const std::function<void()>& after_chunk = {}, bool pipelined = false);
/// The files named by `paths`: files as given, folders expanded (sorted).
std::vector<std::string> expand_paths(const std::vector<std::string>& paths);

}  // namespace fgmcal::telemetry
