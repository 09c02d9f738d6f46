// The ingest service (see ingest.hpp).
#include "fgmcal/pipeline/ingest.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <span>
#include <zmq_addon.hpp>

#include "dates.hpp"
#include "fgmcal/auxdata/indices.hpp"
#include "fgmcal/core/files.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::pipeline {
namespace fs = std::filesystem;
using namespace std::chrono_literals;

Ingest::Ingest(const config::Config& c, zmq::context_t* shared)
    : Service(c, "ingest", c.endpoints.ingest, {}, {}, shared), input_(ctx_, zmq::socket_type::pull) {
  fs::create_directories(c.paths.archive);
  fs::create_directories(c.paths.spool);
  input_.set(zmq::sockopt::rcvhwm, 1000);
  input_.bind(c.endpoints.input);
  for (const auto& d : store_.ingest_days()) {
    for (telemetry::Apid a : telemetry::kAllApids) {
      const std::string n(telemetry::apid_name(a));
      if (d.counts.contains(n)) days_[d.date].valid[telemetry::apid_index(a)] = d.counts[n].value("valid", std::uint64_t{0});
    }
    days_[d.date].complete = d.complete;
    if (d.rejected.is_object() && !d.rejected.empty()) days_[d.date].rejected = d.rejected;
  }
  if (auto m = store_.cursor(name_, "max_time")) max_time_ = std::stod(*m);
  for (const auto& f : store_.index_files()) index_seen_[f.path] = f.modified;  // read again only when changed
}

// Live input: octets as received, appended to a spool file (fsync'd) before anything else
// happens to them, so the spool path below treats them like any recorded file.
void Ingest::take_live_input() {
  std::vector<zmq::message_t> frames;
  while (zmq::recv_multipart(input_, std::back_inserter(frames), zmq::recv_flags::dontwait)) {
    std::string why;
    const auto m = bus::decode(frames, &why);
    frames.clear();
    if (!m || m->topic != bus::topic::raw) {
      log_.warn("input_rejected", "endpoint={} reason={}", cfg_.endpoints.input, m ? "topic " + m->topic : why);
      continue;
    }
    files::append_durable((fs::path(cfg_.paths.spool) / "live_input.bin").string(), m->payload.data(), m->payload.size());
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
    index_seen_[path] = stamp;
    auxdata::GeomagneticIndices probe;
    auxdata::IndexLoadReport r;
    try {
      r = probe.add_file(path);
    } catch (const std::exception& ex) {
      r.path = path;
      r.problems.push_back(ex.what());
    }
    for (const auto& p : r.problems) log_.warn("index_file_problem", "{}", p);
    store_.put_index_file({path, auxdata::format_name(r.format), static_cast<long>(r.values), r.problems, stamp, ""});
    pub_.publish(bus::IndicesUpdated{path, auxdata::format_name(r.format), r.values, r.problems.size()});
  }
}

void Ingest::work(const bus::Message*) {
  take_live_input();
  take_index_files();
  bool any = false;
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(cfg_.paths.spool)) {
    if (e.is_regular_file() && e.path().filename().string()[0] != '.') files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  // Each file to its end before the next (days then complete in order, without
  // spurious late data); a file whose tail is held back stops the round.
  bool held = false;
  for (const auto& f : files) {
    while (!stop_requested()) {
      const Read r = read_new_bytes(f);
      if (r == Read::none) break;
      any = true;
      if (r == Read::held) {
        held = true;
        break;
      }
    }
    if (held) break;
  }
  const auto now = std::chrono::steady_clock::now();
  if (any) last_data_ = now;
  // Completion: data well into the next day, or an idle spool (replays).
  const bool idle = cfg_.ingest.idle_complete_s > 0 &&
                    now - last_data_ > std::chrono::duration<double>(cfg_.ingest.idle_complete_s);
  for (auto& [date, d] : days_) {
    if (!d.complete && (max_time_ >= dates::tai(dates::next(date)) + cfg_.ingest.day_grace_s || idle)) {
      d.complete = true;
      d.dirty = true;
      complete_now_.insert(date);
    }
  }
  for (auto& [date, d] : days_) {
    if (!d.dirty) continue;
    store_.put_ingest_day({date, d.counts(), d.rejected, d.complete, ""});
    d.dirty = false;
    if (complete_now_.count(date)) {
      pub_.publish(bus::DayComplete{date});
      spdlog::info("event=day_complete date={}", date);
    } else if (d.complete) {
      pub_.publish(bus::LateData{date});
      spdlog::info("event=late_data date={}", date);
    }
  }
  complete_now_.clear();
}

