// The four services (see services.hpp for the design).
#include "fgmcal/pipeline/services.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <csignal>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <thread>
#include <zmq_addon.hpp>

#include "fgmcal/bus/bus.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/geomag/io.hpp"
#include "fgmcal/store/store.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::pipeline {
namespace fs = std::filesystem;
using namespace std::chrono_literals;

namespace {

constexpr const char* kSoftware = "fgmcal 0.1.0";

// Logs an event at most `per_minute` times a minute; the suppressed count is
// reported with the next one let through.
class RateLimited {
 public:
  explicit RateLimited(double per_minute) : per_minute_(per_minute) {}
  template <class... A>
  void warn(const std::string& event, fmt::format_string<A...> f, A&&... a) {
    auto& s = state_[event];
    const auto now = std::chrono::steady_clock::now();
    if (now - s.window > 60s) {
      s.window = now;
      s.count = 0;
    }
    if (++s.count <= per_minute_) {
      spdlog::warn("event={} suppressed={} {}", event, s.suppressed, fmt::format(f, std::forward<A>(a)...));
      s.suppressed = 0;
    } else {
      ++s.suppressed;
    }
  }

 private:
  struct State {
    std::chrono::steady_clock::time_point window{};
    double count = 0;
    std::uint64_t suppressed = 0;
  };
  double per_minute_;
  std::map<std::string, State> state_;
};

std::string date_of_tai(double t) { return dataset::utc_date(t); }

double tai_of_date(const std::string& date) { return time::TaiTime::parse_iso_utc(date).seconds_since_1958(); }

std::string next_date(const std::string& date) { return date_of_tai(tai_of_date(date) + 86400.0 + 1.0); }

std::string archive_file(const config::Config& c, const std::string& date) {
  return (fs::path(c.paths.archive) / ("MSS1A_" + date + ".bin")).string();
}

std::string model_dir(const config::Config& c) {
  if (!c.paths.models.empty()) return c.paths.models;
  if (const char* env = std::getenv("FGMCAL_DATA_DIR")) return (fs::path(env) / "models").string();
  return std::string(FGMCAL_SOURCE_DIR) + "/config/models";
}

geomag::FieldModel load_model(const config::Config& c) {
  geomag::FieldModel m;
  for (const auto& f : c.euler.models) {
    m.add(geomag::read_model(f.find('/') == std::string::npos ? (fs::path(model_dir(c)) / f).string() : f));
  }
  return m;
}

// Common plumbing: store, bus, heartbeats, the loop.
class Base : public Service {
 public:
  Base(const config::Config& c, const char* name, const std::string& pub_endpoint, std::vector<std::string> subs,
       std::vector<std::string> topics)
      : cfg_(c), name_(name), store_(c.paths.database), log_(c.logging.max_repeats_per_minute),
        pub_(ctx_, pub_endpoint, name), sub_(ctx_, subs, with_heartbeat(std::move(topics), subs)), peers_(subs.size()) {}

  // Upstream services' heartbeats are followed, to report a silent peer.
  static std::vector<std::string> with_heartbeat(std::vector<std::string> t, const std::vector<std::string>& subs) {
    if (!subs.empty()) t.emplace_back(bus::topic::heartbeat);
    return t;
  }

  int run() override {
    spdlog::info("event=start service={} config_hash={}", name_, cfg_.hash());
    auto last_hb = std::chrono::steady_clock::now() - 1h;
    while (!stop_requested()) {
      const auto m = sub_.receive(std::chrono::milliseconds(cfg_.ingest.poll_ms));
      const auto now = std::chrono::steady_clock::now();
      if (m) heard_[m->header.producer] = now;
      if (m && m->topic == bus::topic::heartbeat) continue;
      try {
        work(m ? &*m : nullptr);
      } catch (const std::exception& e) {
        log_.warn("work_failed", "service={} error={}", name_, e.what());
      }
      // A peer not heard for five heartbeat periods is reported (once a minute at most).
      const auto silent = std::chrono::duration<double>(5.0 * cfg_.endpoints.heartbeat_s);
      if (peers_ > 0 && now - started_ > silent) {
        if (heard_.empty()) log_.warn("peer_silent", "service={} no upstream heartbeat yet", name_);
        for (const auto& [peer, t] : heard_) {
          if (now - t > silent) log_.warn("peer_silent", "service={} peer={} silent_s={:.0f}", name_, peer,
                                          std::chrono::duration<double>(now - t).count());
        }
      }
      if (now - last_hb > std::chrono::duration<double>(cfg_.endpoints.heartbeat_s)) {
        pub_.send_json(bus::topic::heartbeat, {{"state", "up"}, {"service", name_}});
        last_hb = now;
      }
    }
    finish();
    spdlog::info("event=stop service={}", name_);
    return 0;
  }

