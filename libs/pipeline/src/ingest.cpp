// The ingest service (see ingest.hpp).
#include "fgmcal/pipeline/ingest.hpp"

#include <algorithm>
#include <deque>
#include <filesystem>
#include <fstream>
#include <span>
#include <zmq_addon.hpp>

#include "dates.hpp"
#include "fgmcal/pipeline/live_input.hpp"
#include "spool.hpp"
#include "fgmcal/auxdata/indices.hpp"
#include "fgmcal/core/fault.hpp"
#include "fgmcal/core/files.hpp"
#include "fgmcal/core/sha256.hpp"
#include "fgmcal/pipeline/rebuild.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::pipeline {
namespace fs = std::filesystem;
using namespace std::chrono_literals;

namespace {
constexpr std::size_t kIndexDays = 3;  // archive indexes kept in memory (the days the stream is bringing)
// A batch: the spool octets read, decoded, archived and committed together. 2 MiB (about
// 50 000 packets) keeps the batch's copies (read buffer, the reader's window, the archive
// appends) near 8 MiB in all, while one transaction and fsync still serve many packets.
constexpr std::uint64_t kBatchOctets = 2u << 20;
constexpr std::size_t kLateMax = 4096;  // out-of-order index entries kept aside before they are merged in
constexpr std::size_t kRecentTags = 15;  // the stream's recent time kept between batches (the reader's window)

// A cursor's counts by reason ({"reason": n, …}).
std::map<std::string, std::uint64_t> counts_by_reason(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text);
  std::map<std::string, std::uint64_t> out;
  for (auto it = j.begin(); it != j.end(); ++it) out[it.key()] = it.value().get<std::uint64_t>();
  return out;
}
}  // namespace

namespace spool {
// A spool file's identity at a read offset: SHA-256 of its first 64 KiB, of the 64 KiB before
// the offset, and of the offset. A file delivered again under its name with other content (a
// gap filled in the middle shifts all that follows) has another identity at the old offset; a
// file cut below the offset has none. Two 64 KiB reads, whatever the file's size.
std::string prefix_identity(const std::string& path, std::uint64_t offset) {
  constexpr std::uint64_t kSpan = 64 * 1024;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open the spool file");
  sha256::Hasher h;
  std::vector<char> b;
  auto take = [&](std::uint64_t from, std::uint64_t n) {
    b.resize(n);
    in.clear();
    in.seekg(static_cast<std::streamoff>(from));
    in.read(b.data(), static_cast<std::streamsize>(n));
    h.update(b.data(), static_cast<std::size_t>(in.gcount()));
  };
  take(0, std::min(offset, kSpan));
  if (offset > kSpan) {
    const std::uint64_t from = std::max(kSpan, offset - kSpan);
    take(from, offset - from);
  }
  const std::string o = std::to_string(offset);
  h.update("@", 1);
  h.update(o.data(), o.size());
  return h.hex();
}

telemetry::ReaderOptions reader_options(const config::Config& c) {
  telemetry::ReaderOptions o;
  o.reorder_window_s = c.ingest.reorder_window_s;
  o.dedup_horizon_s = c.ingest.dedup_horizon_s;
  o.max_time_jump_s = c.ingest.max_time_jump_s;
  o.mission_start_tai = dates::tai(c.ingest.mission_start);
  o.mission_end_tai = dates::tai(c.ingest.mission_end);
  o.validate();
  return o;
}

nlohmann::json counts_json(const PerApid& valid, const PerApid& duplicates, const PerApid& conflicts, const PerApid& gaps,
                           const PerApid& missing_packets) {
  nlohmann::json j = nlohmann::json::object();
  for (telemetry::Apid a : telemetry::kAllApids) {
    const auto k = static_cast<std::size_t>(telemetry::apid_index(a));
    j[std::string(telemetry::apid_name(a))] = {{"valid", valid[k]},
                                               {"duplicates", duplicates[k]},
                                               {"conflicts", conflicts[k]},
                                               {"gaps", gaps[k]},
                                               {"missing_packets", missing_packets[k]}};
  }
  return j;
}

nlohmann::json rejected_json(const std::map<std::string, std::uint64_t>& rejected) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [why, n] : telemetry::RejectStats{}.by_reason()) j[why] = rejected.contains(why) ? rejected.at(why) : n;
  for (const auto& [why, n] : rejected)
    if (!j.contains(why)) j[why] = n;
  return j;
}
}  // namespace spool

