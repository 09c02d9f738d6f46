// The service base: loop, heartbeats, peers, stop flag (see service.hpp).
#include "fgmcal/pipeline/service.hpp"
#include "fgmcal/pipeline/rebuild.hpp"

#include <malloc.h>

#include <unistd.h>

#include <cmath>
#include <csignal>
#include <filesystem>

#include "fgmcal/core/time.hpp"

namespace fgmcal::pipeline {
namespace {

std::vector<std::string> with_heartbeat(std::vector<std::string> t, const std::vector<std::string>& subs) {
  if (!subs.empty()) t.emplace_back(bus::topic::heartbeat);
  return t;
}

void on_signal(int) { stop_requested() = true; }

std::optional<bus::Curve> curve_of(const config::Security& s) {
  if (s.key.empty()) return std::nullopt;
  bus::Curve c{bus::read_key_pair(s.key), s.server_public_key.empty() ? "" : bus::read_public_key(s.server_public_key)};
  return c;
}

std::unique_ptr<bus::Authenticator> authenticator(zmq::context_t& ctx, const config::Security& s, const std::string& service) {
  std::vector<std::string> allowed;
  for (const auto& f : s.authorized_keys) allowed.push_back(bus::read_public_key(f));
  // Runs on the handler's thread (spdlog is thread-safe; the handler limits the rate itself).
  return std::make_unique<bus::Authenticator>(ctx, allowed, [service](const std::string& who) {
    spdlog::warn("event=curve_refused service={} {}", service, who);
  });
}

}  // namespace

std::atomic<bool>& stop_requested() {
  static std::atomic<bool> flag{false};
  return flag;
}

void bound_heap(std::size_t mmap_octets) {
  // Blocks of `mmap_octets` and more come straight from the kernel and go back to it when
  // freed. Below that they stay in the heap, freed pages and all (no automatic trim below
  // 64 MiB), so the next unit of work reuses them without faulting them in again: on this
  // class of machine a 4 KiB page fault costs about 5 µs, and a day's columns are ~10⁴
  // pages. Service::step gives the heap back when the service is idle and at most once a
  // second while it is busy. A fixed threshold also stops glibc raising it as large
  // blocks are freed.
  mallopt(M_MMAP_THRESHOLD, static_cast<int>(mmap_octets));
  mallopt(M_TRIM_THRESHOLD, 64 << 20);
  // Two arenas, not glibc's 8 per core: each thread that allocates (the curve fits' and the
  // geometry's workers) would otherwise keep its own arena of freed blocks that no other
  // thread reuses. Measured on the 30-day spline pipeline: the Euler service's peak 64 → 56 MB
  // and the scalar service's 59 → 57 MB, the time unchanged; one arena made the scalar
  // service's blocks fragment (72 MB).
  mallopt(M_ARENA_MAX, 2);
}

void install_signal_handlers() {
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
}

// The history's database, refused when it is missing or empty beside a non-empty archive: a new
// history would judge every archived packet a duplicate (fgmcal store rebuild makes it again).
store::Store Service::open_store(const config::Config& c) {
  require_database_beside_archive(c.paths.database, c.paths.archive);
  return store::Store(c.paths.database, store::Store::Mode::read_write, kBusyTimeoutMs);
}

Service::Service(const config::Config& c, std::string name, const std::string& pub_endpoint, std::vector<std::string> subs,
                 std::vector<std::string> topics, zmq::context_t* shared)
    : cfg_(c), name_(std::move(name)), store_(open_store(c)),
      log_(c.logging.max_repeats_per_minute),
      own_ctx_(shared ? nullptr : std::make_unique<zmq::context_t>()), ctx_(shared ? *shared : *own_ctx_),
      curve_(curve_of(c.security)), auth_(own_ctx_ && curve_ ? authenticator(ctx_, c.security, name_) : nullptr),
      pub_(ctx_, pub_endpoint, name_, curve_ ? &*curve_ : nullptr),
      sub_(ctx_, subs, with_heartbeat(std::move(topics), subs), curve_ ? &*curve_ : nullptr), peers_(subs.size()) {
  sub_.on_reject([this](const std::string& why) { log_.warn("bus_message_rejected", "service={} reason={}", name_, why); });
  // Units that failed before a restart are tried again at once, and cleared when they succeed.
  for (const auto& f : store_.failures()) backoff_[f.kind + "/" + f.unit] = {static_cast<int>(f.attempts), started_};
  // The configuration in force, with absolute paths: batch tools (fgmcal products --db) find
  // the archive, pre-flight file, models and indices from the database alone.
  try {
    store_.set_cursor("pipeline", "config", cfg_.resolved(std::filesystem::current_path().string()).to_json().dump());
  } catch (const std::exception& e) {
    log_.warn("config_not_stored", "service={} error={}", name_, e.what());
  }
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  status_.service = name_;
  status_.state = "running";
  status_.host = host;
  status_.pid = static_cast<long>(getpid());
  status_.started_utc = time::now_utc();
  status_.interval_s = cfg_.web.status_interval_s;
  record_status();
  keeper_ = std::thread([this, service = name_, db = cfg_.paths.database, interval_s = cfg_.web.status_interval_s,
                         heartbeat_s = cfg_.endpoints.heartbeat_s, per_minute = cfg_.logging.max_repeats_per_minute] {
    keep_status(service, db, interval_s, heartbeat_s, per_minute);
  });
}

Service::~Service() {
  {
    std::lock_guard lock(keeper_mutex_);
    keeper_stop_ = true;
  }
  keeper_cv_.notify_all();
  if (keeper_.joinable()) keeper_.join();
}

// Everything it reads of the service is given (copies) or under keeper_mutex_; pub_ is
// safe to use from any thread (bus::Publisher).
void Service::keep_status(const std::string& service, const std::string& db, double interval_s, double heartbeat_s,
                          double per_minute) {
  using Clock = std::chrono::steady_clock;
  const auto interval = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(interval_s));
  const auto heartbeat = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(heartbeat_s));
  std::optional<store::Store> store;  // opened when first needed: most rounds are short
  RateLimited log(per_minute);        // its own: the service's is the main thread's
  std::unique_lock lock(keeper_mutex_);
  auto last = Clock::now(), last_heartbeat = last;
  while (!keeper_cv_.wait_for(lock, std::min(interval, heartbeat) / 4, [this] { return keeper_stop_; })) {
    const auto now = Clock::now();
    if (!busy_) continue;
    // The bus heartbeat, which the main loop sends between rounds only.
    if (now - busy_since_ >= heartbeat && now - last_heartbeat >= heartbeat) {
      try {
        pub_.publish(bus::Heartbeat{service, "busy"});
      } catch (const std::exception& e) {
        log.warn("heartbeat_not_sent", "service={} error={}", service, e.what());
      }
      last_heartbeat = now;
    }
    if (now - busy_since_ < interval || now - last < interval) continue;
    // Under the lock: the round cannot end and record "running" between this check and the write.
    try {
      if (!store) store.emplace(db, store::Store::Mode::read_write, kBusyTimeoutMs);
      store->touch_service_status(service, "busy", time::now_utc());
      busy_recorded_ = true;
      last = now;
    } catch (const std::exception& e) {
      log.warn("status_not_recorded", "service={} state=busy error={}", service, e.what());
    }
  }
}

