// The dashboard's edge: the socket clients connect to, in front of httplib (internal to
// fgmcal::web). httplib 0.11 gives each connection a worker for its whole life and reads a
// request's head with neither a deadline nor a bound on its header count, so a few slow
// clients (a byte a second) hold every worker and one request of millions of headers takes
// gigabytes. The edge reads each connection's request head itself, in one poll loop that
// costs no thread per connection:
//   - the head must arrive whole within kHeadDeadline (else 408) and within kHeadMaxOctets
//     (else 431); at most kMaxPending heads are awaited at once (beyond: the oldest is cut);
//   - a whole head is relayed, with what follows, to httplib on a Unix socket in a private
//     folder (no other user, no other host reaches it), and the response back; httplib closes
//     after one request, so every request passes here;
//   - at most kMaxRelays connections are relayed at once (beyond: 503).
// So 50 slow or idle clients cost the edge 50 buffers, and /metrics is answered beside them.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>
#include <thread>
#include <utility>

namespace fgmcal::web {

class Edge {
 public:
  static constexpr std::size_t kHeadMaxOctets = 16 * 1024;
  static constexpr std::chrono::milliseconds kHeadDeadline{2000};
  static constexpr std::size_t kMaxPending = 1024;
  static constexpr int kMaxRelays = 64;

  /// Listens on host:port (port 0: any free one); throws std::runtime_error naming the address.
  Edge(const std::string& host, int port);
  ~Edge();
  Edge(const Edge&) = delete;
  Edge& operator=(const Edge&) = delete;
  [[nodiscard]] int port() const { return port_; }
  /// Serves until stop(), relaying to httplib's Unix socket at `upstream`.
  void serve(const std::string& upstream);
  void stop();
  /// Connections refused since start, by reason.
  [[nodiscard]] std::array<std::pair<const char*, long>, 4> refused() const {
    return {{{"head_too_large", too_large_.load()},
             {"head_too_slow", too_slow_.load()},
             {"too_many_pending", too_many_pending_.load()},
             {"too_many_relays", too_many_relays_.load()}}};
  }

 private:
  void refuse(int fd, int status, const char* reason, std::atomic<long>& counter, const std::string& why);
  void relay(int client, std::string head, const std::string& upstream);
  int listen_fd_ = -1, wake_[2] = {-1, -1};
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<int> relays_{0};
  std::atomic<long> too_large_{0}, too_slow_{0}, too_many_pending_{0}, too_many_relays_{0};
  std::atomic<std::int64_t> last_log_ns_{0};  // refusals are logged at most every 10 s, with their totals
};

}  // namespace fgmcal::web
