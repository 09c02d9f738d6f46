// The common base of the pipeline services: the store, the bus (one PUB
// socket, one SUB socket to the upstream services), heartbeats, following the
// upstream peers' heartbeats, the stop flag and rate-limited logging.
//
// Design: the SQLite store is the source of truth and the bus carries
// triggers. Each service, on a message or on its poll timer, compares what
// the store says is available with what it has produced, and does the
// missing work — so a service that was down, or a message dropped by
// PUB/SUB, costs latency, never data, and a restart repeats nothing that was
// committed. A service is built from a configuration (store path, folders
// and endpoints all come from it) and, for in-process use, a ZeroMQ context
// shared with its peers (then inproc:// endpoints work); step() runs one
// round, run() loops until stop_requested(). With security.key, endpoints not
// on this host use CURVE, and a service that owns its context runs the ZAP
// handler that admits the security.authorized_keys (a shared context's owner
// runs it instead).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <optional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "fgmcal/bus/bus.hpp"
#include "fgmcal/config/config.hpp"
#include "fgmcal/pipeline/rate_limit.hpp"
#include "fgmcal/store/store.hpp"

namespace fgmcal::pipeline {

/// Set by SIGTERM/SIGINT: finish the current unit of work, commit, exit 0.
std::atomic<bool>& stop_requested();
void install_signal_handlers();
/// Allocations of `mmap_octets` or more straight from the kernel and back, smaller ones kept
/// in the heap between units (see service.cpp): called by service_main with the service's
/// S::kHeapMmapOctets.
void bound_heap(std::size_t mmap_octets);

class Service {
 public:
  /// `pub_endpoint`: where this service publishes; `subs`: upstream publishers;
  /// `topics`: what it subscribes to (heartbeats are added when it has peers).
  Service(const config::Config& c, std::string name, const std::string& pub_endpoint, std::vector<std::string> subs,
          std::vector<std::string> topics, zmq::context_t* shared = nullptr);
  virtual ~Service();
  /// The heap's mmap threshold for this service's process (bound_heap): a day's columns
  /// (up to ~25 MB at 1 Hz) stay in the heap and are reused from one unit to the next.
  static constexpr std::size_t kHeapMmapOctets = std::size_t{64} << 20;
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  /// Runs rounds until stop_requested(); returns the process exit code.
  int run();
  /// One round: waits at most `wait` for a message, does the work due, sends a heartbeat when one is due.
  void step(std::chrono::milliseconds wait);
  [[nodiscard]] const std::string& name() const { return name_; }
  /// The bound publisher endpoint (with the port chosen for a tcp wildcard).
  [[nodiscard]] std::string endpoint() const { return pub_.endpoint(); }

 protected:
  /// The service's work for one round; `m` is the message that woke it, if any.
  virtual void work(const bus::Message* m) = 0;
  virtual void finish() {}

  /// Runs one unit of work (a day, a segment, a product, a spool file). A failure
  /// is logged, recorded in the store with its reason and attempt count, and the
  /// unit is retried with back-off (1 s, doubling, at most 5 min) without holding
  /// back the other units; a success clears the record. Returns true on success;
  /// false when the unit failed or is still backing off.
  bool attempt(const std::string& kind, const std::string& unit, const std::function<void()>& f);
  /// A unit of work done (a day ingested, calibrated, a segment, a product): shown on the dashboard.
  void unit_done(const std::string& kind, const std::string& unit);
  /// Gives the heap's freed pages back to the system now, between units of different kinds
  /// (the days' and the curves'), whose freed blocks do not fit each other's needs.
  void give_back_heap();

  config::Config cfg_;
  std::string name_;
  store::Store store_;
  RateLimited log_;

 private:
  std::unique_ptr<zmq::context_t> own_ctx_;

 protected:
  zmq::context_t& ctx_;
  std::optional<bus::Curve> curve_;  // with security.key: CURVE for the endpoints not on this host

 private:
  std::unique_ptr<bus::Authenticator> auth_;  // the ZAP handler of the context this service owns

 protected:
  bus::Publisher pub_;

 private:
  void watch_peers(std::chrono::steady_clock::time_point now);
  /// Records the service's state in the store (for the dashboard); a busy database skips one record.
  void record_status();
  store::ServiceStatus status_;
  bool status_dirty_ = false;
  bool trim_pending_ = false;  ///< units were done since the heap was last given back
  std::chrono::steady_clock::time_point last_trim_{};
  std::chrono::steady_clock::time_point last_status_{};
  bus::Subscriber sub_;
  std::size_t peers_;
  // When each peer was last heard, and how long this service had worked by then: a peer's
  // silence is counted in the time this service listened, since while it works its peers'
  // heartbeats wait in the queue unread.
  struct Heard {
    std::chrono::steady_clock::time_point at;
    std::chrono::steady_clock::duration worked;
  };
  std::map<std::string, Heard> heard_;
  std::chrono::steady_clock::duration worked_{};  ///< total time inside work()
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_heartbeat_ = started_ - std::chrono::hours(1);
  struct Backoff {
    int attempts = 0;
    std::chrono::steady_clock::time_point next{};
  };
  std::map<std::string, Backoff> backoff_;  // by kind/unit
  std::chrono::steady_clock::time_point store_busy_until_{};
  std::uint64_t handshakes_recorded_ = 0;  // the publisher's failed handshakes already in the store
  static constexpr int kBusyTimeoutMs = 500;  // a locked database is waited for this long per write, then retried
  static store::Store open_store(const config::Config& c);
  // The keeper: while a round's work lasts longer than web.status_interval_s (a curve refit,
  // a 50 Hz day), a thread with its own database connection records the state "busy" with a
  // fresh heartbeat every interval, so the service does not read as silent. The round's end
  // records "running" again (under the same lock: a stale "busy" never follows it). Through a
  // round longer than endpoints.heartbeat_s it also publishes the bus heartbeat (state "busy"),
  // so the services downstream still hear it.
  void keep_status(const std::string& service, const std::string& db, double interval_s, double heartbeat_s,
                   double per_minute);
  std::mutex keeper_mutex_;
  std::condition_variable keeper_cv_;
  bool keeper_stop_ = false;
  bool busy_ = false;           ///< inside work()
  bool busy_recorded_ = false;  ///< the keeper recorded "busy" during this round
  std::chrono::steady_clock::time_point busy_since_{};
  std::thread keeper_;
};

}  // namespace fgmcal::pipeline