void Service::unit_done(const std::string& kind, const std::string& unit) {
  ++status_.units_done;
  status_.last_unit_kind = kind;
  status_.last_unit = unit;
  status_.last_unit_utc = time::now_utc();
  status_dirty_ = true;
  trim_pending_ = true;
}

void Service::record_status() {
  status_dirty_ = false;
  status_.heartbeat_utc = time::now_utc();
  last_status_ = std::chrono::steady_clock::now();
  try {
    store_.put_service_status(status_);
    // Failed CURVE handshakes on the service's publisher, in total across restarts (for /metrics).
    const std::uint64_t failed = pub_.handshakes_failed();
    if (failed != handshakes_recorded_) {
      const auto before = store_.cursor(name_, "curve_unauthenticated");
      const std::uint64_t total = (before ? std::stoull(*before) : 0) + (failed - handshakes_recorded_);
      store_.set_cursor(name_, "curve_unauthenticated", std::to_string(total));
      handshakes_recorded_ = failed;
    }
  } catch (const std::exception& e) {
    log_.warn("status_not_recorded", "service={} error={}", name_, e.what());
  }
}

int Service::run() {
  spdlog::info("event=start service={} config_hash={}", name_, cfg_.hash());
  while (!stop_requested()) step(std::chrono::milliseconds(cfg_.ingest.poll_ms));
  finish();
  status_.state = "stopped";
  record_status();
  spdlog::info("event=stop service={}", name_);
  return 0;
}

void Service::give_back_heap() {
  malloc_trim(0);
  trim_pending_ = false;
  last_trim_ = std::chrono::steady_clock::now();
}