Ingest::Read Ingest::read_new_bytes(const std::string& path) {
  const std::string key = "offset:" + fs::path(path).filename().string();
  std::uint64_t offset = 0;
  if (auto v = store_.cursor(name_, key)) offset = std::stoull(*v);
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec || size <= offset) return Read::none;
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(offset));
  std::vector<std::uint8_t> buf(std::min<std::uint64_t>(size - offset, 8u << 20));
  in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  buf.resize(static_cast<std::size_t>(in.gcount()));
  // A file whose size changed within the last second may still grow: leave its
  // last two packets' worth of octets for later, so no packet is cut in two.
  auto& seen = sizes_[path];
  const auto now = std::chrono::steady_clock::now();
  if (seen.first != size) seen = {size, now};
  const bool growing = now - seen.second < 1s;
  std::size_t usable = buf.size();
  const bool at_end = offset + buf.size() == size;
  if (growing && at_end) usable = buf.size() > 132 ? buf.size() - 132 : 0;
  if (usable == 0) return Read::held;
  std::map<std::string, std::vector<std::uint8_t>> out;  // per day: accepted packets
  std::vector<std::uint8_t> published;
  telemetry::ReaderOptions ro;
  ro.reorder_window_s = cfg_.ingest.reorder_window_s;
  telemetry::PacketReader reader(ro, [&](const telemetry::Packet& p) {
    const double t = static_cast<double>(p.time.coarse) + p.time.fine / 65536.0;
    const std::string date = dates::of_tai(t);
    telemetry::encode(p, out[date]);
    Day& day = days_[date];
    ++day.valid[telemetry::apid_index(p.apid)];
    day.dirty = true;
    last_date_ = date;
    max_time_ = std::max(max_time_, t);
  }, [&](const telemetry::RejectEvent& e) {
    log_.warn("packet_rejected", "file={} offset={} reason={}", path, offset + e.offset, telemetry::status_name(e.reason));
  });
  reader.feed(std::span(buf.data(), usable), path);
  // At the end of a file that no longer grows, a cut packet is truncated for good;
  // otherwise the octets of an incomplete packet wait for the next read.
  if (at_end && !growing) reader.end_source();
  const std::size_t consumed = usable - reader.unconsumed_octets();
  reader.release_decoded();
  // Accepted packets are durable before the offset moves (fsync), so a crash repeats at most this batch,
  // whose duplicates every reader downstream drops.
  for (const auto& [date, bytes] : out) {
    files::append_durable(cfg_.archive_file(date), bytes.data(), bytes.size());
    pub_.send(bus::topic::packets, bytes, dates::tai(date));
    if (days_[date].complete) days_[date].dirty = true;  // late data for a completed day
  }
  // A rejected stretch has no trustworthy time tag: it is counted on the day of
  // the batch's last accepted packet (the day its file or stream was bringing).
  const auto& st = reader.stats();
  if (st.rejected.total() > 0 && !last_date_.empty()) {
    auto& r = days_[last_date_].rejected;
    r["crc"] = r.value("crc", std::uint64_t{0}) + st.rejected.crc;
    r["length"] = r.value("length", std::uint64_t{0}) + st.rejected.length;
    r["version"] = r.value("version", std::uint64_t{0}) + st.rejected.version;
    r["apid"] = r.value("apid", std::uint64_t{0}) + st.rejected.apid;
    r["truncated"] = r.value("truncated", std::uint64_t{0}) + st.rejected.truncated;
    r["non_finite"] = r.value("non_finite", std::uint64_t{0}) + st.rejected.non_finite;
    days_[last_date_].dirty = true;
  }
  store_.set_cursor(name_, key, std::to_string(offset + consumed));
  store_.set_cursor(name_, "max_time", std::to_string(max_time_));
  if (consumed == 0) return Read::held;
  return consumed < buf.size() ? (at_end ? Read::held : Read::all) : Read::all;
}


}  // namespace fgmcal::pipeline