 protected:
  virtual void work(const bus::Message* m) = 0;
  virtual void finish() {}
  config::Config cfg_;
  std::string name_;
  store::Store store_;
  RateLimited log_;
  zmq::context_t ctx_;
  bus::Publisher pub_;
  bus::Subscriber sub_;
  std::size_t peers_;
  std::map<std::string, std::chrono::steady_clock::time_point> heard_;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
};

// ---- ingest ------------------------------------------------------------------
class Ingest final : public Base {
 public:
  explicit Ingest(const config::Config& c)
      : Base(c, "ingest", c.endpoints.ingest, {}, {}), input_(ctx_, zmq::socket_type::pull) {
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

 private:
  struct Day {
    std::array<std::uint64_t, 6> valid{};  // per APID, in the order of kAllApids
    nlohmann::json rejected = {{"crc", 0}, {"length", 0}, {"version", 0}, {"apid", 0}, {"truncated", 0}, {"non_finite", 0}};
    bool complete = false;
    bool dirty = false;
    [[nodiscard]] nlohmann::json counts() const {
      nlohmann::json j = nlohmann::json::object();
      for (telemetry::Apid a : telemetry::kAllApids) j[std::string(telemetry::apid_name(a))] = {{"valid", valid[telemetry::apid_index(a)]}};
      return j;
    }
  };

  // Live input: octets as received, appended to a spool file (fsync'd) before anything else
  // happens to them, so the spool path below treats them like any recorded file.
  void take_live_input() {
    std::vector<zmq::message_t> frames;
    while (zmq::recv_multipart(input_, std::back_inserter(frames), zmq::recv_flags::dontwait)) {
      std::string why;
      const auto m = bus::decode(frames, &why);
      frames.clear();
      if (!m || m->topic != bus::topic::raw) {
        log_.warn("input_rejected", "endpoint={} reason={}", cfg_.endpoints.input, m ? "topic " + m->topic : why);
        continue;
      }
      const std::string f = (fs::path(cfg_.paths.spool) / "live_input.bin").string();
      const int fd = ::open(f.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd < 0) throw std::runtime_error(f + ": cannot open");
      const ssize_t w = ::write(fd, m->payload.data(), m->payload.size());
      ::fsync(fd);
      ::close(fd);
      if (w != static_cast<ssize_t>(m->payload.size())) throw std::runtime_error(f + ": short write");
    }
  }

  // Index files arrive in their folder like telemetry in the spool: each new or
  // rewritten file is read (format by content), its problems recorded and logged,
  // and the other services told.
  void take_index_files() {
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
      pub_.send_json(bus::topic::indices,
                     {{"path", path}, {"format", auxdata::format_name(r.format)}, {"values", r.values}, {"problems", r.problems.size()}});
    }
  }

  void work(const bus::Message*) override {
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
      if (!d.complete && (max_time_ >= tai_of_date(next_date(date)) + cfg_.ingest.day_grace_s || idle)) {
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
        pub_.send_json(bus::topic::day_complete, {{"date", date}});
        spdlog::info("event=day_complete date={}", date);
      } else if (d.complete) {
        pub_.send_json(bus::topic::late_data, {{"date", date}});
        spdlog::info("event=late_data date={}", date);
      }
    }
    complete_now_.clear();
  }

  enum class Read { none, all, held };