void Service::step(std::chrono::milliseconds wait) {
  const auto m = sub_.receive(wait);
  const auto now = std::chrono::steady_clock::now();
  if (m) heard_[m->header.producer] = {now, worked_};
  if (!m || m->topic != bus::topic::heartbeat) {
    const auto units = status_.units_done;
    {
      std::lock_guard lock(keeper_mutex_);
      busy_ = true;
      busy_since_ = std::chrono::steady_clock::now();
    }
    try {
      work(m ? &*m : nullptr);
    } catch (const std::exception& e) {
      log_.warn("work_failed", "service={} error={}", name_, e.what());
    }
    {
      std::lock_guard lock(keeper_mutex_);
      busy_ = false;
      worked_ += std::chrono::steady_clock::now() - busy_since_;
      // The keeper said "busy": "running" again now, before the lock lets it write anything else.
      if (busy_recorded_) {
        busy_recorded_ = false;
        record_status();
      }
    }
    // What the units freed goes back to the system when the service is idle (a step that did
    // no unit), so an idle service holds little, and at most once a second while it is busy:
    // a busy service keeps its freed pages for the next unit, which needs about as much.
    const auto at = std::chrono::steady_clock::now();
    if (trim_pending_ && (status_.units_done == units || at - last_trim_ > std::chrono::seconds(1))) give_back_heap();
  }
  watch_peers(std::chrono::steady_clock::now());
  if (now - last_heartbeat_ > std::chrono::duration<double>(cfg_.endpoints.heartbeat_s)) {
    pub_.publish(bus::Heartbeat{name_, "up"});
    last_heartbeat_ = now;
  }
  // Every status interval, and within a second of a unit done.
  if (now - last_status_ > std::chrono::duration<double>(cfg_.web.status_interval_s) ||
      (status_dirty_ && now - last_status_ > std::chrono::seconds(1))) {
    record_status();
  }
}

bool Service::attempt(const std::string& kind, const std::string& unit, const std::function<void()>& f) {
  const std::string id = kind + "/" + unit;
  const auto now = std::chrono::steady_clock::now();
  if (now < store_busy_until_) return false;  // the database is locked: the round waits, no unit is blamed
  auto it = backoff_.find(id);
  if (it != backoff_.end() && now < it->second.next) return false;
  try {
    f();
  } catch (const std::exception& e) {
    if (store::Store::is_busy(e)) {
      // Another process holds the write lock: not this unit's fault. Every unit waits a second.
      store_busy_until_ = now + std::chrono::seconds(1);
      log_.warn("store_locked", "service={} kind={} unit={} error={}: retrying in 1 s", name_, kind, unit, e.what());
      return false;
    }
    ++status_.units_failed;
    Backoff& b = backoff_[id];
    ++b.attempts;
    const double delay = std::min(300.0, std::ldexp(1.0, std::min(b.attempts - 1, 16)));
    b.next = now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(delay));
    log_.warn("unit_failed", "service={} kind={} unit={} attempt={} retry_in_s={:.0f} error={}", name_, kind, unit,
              b.attempts, delay, e.what());
    try {
      store_.record_failure(kind, unit, e.what());
    } catch (const std::exception& e2) {
      log_.warn("store_unavailable", "service={} error={}", name_, e2.what());
    }
    return false;
  }
  if (it != backoff_.end()) {
    backoff_.erase(it);
    try {
      store_.clear_failure(kind, unit);
      spdlog::info("event=unit_recovered service={} kind={} unit={}", name_, kind, unit);
    } catch (const std::exception& e2) {
      log_.warn("store_unavailable", "service={} error={}", name_, e2.what());
    }
  }
  return true;
}

// A peer not heard for five heartbeat periods of this service's listening is reported
// (rate-limited): the time this service spent working since is not counted.
void Service::watch_peers(std::chrono::steady_clock::time_point now) {
  const auto silent = std::chrono::duration<double>(5.0 * cfg_.endpoints.heartbeat_s);
  if (peers_ == 0 || now - started_ - worked_ <= silent) return;
  if (heard_.empty()) log_.warn("peer_silent", "service={} no upstream heartbeat yet", name_);
  for (const auto& [peer, h] : heard_) {
    const auto listened = (now - h.at) - (worked_ - h.worked);
    if (listened > silent)
      log_.warn("peer_silent", "service={} peer={} silent_s={:.0f}", name_, peer,
                std::chrono::duration<double>(listened).count());
  }
}

}  // namespace fgmcal::pipeline