// ---- the archive index of a day -------------------------------------------------------
// One series per APID, sorted by time tag. A stream arrives mostly in time order per APID,
// so a packet newer than its series' newest is appended (the common case: no search, no
// allocation); an older one is looked up in its series and, if new, kept in `late_` until
// compact() merges it in.
DayIndex::Series& DayIndex::series_of(std::uint64_t key) { return series_[std::min<std::uint64_t>(key >> 48, kSeries - 1)]; }

void DayIndex::load(const std::string& path, std::uint64_t octets) {
  for (auto& s : series_) s.clear();
  late_.clear();
  std::ifstream in(path, std::ios::binary);
  if (!in) return;
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(octets));
  in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  buf.resize(static_cast<std::size_t>(in.gcount()));
  telemetry::Packet p;
  for (std::size_t pos = 0; pos < buf.size();) {
    const auto r = telemetry::decode(std::span(buf.data() + pos, buf.size() - pos), p);
    if (r.status != telemetry::DecodeStatus::ok) {
      throw std::runtime_error(path + ": octet " + std::to_string(pos) + " of the archive is not a valid packet (" +
                               std::string(telemetry::status_name(r.status)) + ")");
    }
    const std::uint64_t key = telemetry::packet_key(p.apid, p.time);
    series_of(key).emplace_back(key, telemetry::payload_hash(std::span(buf.data() + pos, r.octets)));
    pos += r.octets;
  }
  for (auto& s : series_)
    if (!std::is_sorted(s.begin(), s.end())) std::sort(s.begin(), s.end());
}

DayIndex::Verdict DayIndex::insert(std::uint64_t key, std::uint32_t content) {
  auto verdict = [&](std::uint32_t c) { return c == content ? Verdict::duplicate : Verdict::conflict; };
  Series& s = series_of(key);
  if (s.empty() || key > s.back().first) {
    if (!late_.empty()) {
      const auto l = late_.find(key);
      if (l != late_.end()) return verdict(l->second);
    }
    s.emplace_back(key, content);
    return Verdict::fresh;
  }
  const auto it = std::lower_bound(s.begin(), s.end(), std::pair{key, std::uint32_t{0}});
  if (it != s.end() && it->first == key) return verdict(it->second);
  const auto [r, fresh] = late_.emplace(key, content);
  return fresh ? Verdict::fresh : verdict(r->second);
}

void DayIndex::erase(std::uint64_t key) {
  if (late_.erase(key) > 0) return;
  Series& s = series_of(key);
  if (!s.empty() && s.back().first == key) {  // the batch's inserts are undone newest first
    s.pop_back();
    return;
  }
  const auto it = std::lower_bound(s.begin(), s.end(), std::pair{key, std::uint32_t{0}});
  if (it != s.end() && it->first == key) s.erase(it);
}

void DayIndex::compact() {
  if (late_.size() < kLateMax) return;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> late(late_.begin(), late_.end());
  std::sort(late.begin(), late.end());
  for (auto it = late.begin(); it != late.end();) {
    Series& s = series_of(it->first);
    auto end = it;
    while (end != late.end() && &series_of(end->first) == &s) ++end;
    const std::size_t n = s.size();
    s.insert(s.end(), it, end);
    std::inplace_merge(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(n), s.end());
    it = end;
  }
  late_.clear();
}

// ---- the service -------------------------------------------------------------------
nlohmann::json Ingest::Day::counts() const {
  return spool::counts_json(valid, duplicates, conflicts, gaps, missing_packets);
}
nlohmann::json Ingest::Day::rejected_json() const { return spool::rejected_json(rejected); }