  Read read_new_bytes(const std::string& path) {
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
      const std::string date = date_of_tai(t);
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
      const std::string f = archive_file(cfg_, date);
      const int fd = ::open(f.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd < 0) throw std::runtime_error(f + ": cannot open archive file");
      std::size_t done = 0;
      while (done < bytes.size()) {
        const ssize_t w = ::write(fd, bytes.data() + done, bytes.size() - done);
        if (w <= 0) {
          ::close(fd);
          throw std::runtime_error(f + ": write failed");
        }
        done += static_cast<std::size_t>(w);
      }
      ::fsync(fd);
      ::close(fd);
      pub_.send(bus::topic::packets, bytes, tai_of_date(date));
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

  std::map<std::string, Day> days_;
  std::map<std::string, std::pair<std::uintmax_t, std::chrono::steady_clock::time_point>> sizes_;  // size, since when
  std::set<std::string> complete_now_;
  std::string last_date_;  // day of the last accepted packet
  double max_time_ = 0.0;
  std::chrono::steady_clock::time_point last_data_ = std::chrono::steady_clock::now();
  zmq::socket_t input_;
  std::map<std::string, std::string> index_seen_;  // path → size@mtime read last
};

// ---- scalar --------------------------------------------------------------------
class Scalar final : public Base {
 public:
  explicit Scalar(const config::Config& c)
      : Base(c, "scalar", c.endpoints.scalar, {c.endpoints.ingest}, {bus::topic::day_complete, bus::topic::late_data}),
        pre_(auxdata::Preflight::read(c.paths.preflight)) {
    o_.scalar.time_shift = c.scalar.time_shift;
    o_.scalar.hk_coupling = c.scalar.hk_coupling;
    o_.scalar.temperature_terms = c.scalar.temperature_terms;
    o_.scalar.huber_k = c.scalar.huber_k;
    o_.scalar.min_pairs = c.scalar.min_pairs;
  }

 private:
  void work(const bus::Message*) override {
    for (const auto& d : store_.ingest_days()) {
      if (stop_requested()) return;
      if (!d.complete) continue;
      const auto s = store_.scalar(d.date);
      if (s && s->computed_utc >= d.updated_utc) continue;
      // A day and its neighbours' edges are in the day's archive file.
      const auto data = dataset::load({archive_file(cfg_, d.date)});
      const double day = time::TaiTime::parse_iso_utc(d.date).mjd2000_utc();
      const calib::DayResult r = calib::calibrate_day(data, pre_, o_, day);
      nlohmann::json rec = calib::day_json(r, o_.scalar);
      store_.put_scalar({d.date, rec, kSoftware, cfg_.hash(), store::now_utc()});
      pub_.send_json(bus::topic::scalar_done, {{"date", d.date}, {"usable", r.fit.usable}});
      spdlog::info("event=scalar_done date={} usable={} rms_nT={:.4f}", d.date, r.fit.usable, r.fit.rms_nT);
    }
  }
  auxdata::Preflight pre_;
  calib::DailyOptions o_;
};

// ---- euler -----------------------------------------------------------------------
class Euler final : public Base {
 public:
  explicit Euler(const config::Config& c)
      : Base(c, "euler", c.endpoints.euler, {c.endpoints.scalar, c.endpoints.ingest},
             {bus::topic::scalar_done, bus::topic::indices}),
        pre_(auxdata::Preflight::read(c.paths.preflight)), model_(load_model(c)) {
    o_.segment_days = c.euler.segment_days;
    o_.selection = euler::Selection::preset(c.euler.selection);
    o_.selection_name = c.euler.selection;
    o_.euler.external_dst = c.euler.external == "dst";
    o_.geometry.model_nmax = c.euler.model_nmax;
  }

 private:
  void work(const bus::Message*) override {
    const auto scal = store_.scalar_days();
    if (scal.empty()) return;
    std::map<std::string, std::string> computed;  // date → computed_utc
    for (const auto& s : scal) computed[s.date] = s.computed_utc;
    std::map<std::string, std::string> done;  // segment start → computed_utc
    for (const auto& e : store_.euler_segments()) done[e.start_utc] = e.computed_utc;
    // Index files read after a segment was computed may change its selection: recompute then.
    std::string indices_changed;
    for (const auto& f : store_.index_files()) indices_changed = std::max(indices_changed, f.checked_utc);
    bool computed_any = false;
    const double first = time::TaiTime::parse_iso_utc(scal.front().date).mjd2000_utc();
    const double last = time::TaiTime::parse_iso_utc(scal.back().date).mjd2000_utc() + 1.0;
    for (double a = first; a + o_.segment_days <= last + 1e-9; a += o_.segment_days) {
      if (stop_requested()) return;
      const double b = a + o_.segment_days;
      std::vector<std::string> dates;
      std::string newest;
      bool all = true;
      for (double d = a; d < b - 1e-9; d += 1.0) {
        const std::string date = date_of_tai(time::TaiTime::from_mjd2000_utc(d).seconds_since_1958() + 1.0);
        dates.push_back(date);
        const auto it = computed.find(date);
        if (it == computed.end()) {
          all = false;
          break;
        }
        newest = std::max(newest, it->second);
      }
      if (!all) continue;
      const std::string start = time::TaiTime::from_mjd2000_utc(a).iso_utc(0);
      const auto it = done.find(start);
      if (it != done.end() && it->second >= newest && it->second >= indices_changed) continue;
      run_segment(a, b, dates, start);
      computed_any = true;
    }
    if (computed_any) store_periodograms();
  }

