// The ingest service: reads new octets of the spool files (offsets in the
// store) and of the live input (ZeroMQ PULL, appended to the spool first),
// validates them with the ICD §3 reader, appends accepted packets to the
// daily archive, publishes them, records per-day counts and declares days
// complete: when data `day_grace_s` into the next day has arrived, or when
// the spool has been idle `idle_complete_s`. It also watches the index
// folder: each new or rewritten file is read, recorded with its problems,
// and announced (indices.updated).
//
// Exactly once: a packet is archived once per (APID, time tag, payload). The
// archive of each day is its own duplicate index (loaded when the day is
// touched, kept for the last few days), so copies are recognised across
// batches, files and restarts; a copy with another payload is a conflict,
// counted and logged. A batch is committed in two steps that undo each
// other: the archive appends (fsync'd), then one store transaction with the
// day counts, the archive sizes and the cursors. If the transaction fails the
// appends are cut back; at start-up every archive is cut back to its
// committed size. So a failure anywhere (locked database, full disk, a crash
// at any instruction) neither loses nor repeats a packet.
#pragma once

#include <array>
#include <chrono>
#include <deque>
#include <cstdint>
#include <filesystem>
#include <list>
#include <map>
#include <set>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "fgmcal/pipeline/service.hpp"
#include "fgmcal/pipeline/live_input.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::pipeline {

/// The packets of one day's archive: (APID, time tag) → payload hash.
class DayIndex {
 public:
  enum class Verdict { fresh, duplicate, conflict };
  /// Reads the first `octets` of an archive file (missing file: empty).
  void load(const std::string& path, std::uint64_t octets);
  Verdict insert(std::uint64_t key, std::uint32_t content);
  void erase(std::uint64_t key);  ///< undoes an insert of the current batch (undo them newest first)
  void compact();                 ///< folds out-of-order inserts into their series

 private:
  using Series = std::vector<std::pair<std::uint64_t, std::uint32_t>>;  // (key, payload hash), sorted by key
  static constexpr std::size_t kSeries = 8;                              // one per APID (ICD §3 has six)
  Series& series_of(std::uint64_t key);
  std::array<Series, kSeries> series_;
  std::unordered_map<std::uint64_t, std::uint32_t> late_;
};

class Ingest final : public Service {
 public:
  explicit Ingest(const config::Config& c, zmq::context_t* shared = nullptr);
  /// Its 1–2 MiB batch buffers and growing index series fragment a heap that keeps them;
  /// from the kernel and back they cost it less memory (58 → 46 MB over 30 days at 1 Hz).
  static constexpr std::size_t kHeapMmapOctets = std::size_t{1} << 20;

 private:
  std::vector<std::uint8_t> batch_buf_;  // the spool octets of the batch being read
  std::map<std::string, std::vector<std::uint8_t>> batch_out_;  // per day: the batch's packets to archive
  std::vector<std::vector<std::uint8_t>> out_spare_;             // emptied ones, capacity kept (no fresh pages per batch)
  struct Day {
    std::array<std::uint64_t, 6> valid{}, duplicates{}, conflicts{};  // per APID, in the order of kAllApids
    /// Sequence-count gaps and the packets they miss, in the day's archive file as `fgmcal
    /// inspect` counts them (per APID), counted when the day completes and on late data.
    std::array<std::uint64_t, 6> gaps{}, missing_packets{};
    std::map<std::string, std::uint64_t> rejected;                      // by reason
    bool complete = false;
    bool dirty = false;
    [[nodiscard]] nlohmann::json counts() const;
    [[nodiscard]] nlohmann::json rejected_json() const;
  };
  enum class Read { none, all, held };

  void work(const bus::Message* m) override;
  void take_live_input();
  void remove_consumed_segments(const std::vector<std::string>& files);
  void take_index_files();
  Read read_new_bytes(const std::string& path);
  void repair_archives();
  void publish_days(bool idle);  ///< completion and late data of the days, stored and published
  DayIndex& index_of(const std::string& date);

  std::map<std::string, Day> days_;
  std::map<std::string, std::uint64_t> committed_;  // date → committed archive size
  std::map<std::string, DayIndex> index_;           // the days whose archive index is loaded
  std::list<std::string> index_lru_;                // most recently used first
  std::map<std::string, std::pair<std::uintmax_t, std::chrono::steady_clock::time_point>> sizes_;  // size, since when
  /// Per spool file, the (size, modification time) at which its identity was last found to
  /// match its stored read offset: checked again only when either changes.
  std::map<std::string, std::pair<std::uintmax_t, std::filesystem::file_time_type>> identified_;
  std::set<std::string> complete_now_;
  std::string last_date_;  // day of the last accepted packet
  double max_time_ = 0.0;
  /// Rejects of batches that had no day to be counted on (every packet refused, before any day
  /// of this run): kept as the cursor "pending_rejected" and added to the next batch's day.
  std::map<std::string, std::uint64_t> pending_rejected_;
  /// The time tags of the last packets accepted (TAI s, newest last), persisted as the cursor
  /// "recent_time": each batch's reader starts from them.
  std::deque<double> recent_admitted_;
  std::chrono::steady_clock::time_point last_data_ = std::chrono::steady_clock::now();
  LiveInput live_;
  std::map<std::string, std::uint64_t> live_rejected_;  // live input refused since the history began, by reason
  std::uint64_t handshakes_counted_ = 0;                // the input's failed handshakes already in live_rejected_
  zmq::socket_t input_;
  std::unique_ptr<bus::HandshakeWatch> input_watch_;  // failed handshakes on a CURVE input (destroyed first)
  std::map<std::string, std::string> index_seen_;  // path → size@mtime read last
  telemetry::ReaderOptions reader_options_;
  double mission_end_tai_ = 0.0;  // ingest.mission_end; each batch's reader ends at it or at the wall clock + max_future_s
};

}  // namespace fgmcal::pipeline