Ingest::Ingest(const config::Config& c, zmq::context_t* shared)
    : Service(c, "ingest", c.endpoints.ingest, {}, {}, shared), live_(c), input_(ctx_, zmq::socket_type::pull) {
  fs::create_directories(c.paths.archive);
  fs::create_directories(c.paths.spool);
  // Bounded: a live-input frame of at most 1 MiB (a sender of more is disconnected), 256 queued.
  input_.set(zmq::sockopt::rcvhwm, 256);
  input_.set(zmq::sockopt::maxmsgsize, std::int64_t{1} << 20);
  if (!bus::is_local_endpoint(c.endpoints.input)) {
    if (!curve_) throw std::invalid_argument("endpoints.input " + c.endpoints.input + " is not on this host: it needs security.key");
    bus::make_curve_server(input_, curve_->own);  // the ground-station feed: admitted keys only
    input_watch_ = std::make_unique<bus::HandshakeWatch>(ctx_, input_, [](const std::string& what) {
      spdlog::warn("event=curve_unauthenticated service=ingest {}", what);
    });
  }
  input_.bind(c.endpoints.input);
  reader_options_ = spool::reader_options(c);
  mission_end_tai_ = reader_options_.mission_end_tai;
  for (const auto& d : store_.ingest_days()) {
    Day& day = days_[d.date];
    for (telemetry::Apid a : telemetry::kAllApids) {
      const std::string n(telemetry::apid_name(a));
      if (!d.counts.contains(n)) continue;
      const int k = telemetry::apid_index(a);
      day.valid[k] = d.counts[n].value("valid", std::uint64_t{0});
      day.duplicates[k] = d.counts[n].value("duplicates", std::uint64_t{0});
      day.conflicts[k] = d.counts[n].value("conflicts", std::uint64_t{0});
      day.gaps[k] = d.counts[n].value("gaps", std::uint64_t{0});
      day.missing_packets[k] = d.counts[n].value("missing_packets", std::uint64_t{0});
    }
    day.complete = d.complete;
    if (d.rejected.is_object())
      for (const auto& [why, n] : d.rejected.items()) day.rejected[why] = n.get<std::uint64_t>();
  }
  if (auto m = store_.cursor(name_, "max_time")) max_time_ = std::stod(*m);
  if (auto l = store_.cursor(name_, "live_rejected")) live_rejected_ = counts_by_reason(*l);
  if (auto r = store_.cursor(name_, "recent_time")) {
    const nlohmann::json j = nlohmann::json::parse(*r);
    for (auto it = j.begin(); it != j.end(); ++it) recent_admitted_.push_back(it->get<double>());
  }
  if (auto p = store_.cursor(name_, "pending_rejected")) pending_rejected_ = counts_by_reason(*p);
  for (const auto& f : store_.index_files()) index_seen_[f.path] = f.modified;  // read again only when changed
  repair_archives();
}

// An archive longer than its committed size holds an append whose transaction never
// committed (a crash, a power loss, a failure while undoing it): cut it back. Once this
// database tracks every archive's size (the cursor "archive_sizes", set at the first start),
// an archive with no committed size at all is a new day's first append that never committed:
// removed. Archives older than the tracking are taken as they are, once, and their sizes
// committed.
void Ingest::repair_archives() {
  for (const auto& [date, octets] : store_.archive_sizes()) committed_[date] = octets;
  const bool tracked = store_.cursor(name_, "archive_sizes").has_value();
  store::IngestBatch adopted;
  for (const auto& [date, path] : archive_days(cfg_.paths.archive)) {
    const auto size = fs::file_size(path);
    const auto it = committed_.find(date);
    if (it == committed_.end() && !tracked) {
      adopted.archive_octets.emplace_back(date, size);
    } else if (it == committed_.end()) {
      files::truncate_durable(path, 0);
      fs::remove(path);
      if (size > 0)
        spdlog::warn("event=archive_repaired date={} uncommitted_octets={} note=\"a new day's first append, never committed\"",
                   date, size);
    } else if (size > it->second) {
      files::truncate_durable(path, it->second);
      spdlog::warn("event=archive_repaired date={} uncommitted_octets={}", date, size - it->second);
    }
  }
  if (!tracked) {
    adopted.cursors.emplace_back("archive_sizes", "tracked");
    store_.commit_ingest(name_, adopted);
    for (const auto& [date, octets] : adopted.archive_octets) committed_[date] = octets;
  }
}