  // The periodogram of each angle's series so far (usable segments, at their mid-times).
  void store_periodograms() {
    std::vector<double> t;
    std::array<std::vector<double>, 3> y;
    for (const auto& e : store_.euler_segments()) {
      if (!e.record.value("usable", false)) continue;
      t.push_back(0.5 * (time::TaiTime::parse_iso_utc(e.start_utc).mjd2000_utc() +
                         time::TaiTime::parse_iso_utc(e.end_utc).mjd2000_utc()));
      for (int k = 0; k < 3; ++k) y[k].push_back(e.record["euler_deg"][k].get<double>());
    }
    if (t.size() < 6) return;
    const double span = t.back() - t.front();
    const char* names[3] = {"alpha", "beta", "gamma"};
    for (int k = 0; k < 3; ++k) {
      const euler::Periodogram p = euler::lomb_scargle(t, y[k], std::max(2.5 * o_.segment_days, 2.0), std::max(span, 3.0 * o_.segment_days));
      store_.put_periodogram({names[k], static_cast<long>(t.size()), p.period_days, p.power, p.false_alarm, ""});
    }
  }

  void run_segment(double a, double b, const std::vector<std::string>& dates, const std::string& start) {
    std::vector<std::string> files;
    for (const auto& d : dates) files.push_back(archive_file(cfg_, d));
    const auto data = dataset::load(files);
    euler::ScalarByDay scalar;
    for (const auto& d : dates) {
      const auto s = store_.scalar(d);
      if (s) {
        const auto m = euler::scalar_by_day(nlohmann::json::array({s->record}));
        scalar.insert(m.begin(), m.end());
      }
    }
    auxdata::GeomagneticIndices idx;
    for (const auto& r : idx.add_folder(cfg_.paths.indices)) {
      for (const auto& p : r.problems) log_.warn("index_file_problem", "{}", p);
    }
    const euler::SegmentResult seg = euler::run_segment(data, scalar, pre_, model_, idx, a, b, o_, nullptr, nullptr, nullptr);
    const nlohmann::json rec = euler::segment_json(seg);
    store_.put_euler({start, rec["end_utc"], rec, rec.value("residuals", nlohmann::json::object()), kSoftware, cfg_.hash(),
                      store::now_utc()});
    pub_.send_json(bus::topic::euler_done, {{"start_utc", start}, {"usable", seg.fit.usable}});
    spdlog::info("event=euler_done start={} usable={} alpha={:.7f} beta={:.7f} gamma={:.7f}", start, seg.fit.usable,
                 seg.fit.euler_deg[0], seg.fit.euler_deg[1], seg.fit.euler_deg[2]);
  }
  auxdata::Preflight pre_;
  geomag::FieldModel model_;
  euler::RunOptions o_;
};

// ---- products --------------------------------------------------------------------
class Products final : public Base {
 public:
  explicit Products(const config::Config& c)
      : Base(c, "products", c.endpoints.products, {c.endpoints.euler, c.endpoints.scalar},
             {bus::topic::euler_done, bus::topic::scalar_done}),
        pre_(auxdata::Preflight::read(c.paths.preflight)), model_(load_model(c)) {
    fs::create_directories(c.paths.products);
  }

 private:
  void work(const bus::Message*) override {
    const auto segs = store_.euler_segments();
    std::map<std::string, store::ProductRecord> have;
    for (const auto& p : store_.products()) have[p.date] = p;
    for (const auto& s : store_.scalar_days()) {
      if (stop_requested()) return;
      if (!s.record.value("usable", false)) continue;
      // The Euler segment holding the day.
      const store::EulerRecord* seg = nullptr;
      for (const auto& e : segs) {
        if (e.start_utc.substr(0, 10) <= s.date && s.date < e.end_utc.substr(0, 10) && e.record.value("usable", false)) seg = &e;
      }
      if (!seg) continue;
      const long version = store_.calibration_version(s.date, s.computed_utc, seg->start_utc, seg->computed_utc);
      const auto it = have.find(s.date);
      if (it != have.end() && it->second.calibration_version == version) continue;
      write_day(s, *seg, version);
    }
  }

