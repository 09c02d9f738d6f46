// Live input on disk: what ingest receives on its PULL socket,
// written to spool segments before anything else happens to it, so that the spool path reads
// it like any delivered file.
//
// - Each peer address has its own segment (live-<UTC time>-<n>.bin), so one peer's octets never
//   sit between another's packets, and a flood from one peer is one file among others.
// - A segment holds whole packets: a message's trailing incomplete packet is carried to the same
//   peer's next message (ICD §3: a live stream is a concatenation of packets, cut anywhere), so a
//   segment can be closed after any message. A carry whose peer stays silent for 30 s (or the
//   rotation time, if longer) while ingest is receiving is written as it is (the reader then
//   counts it as truncated).
// - A segment is closed after ingest.live_rotate_s or ingest.live_rotate_octets; a closed
//   segment that ingest has read to its end is removed (with its cursors).
// - Per peer address a token bucket of ingest.live_peer_junk_octets_per_s (two seconds' burst)
//   for the octets that are no packet: a message whose junk goes beyond it is refused as
//   live_rate. Packets are never refused: a peer sending real data as fast as it likes loses
//   nothing. At most ingest.live_max_octets of segments are on disk: at that bound ingest stops
//   receiving until it has caught up (ZeroMQ's queue, then the senders, wait: nothing is lost).
// - The segments are read in the order they were opened, a few seconds of each peer in turn,
//   so one peer's backlog delays another's data by at most a segment.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "fgmcal/config/config.hpp"

namespace fgmcal::pipeline {

class LiveInput {
 public:
  explicit LiveInput(const config::Config& c);
  /// One message of `peer`'s stream: appended (fsync'd) to its segment, or refused; returns ""
  /// or the reason (live_rate).
  std::string take(const std::string& peer, const std::uint8_t* data, std::size_t n);
  /// Closes the segments due (age or size) and writes carries that waited too long.
  void rotate_due();
  /// Whether a spool file name is a live segment, and whether it is still being written.
  static bool is_segment(const std::string& name);
  [[nodiscard]] bool is_open(const std::string& name) const;
  /// A closed segment read to its end has gone: its octets leave the disk budget.
  void removed(std::uint64_t octets) { on_disk_ -= std::min(on_disk_, octets); }
  /// Whether the segments on disk have reached ingest.live_max_octets (receive no more).
  [[nodiscard]] bool full() const { return on_disk_ >= cfg_.ingest.live_max_octets; }
  [[nodiscard]] std::uint64_t on_disk() const { return on_disk_; }

 private:
  using Clock = std::chrono::steady_clock;
  struct Stream {
    std::string name;  // the open segment ("": none)
    std::uint64_t size = 0;
    Clock::time_point opened, carried;
    std::vector<std::uint8_t> carry;  // the start of an incomplete packet
  };
  struct Bucket {
    double tokens = 0.0;
    Clock::time_point at;
  };
  void append(Stream& s, const std::uint8_t* data, std::size_t n);
  std::string new_segment_name();
  const config::Config& cfg_;
  std::map<std::string, Stream> streams_;  // by peer address
  std::map<std::string, Bucket> buckets_;  // by peer address
  std::uint64_t on_disk_ = 0;
  Clock::time_point paused_at_{};  // the last time receiving was paused at the disk bound
  unsigned sequence_ = 0;
};

}  // namespace fgmcal::pipeline