DayIndex& Ingest::index_of(const std::string& date) {
  auto it = index_.find(date);
  if (it == index_.end()) {
    // Built aside and kept only once whole: an archive that fails to load (a damaged octet)
    // leaves no half-built index for the next attempt to trust.
    DayIndex loaded;
    const auto c = committed_.find(date);
    loaded.load(cfg_.archive_file(date), c == committed_.end() ? 0 : c->second);
    DayIndex& d = index_[date] = std::move(loaded);
    while (index_.size() > kIndexDays && !index_lru_.empty()) {
      index_.erase(index_lru_.back());
      index_lru_.pop_back();
    }
    index_lru_.push_front(date);
    return d;
  }
  if (index_lru_.front() != date) {
    index_lru_.remove(date);
    index_lru_.push_front(date);
  }
  return it->second;
}

// Live input: octets as received, appended to the peer's spool segment (fsync'd) before anything
// else happens to them, so the spool path below treats them like any recorded file (see
// live_input.hpp). Refusals are counted: per day in the history (with the next batch's day, as
// rejects without a day are) and in total (cursor live_rejected, for /metrics), with the
// failed CURVE handshakes of the input.
void Ingest::take_live_input() {
  std::vector<zmq::message_t> frames;
  std::map<std::string, std::uint64_t> refused;
  // At most 1000 messages a round, so the stop flag and the spool are looked at in between.
  // At the disk bound nothing is received: the queue and then the senders wait (nothing is lost).
  if (live_.full()) log_.warn("input_backpressure", "endpoint={} live_on_disk={}: receiving paused until ingest catches up",
                              cfg_.endpoints.input, live_.on_disk());
  for (int n = 0; n < 1000 && !stop_requested() && !live_.full() &&
                  zmq::recv_multipart(input_, std::back_inserter(frames), zmq::recv_flags::dontwait);
       ++n) {
    std::string peer = "local";
    try {
      if (!frames.empty()) peer = frames.front().gets("Peer-Address");
    } catch (const zmq::error_t&) {  // inproc and ipc peers have no address
    }
    std::string why;
    const auto m = bus::decode(frames, &why);
    frames.clear();
    if (!m || m->topic != bus::topic::raw) {
      log_.warn("input_rejected", "endpoint={} peer={} reason={}", cfg_.endpoints.input, peer, m ? "topic " + m->topic : why);
      ++refused["live_frame"];
      continue;
    }
    why = live_.take(peer, m->payload.data(), m->payload.size());
    if (!why.empty()) {
      log_.warn("input_refused", "endpoint={} peer={} reason={} octets={} live_on_disk={}", cfg_.endpoints.input, peer, why,
                m->payload.size(), live_.on_disk());
      ++refused[why];
    }
  }
  live_.rotate_due();
  const std::uint64_t handshakes = input_watch_ ? input_watch_->failed() : 0;
  if (refused.empty() && handshakes == handshakes_counted_) return;
  for (const auto& [why, n] : refused) {
    pending_rejected_[why] += n;
    live_rejected_[why] += n;
  }
  live_rejected_["curve_unauthenticated"] += handshakes - handshakes_counted_;
  store::IngestBatch b;
  b.cursors = {{"pending_rejected", nlohmann::json(pending_rejected_).dump()}, {"live_rejected", nlohmann::json(live_rejected_).dump()}};
  store_.commit_ingest(name_, b);
  handshakes_counted_ = handshakes;
}