  void write_day(const store::ScalarRecord& s, const store::EulerRecord& e, long version) {
    const auto data = dataset::load({archive_file(cfg_, s.date)});
    const auto scalar = euler::scalar_by_day(nlohmann::json::array({s.record}));
    auxdata::GeomagneticIndices idx;
    idx.add_folder(cfg_.paths.indices);
    euler::GeometryStats st;
    euler::GeometryOptions go;
    go.model_nmax = cfg_.euler.model_nmax;
    const double t0 = tai_of_date(s.date);
    const auto samples = euler::build_samples(data, scalar, pre_, model_, idx, t0, t0 + 86400.0, go, st);
    const auto eul = e.record["euler_deg"].get<std::array<double, 3>>();
    constexpr double d = 3.14159265358979323846 / 180.0;
    const euler::Mat3 R = rotation::dcm_from_euler323({eul[0] * d, eul[1] * d, eul[2] * d});
    const std::string path = (fs::path(cfg_.paths.products) / ("MSS1A_FGM_CAL_" + s.date + ".csv")).string();
    const std::string tmp = path + ".part";
    {
      std::ofstream out(tmp);
      out << "# MSS-1A FGM calibrated data, " << s.date << "; calibration version " << version << " (scalar "
          << s.computed_utc << ", Euler segment " << e.start_utc << " computed " << e.computed_utc << "), " << kSoftware
          << "\n";
      out << "time_utc,mjd2000,lat_deg,lon_deg,r_km,B_FGM_1,B_FGM_2,B_FGM_3,B_N,B_E,B_C,F,dB_N,dB_E,dB_C,flags,calibration_version\n";
      char line[512];
      for (const auto& x : samples) {
        const frames::Spherical sp = frames::spherical_from_cartesian(x.r_itrf_m);
        const euler::Mat3 nec = frames::dcm_nec_from_itrf(sp);
        const euler::Vec3 b = nec * (x.dcm_asc_itrf.transpose() * (R.transpose() * x.b_fgm));
        const euler::Vec3 m = nec * x.b_model_itrf;
        const auto w = static_cast<std::int64_t>(std::floor(x.t));
        std::snprintf(line, sizeof line,
                      "%s,%.8f,%.5f,%.5f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%u,%ld\n",
                      time::TaiTime::from_seconds(w, x.t - static_cast<double>(w)).iso_utc(3).c_str(), x.mjd2000,
                      90.0 - sp.theta / d, sp.phi / d, sp.r / 1000.0, x.b_fgm.x(), x.b_fgm.y(), x.b_fgm.z(), b.x(), b.y(), b.z(),
                      x.b_fgm.norm(), b.x() - m.x(), b.y() - m.y(), b.z() - m.z(), x.flags, version);
        out << line;
      }
    }
    fs::rename(tmp, path);  // the product appears whole or not at all
    store_.put_product({s.date, path, version, static_cast<long>(samples.size()), ""});
    pub_.send_json(bus::topic::product_done, {{"date", s.date}, {"path", path}});
    spdlog::info("event=product_done date={} rows={} version={}", s.date, samples.size(), version);
  }
  auxdata::Preflight pre_;
  geomag::FieldModel model_;
};

void on_signal(int) { stop_requested() = true; }

}  // namespace

std::atomic<bool>& stop_requested() {
  static std::atomic<bool> flag{false};
  return flag;
}

void install_signal_handlers() {
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
}

std::unique_ptr<Service> make_ingest(const config::Config& c) { return std::make_unique<Ingest>(c); }
std::unique_ptr<Service> make_scalar(const config::Config& c) { return std::make_unique<Scalar>(c); }
std::unique_ptr<Service> make_euler(const config::Config& c) { return std::make_unique<Euler>(c); }
std::unique_ptr<Service> make_products(const config::Config& c) { return std::make_unique<Products>(c); }

int service_main(int argc, char** argv, const char* name, std::unique_ptr<Service> (*make)(const config::Config&)) {
  std::string path;
  for (int i = 1; i + 1 < argc; ++i)
    if (std::string(argv[i]) == "--config") path = argv[i + 1];
  if (path.empty()) {
    std::fprintf(stderr, "usage: %s --config FILE.json\n", name);
    return 2;
  }
  try {
    const config::Config c = config::Config::read(path);
    spdlog::set_default_logger(spdlog::stderr_color_mt(name));
    spdlog::set_level(spdlog::level::from_str(c.logging.level));
    spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%eZ %n %l %v", spdlog::pattern_time_type::utc);
    install_signal_handlers();
    return make(c)->run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", name, e.what());
    return 1;
  }
}

}  // namespace fgmcal::pipeline