// Closed live segments that ingest has read to their end are archived: removed, with their cursors.
void Ingest::remove_consumed_segments(const std::vector<std::string>& files) {
  for (const auto& f : files) {
    const std::string name = fs::path(f).filename().string();
    if (!LiveInput::is_segment(name) || live_.is_open(name)) continue;
    std::error_code ec;
    const auto size = fs::file_size(f, ec);
    const auto offset = store_.cursor(name_, "offset:" + name);
    if (ec || !offset || std::stoull(*offset) != size) continue;
    fs::remove(f, ec);
    if (ec) continue;
    store_.delete_cursors(name_, {"offset:" + name, "ident:" + name});
    live_.removed(size);
    sizes_.erase(f);
    identified_.erase(f);
  }
}

// Index files arrive in their folder like telemetry in the spool: each new or
// rewritten file is read (format by content), its problems recorded and logged,
// and the other services told.
void Ingest::take_index_files() {
  std::error_code ec;
  if (!fs::is_directory(cfg_.paths.indices, ec)) return;
  for (const auto& e : fs::directory_iterator(cfg_.paths.indices)) {
    if (!e.is_regular_file()) continue;
    const std::string path = e.path().string();
    const std::string stamp = std::to_string(e.file_size()) + "@" +
                              std::to_string(e.last_write_time().time_since_epoch().count());
    if (index_seen_[path] == stamp) continue;
    attempt("index_file", path, [&] {
      auxdata::GeomagneticIndices probe;
      auxdata::IndexLoadReport r;
      try {
        r = probe.add_file(path);
      } catch (const std::exception& ex) {  // an unreadable file is recorded as such, not retried
        r.path = path;
        r.problems.push_back(ex.what());
      }
      for (const auto& p : r.problems) log_.warn("index_file_problem", "{}", p);
      store_.put_index_file({path, auxdata::format_name(r.format), static_cast<long>(r.values), r.problems, stamp, ""});
      index_seen_[path] = stamp;
      pub_.publish(bus::IndicesUpdated{path, auxdata::format_name(r.format), r.values, r.problem_count()});
    });
  }
}

void Ingest::work(const bus::Message*) {
  take_live_input();
  take_index_files();
  bool any = false;
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(cfg_.paths.spool, ec)) {
    if (e.is_regular_file() && e.path().filename().string()[0] != '.') files.push_back(e.path().string());
  }
  if (ec) throw std::runtime_error(cfg_.paths.spool + ": cannot list the spool folder: " + ec.message());
  std::sort(files.begin(), files.end());
  // Each file to its end before the next (days then complete in order, without
  // spurious late data); a file whose tail is held back stops the round. A file
  // that fails (unreadable, a batch that cannot be committed) backs off alone.
  bool held = false, failing = false;
  for (const auto& f : files) {
    failing |= !attempt("spool", fs::path(f).filename().string(), [&] {
      while (!stop_requested()) {
        const Read r = read_new_bytes(f);
        if (r == Read::none) break;
        any = true;
        publish_days(false);
        if (r == Read::held) {
          held = true;
          break;
        }
      }
    });
    if (held || stop_requested()) break;
  }
  remove_consumed_segments(files);
  const auto now = std::chrono::steady_clock::now();
  if (any) last_data_ = now;
  // An idle spool (replays) completes what has arrived, unless a file is failing (or backing
  // off): its day is partial, and its data are idle only because they cannot be taken.
  const bool idle = cfg_.ingest.idle_complete_s > 0 && !failing &&
                    now - last_data_ > std::chrono::duration<double>(cfg_.ingest.idle_complete_s);
  publish_days(idle);
}

// Completion (data well into the next day, or an idle spool) and late data, told to the
// other services; called after every committed batch, so that a day is calibrated while
// the next ones are still being read.
void Ingest::publish_days(bool idle) {
  for (auto& [date, d] : days_) {
    if (!d.complete && (max_time_ >= dates::tai(dates::next(date)) + cfg_.ingest.day_grace_s || idle)) {
      d.complete = true;
      d.dirty = true;
      complete_now_.insert(date);
    }
  }
  for (auto& [date, d] : days_) {
    if (!d.dirty) continue;
    if (d.complete) {
      // The gaps of the day's archive, as `fgmcal inspect` counts them on that file.
      telemetry::ReaderOptions ro;
      ro.reorder_window_s = 5.0;  // inspect's default
      telemetry::PacketReader reader(ro);
      try {
        telemetry::read_paths({cfg_.archive_file(date)}, reader);
        for (telemetry::Apid a : telemetry::kAllApids) {
          const auto k = static_cast<std::size_t>(telemetry::apid_index(a));
          d.gaps[k] = reader.stats().of(a).gaps;
          d.missing_packets[k] = reader.stats().of(a).missing_packets;
        }
      } catch (const std::exception& e) {
        spdlog::warn("event=archive_gaps_unread date={} error={}", date, e.what());
      }
    }
    store_.put_ingest_day({date, d.counts(), d.rejected_json(), d.complete, ""});
    d.dirty = false;
    if (complete_now_.count(date)) {
      pub_.publish(bus::DayComplete{date});
      spdlog::info("event=day_complete date={}", date);
      complete_now_.erase(date);
    } else if (d.complete) {
      pub_.publish(bus::LateData{date});
      spdlog::info("event=late_data date={}", date);
    }
  }
}

Ingest::Read Ingest::read_new_bytes(const std::string& path) {
  const std::string name = fs::path(path).filename().string(), key = "offset:" + name, ident_key = "ident:" + name;
  std::uint64_t offset = 0;
  if (auto v = store_.cursor(name_, key)) offset = std::stoull(*v);
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) return Read::none;
  // A file's identity is its content, not its name: one delivered again under the same name
  // (a gap filled, a longer or a shorter copy) is read again from its start, the duplicate
  // index judging each packet. Checked when its size or modification time changed.
  if (offset > 0) {
    const auto mtime = fs::last_write_time(path, ec);
    const auto known = identified_.find(path);
    if (known == identified_.end() || known->second != std::pair{size, mtime}) {
      const auto stored = store_.cursor(name_, ident_key);
      if (size < offset || (stored && *stored != spool::prefix_identity(path, offset))) {
        log_.warn("spool_file_changed", "file={} offset={} size={}: not the file read so far; read again from its start",
                  path, offset, size);
        offset = 0;
      } else {
        identified_[path] = {size, mtime};
      }
    }
  }
  if (size <= offset) return Read::none;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open the spool file");
  in.seekg(static_cast<std::streamoff>(offset));
  std::vector<std::uint8_t>& buf = batch_buf_;  // kept between batches: no fresh pages per batch
  buf.resize(std::min<std::uint64_t>(size - offset, kBatchOctets));
  in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  if (in.bad()) throw std::runtime_error(path + ": read error");
  buf.resize(static_cast<std::size_t>(in.gcount()));
  // A file that changed within the last second may still grow: leave its last two
  // packets' worth of octets for later, so no packet is cut in two. Changed: written
  // (its modification time) or seen to grow by this service within the second. A file
  // seen for the first time is judged by its modification time alone, so a file that
  // arrived whole is read to its end in one round.
  const auto now = std::chrono::steady_clock::now();
  const auto [seen_it, first_look] = sizes_.try_emplace(path, size, std::chrono::steady_clock::time_point{});
  auto& seen = seen_it->second;
  if (!first_look && seen.first != size) seen = {size, now};
  const auto written = fs::last_write_time(path, ec);
  const bool growing = now - seen.second < 1s || ec || fs::file_time_type::clock::now() - written < 1s;
  std::size_t usable = buf.size();
  const bool at_end = offset + buf.size() == size;
  if (growing && at_end) usable = buf.size() > 132 ? buf.size() - 132 : 0;
  if (usable == 0) return Read::held;

  // The batch: what it adds to each day, and the archive index entries it made (to undo).
  // Per day: packets to archive. The previous batch's buffers are emptied and reused.
  for (auto& [date, bytes] : batch_out_) {
    bytes.clear();
    if (out_spare_.size() < 4) out_spare_.push_back(std::move(bytes));
  }
  batch_out_.clear();
  auto& out = batch_out_;
  std::map<std::string, Day> delta;
  std::vector<std::pair<const std::string*, std::uint64_t>> inserted;  // the day (a key of delta), the packet
  double batch_max_time = max_time_;
  std::string batch_last_date = last_date_;
  std::vector<std::uint8_t> encoded;
  dates::DateOf date_of;
  // Nothing is measured in the future: the batch's mission window ends at the wall clock plus a margin.
  reader_options_.mission_end_tai = std::min(mission_end_tai_, dates::tai(time::now_utc()) + cfg_.ingest.max_future_s);
  std::deque<double> recent = recent_admitted_;  // the stream's recent time, this batch's packets added
  telemetry::PacketReader reader(reader_options_, [&](const telemetry::Packet& p) {
    const double t = static_cast<double>(p.time.coarse) + p.time.fine / 65536.0;
    recent.push_back(t);
    if (recent.size() > kRecentTags) recent.pop_front();
    const std::string& date = date_of(t);
    encoded.clear();
    telemetry::encode(p, encoded);
    const std::uint64_t k = telemetry::packet_key(p.apid, p.time);
    const int a = telemetry::apid_index(p.apid);
    const auto day_it = delta.try_emplace(date).first;
    Day& d = day_it->second;
    switch (index_of(date).insert(k, telemetry::payload_hash(encoded))) {
      case DayIndex::Verdict::duplicate: ++d.duplicates[a]; return;
      case DayIndex::Verdict::conflict:
        ++d.conflicts[a];
        log_.warn("packet_conflict", "file={} apid={} time={}: an archived packet has this time tag and another payload",
                  path, telemetry::apid_name(p.apid), time::TaiTime::from_cuc(p.time).iso_utc(6));
        return;
      case DayIndex::Verdict::fresh: break;
    }
    inserted.emplace_back(&day_it->first, k);
    auto [o_it, new_out] = out.try_emplace(date);
    auto& o = o_it->second;
    if (new_out) {
      if (!out_spare_.empty()) {
        o = std::move(out_spare_.back());
        out_spare_.pop_back();
      }
      o.reserve(usable);  // a batch's packets of one day are at most its octets
    }
    o.insert(o.end(), encoded.begin(), encoded.end());
    ++d.valid[a];
    batch_last_date = date;
    batch_max_time = std::max(batch_max_time, t);
  }, [&](const telemetry::RejectEvent& e) {
    if (e.conflict) {
      log_.warn("packet_conflict", "file={} offset={}: a packet with the time tag of another and another payload", path,
                offset + e.offset);
    } else {
      // The reader reports a payload with non-finite values as status ok (its header and CRC are).
      log_.warn("packet_rejected", "file={} offset={} reason={}", path, offset + e.offset,
                e.reason == telemetry::DecodeStatus::ok ? "non_finite" : telemetry::status_name(e.reason));
    }
  });
  // Judged against the stream's persisted recent time: a small file far from it (a stray or
  // forged pass) is rejected as `time` instead of making a day of its own.
  const std::vector<double> seed(recent_admitted_.begin(), recent_admitted_.end());
  reader.seed_recent(seed);
  try {
    reader.feed(std::span(buf.data(), usable), path);
    // At the end of a file that no longer grows, a cut packet is truncated for good;
    // otherwise the octets of an incomplete packet wait for the next read.
    if (at_end && !growing) reader.end_source();
    reader.release_decoded();
  } catch (...) {
    for (auto u = inserted.rbegin(); u != inserted.rend(); ++u) index_of(*u->first).erase(u->second);  // newest first
    throw;
  }
  const std::size_t consumed = usable - reader.unconsumed_octets();
  // What the reader itself dropped: its duplicates and conflicts by APID on the batch's last
  // day; a rejected stretch has no trustworthy time tag and is counted there too.
  const auto& st = reader.stats();
  auto pending = pending_rejected_;
  if (batch_last_date.empty()) {  // no day yet: counted on the next batch's
    for (const auto& [why, n] : st.rejected.by_reason())
      if (n > 0) pending[why] += n;
  } else {
    Day& d = delta[batch_last_date];
    for (const auto& [why, n] : pending) d.rejected[why] += n;
    pending.clear();
    for (telemetry::Apid a : telemetry::kAllApids) {
      d.duplicates[telemetry::apid_index(a)] += st.of(a).duplicates;
      d.conflicts[telemetry::apid_index(a)] += st.of(a).conflicts;
    }
    for (const auto& [why, n] : st.rejected.by_reason())
      if (n > 0) d.rejected[why] += n;
  }

  // Commit: the appends (fsync'd), then one transaction; undone together on any failure.
  store::IngestBatch batch;
  std::vector<std::pair<std::string, std::uint64_t>> appended;  // date, size before
  std::map<std::string, Day> after;
  for (const auto& [date, d] : delta) {
    Day n = days_.count(date) ? days_.at(date) : Day{};
    for (int k = 0; k < 6; ++k) {
      n.valid[k] += d.valid[k];
      n.duplicates[k] += d.duplicates[k];
      n.conflicts[k] += d.conflicts[k];
    }
    for (const auto& [why, c] : d.rejected) n.rejected[why] += c;
    after[date] = n;
    batch.days.push_back({date, n.counts(), n.rejected_json(), n.complete, ""});
  }
  try {
    for (const auto& [date, bytes] : out) {
      const std::string f = cfg_.archive_file(date);
      const std::uint64_t before = committed_.count(date) ? committed_.at(date) : 0;
      std::error_code e2;
      const auto on_disk = fs::exists(f, e2) ? fs::file_size(f, e2) : 0;
      if (on_disk > before) files::truncate_durable(f, before);  // an earlier undo that did not finish
      appended.emplace_back(date, before);
      files::append_durable(f, bytes.data(), bytes.size());
      batch.archive_octets.emplace_back(date, before + bytes.size());
    }
    batch.cursors = {{key, std::to_string(offset + consumed)},
                     {ident_key, spool::prefix_identity(path, offset + consumed)},
                     {"max_time", std::to_string(batch_max_time)}};
    if (pending != pending_rejected_) batch.cursors.emplace_back("pending_rejected", nlohmann::json(pending).dump());
    if (recent != recent_admitted_) batch.cursors.emplace_back("recent_time", nlohmann::json(recent).dump());
    fault::point("ingest.appended");  // the archive appended, the store not yet committed
    store_.commit_ingest(name_, batch);
    if (!batch.days.empty()) unit_done("ingest_batch", batch.days.back().date);
  } catch (...) {
    for (const auto& [date, before] : appended) {
      try {
        files::truncate_durable(cfg_.archive_file(date), before);
      } catch (const std::exception& e) {  // repaired before the next append, or at start-up
        log_.warn("archive_undo_failed", "date={} error={}", date, e.what());
      }
    }
    for (auto u = inserted.rbegin(); u != inserted.rend(); ++u) index_of(*u->first).erase(u->second);  // newest first
    throw;
  }
  // Committed: the in-memory state follows.
  for (auto& [date, n] : after) {
    const bool was_complete = days_[date].complete;
    n.complete = was_complete;
    n.dirty = was_complete && out.count(date);  // late data for a completed day
    days_[date] = n;
    index_of(date).compact();
  }
  for (const auto& [date, octets] : batch.archive_octets) committed_[date] = octets;
  max_time_ = batch_max_time;
  last_date_ = batch_last_date;
  recent_admitted_ = std::move(recent);
  pending_rejected_ = std::move(pending);
  for (const auto& [date, bytes] : out) pub_.send_packets(bytes, dates::tai(date));
  if (consumed == 0) return Read::held;
  return consumed < buf.size() ? (at_end ? Read::held : Read::all) : Read::all;
}

}  // namespace fgmcal::pipeline
