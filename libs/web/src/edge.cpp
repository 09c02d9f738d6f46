// The dashboard's edge (see edge.hpp).
#include "edge.hpp"

#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <deque>
#include <stdexcept>
#include <vector>

#include <spdlog/spdlog.h>

namespace fgmcal::web {
namespace {

using Clock = std::chrono::steady_clock;

bool head_complete(const std::string& b) { return b.find("\r\n\r\n") != std::string::npos || b.find("\n\n") != std::string::npos; }

void nonblocking(int fd) { ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK); }

// One direction of a relay: octets read from one socket wait here until the other takes them.
struct Pipe {
  int from, to;
  std::string buf;
  bool eof = false, shut = false;
  static constexpr std::size_t kMax = 1 << 20;  // read no more while this much waits
};

}  // namespace

Edge::Edge(const std::string& host, int port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV | AI_NUMERICHOST;
  addrinfo* res = nullptr;
  const std::string where = host + ":" + std::to_string(port);
  if (::getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &res) != 0 || !res)
    throw std::runtime_error("cannot listen on " + where + ": not a numeric address");
  listen_fd_ = ::socket(res->ai_family, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  const int one = 1;
  if (listen_fd_ >= 0) ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  const bool ok = listen_fd_ >= 0 && ::bind(listen_fd_, res->ai_addr, res->ai_addrlen) == 0 && ::listen(listen_fd_, 512) == 0;
  const int err = errno;
  ::freeaddrinfo(res);
  if (!ok) {
    if (listen_fd_ >= 0) ::close(listen_fd_);
    throw std::runtime_error("cannot listen on " + where + ": " + std::strerror(err));
  }
  sockaddr_storage a{};
  socklen_t n = sizeof a;
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &n);
  port_ = a.ss_family == AF_INET6 ? ntohs(reinterpret_cast<sockaddr_in6*>(&a)->sin6_port)
                                  : ntohs(reinterpret_cast<sockaddr_in*>(&a)->sin_port);
  if (::pipe2(wake_, O_CLOEXEC | O_NONBLOCK) != 0) throw std::runtime_error("cannot make the edge's wake-up pipe");
}

Edge::~Edge() {
  stop();
  // Relays see the stop flag within their poll interval.
  for (int i = 0; i < 300 && relays_.load() > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  for (int fd : {listen_fd_, wake_[0], wake_[1]})
    if (fd >= 0) ::close(fd);
}

void Edge::stop() {
  if (stop_.exchange(true)) return;
  const char c = 1;
  (void)::write(wake_[1], &c, 1);
}

void Edge::refuse(int fd, int status, const char* reason, std::atomic<long>& counter, const std::string& why) {
  ++counter;
  const std::string body = "{\"error\":\"" + why + "\"}\n";
  const char* text = status == 408 ? "Request Timeout" : status == 431 ? "Request Header Fields Too Large" : "Service Unavailable";
  const std::string r = "HTTP/1.1 " + std::to_string(status) + " " + text +
                        "\r\nContent-Type: application/json\r\nConnection: close\r\nContent-Length: " +
                        std::to_string(body.size()) + "\r\n\r\n" + body;
  (void)::send(fd, r.data(), r.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  ::shutdown(fd, SHUT_RDWR);
  ::close(fd);
  const std::int64_t now = Clock::now().time_since_epoch().count();
  std::int64_t last = last_log_ns_.load();
  if (now - last < std::int64_t{10'000'000'000} || !last_log_ns_.compare_exchange_strong(last, now)) return;
  spdlog::warn("event=http_refused reason={} head_too_large_total={} head_too_slow_total={} too_many_pending_total={} "
               "too_many_relays_total={}",
               reason, too_large_.load(), too_slow_.load(), too_many_pending_.load(), too_many_relays_.load());
}

void Edge::serve(const std::string& upstream) {
  struct Pending {
    int fd;
    std::string buf;
    Clock::time_point deadline;
  };
  std::deque<Pending> pending;  // in order of arrival: the oldest first
  std::vector<pollfd> fds;
  std::vector<char> chunk(kHeadMaxOctets + 1);
  while (!stop_.load()) {
    fds.assign({{listen_fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}});
    for (const auto& p : pending) fds.push_back({p.fd, POLLIN, 0});
    int timeout = 1000;
    const auto now = Clock::now();
    for (const auto& p : pending)
      timeout = std::min<int>(timeout, static_cast<int>(std::max<long>(
                                           0, std::chrono::duration_cast<std::chrono::milliseconds>(p.deadline - now).count() + 1)));
    if (::poll(fds.data(), fds.size(), timeout) < 0 && errno != EINTR) break;
    if (fds[1].revents) break;
    // Heads: read what came, relay what is whole, refuse what is too large or too late.
    std::deque<Pending> still;
    for (std::size_t i = 0; i < pending.size(); ++i) {
      Pending& p = pending[i];
      const short ev = fds[2 + i].revents;
      bool drop = false;
      if (ev & (POLLIN | POLLHUP | POLLERR)) {
        const std::size_t room = kHeadMaxOctets + 1 - p.buf.size();
        const ssize_t n = ::recv(p.fd, chunk.data(), room, MSG_DONTWAIT);
        if (n > 0) {
          p.buf.append(chunk.data(), static_cast<std::size_t>(n));
        } else if (n == 0 || (errno != EAGAIN && errno != EINTR)) {
          ::close(p.fd);
          drop = true;
        }
      }
      if (drop) continue;
      if (head_complete(p.buf)) {
        if (relays_.load() >= kMaxRelays) {
          refuse(p.fd, 503, "too_many_relays", too_many_relays_, "too many requests at once; retry");
        } else {
          ++relays_;
          std::thread(&Edge::relay, this, p.fd, std::move(p.buf), upstream).detach();
        }
      } else if (p.buf.size() > kHeadMaxOctets) {
        refuse(p.fd, 431, "head_too_large", too_large_,
               "the request head exceeds " + std::to_string(kHeadMaxOctets) + " octets");
      } else if (Clock::now() >= p.deadline) {
        refuse(p.fd, 408, "head_too_slow", too_slow_, "the request head did not arrive within 2 s");
      } else {
        still.push_back(std::move(p));
      }
    }
    pending = std::move(still);
    // New connections (after the heads, so that the indexes of fds above held).
    if (fds[0].revents & POLLIN) {
      for (;;) {
        const int c = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (c < 0) break;
        if (pending.size() >= kMaxPending) {
          refuse(pending.front().fd, 408, "too_many_pending", too_many_pending_, "too many connections waiting");
          pending.pop_front();
        }
        pending.push_back({c, {}, Clock::now() + kHeadDeadline});
      }
    }
  }
  for (auto& p : pending) ::close(p.fd);
}

// One request: its head (and whatever followed) to httplib, then octets both ways until httplib
// has answered and closed. A relay that moves nothing for 30 s is cut.
void Edge::relay(int client, std::string head, const std::string& upstream) {
  struct Done {
    std::atomic<int>& n;
    int a;
    int& b;
    ~Done() {
      ::close(a);
      if (b >= 0) ::close(b);
      --n;
    }
  };
  int up = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  Done done{relays_, client, up};
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, upstream.c_str(), sizeof a.sun_path - 1);
  if (up < 0 || ::connect(up, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    refuse(client, 503, "upstream", too_many_relays_, "the dashboard is not serving");
    done.a = -1;  // closed by refuse
    return;
  }
  nonblocking(up);
  Pipe in{client, up, std::move(head)}, out{up, client, {}};
  auto last = Clock::now();
  std::vector<char> chunk(64 * 1024);
  while (!stop_.load() && !(out.eof && out.buf.empty())) {
    pollfd fds[2] = {{client, 0, 0}, {up, 0, 0}};
    for (Pipe* p : {&in, &out}) {
      pollfd& r = fds[p->from == client ? 0 : 1];
      pollfd& w = fds[p->to == client ? 0 : 1];
      if (!p->eof && p->buf.size() < Pipe::kMax) r.events |= POLLIN;
      if (!p->buf.empty()) w.events |= POLLOUT;
    }
    if (::poll(fds, 2, 1000) < 0 && errno != EINTR) return;
    if (Clock::now() - last > std::chrono::seconds(30)) return;
    if ((fds[0].revents & POLLERR) || (fds[1].revents & POLLERR)) return;
    for (Pipe* p : {&in, &out}) {
      const short rev = fds[p->from == client ? 0 : 1].revents, wev = fds[p->to == client ? 0 : 1].revents;
      if (!p->eof && (rev & (POLLIN | POLLHUP))) {
        const ssize_t n = ::recv(p->from, chunk.data(), chunk.size(), MSG_DONTWAIT);
        if (n > 0) {
          p->buf.append(chunk.data(), static_cast<std::size_t>(n));
          last = Clock::now();
        } else if (n == 0 || (errno != EAGAIN && errno != EINTR)) {
          p->eof = true;
        }
      }
      if (!p->buf.empty() && (wev & POLLOUT)) {
        const ssize_t n = ::send(p->to, p->buf.data(), p->buf.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n > 0) {
          p->buf.erase(0, static_cast<std::size_t>(n));
          last = Clock::now();
        } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
          return;
        }
      }
      if (p->eof && p->buf.empty() && !p->shut) {
        ::shutdown(p->to, SHUT_WR);
        p->shut = true;
      }
    }
    if (in.eof && (fds[0].revents & POLLHUP) && out.buf.empty() && out.eof) return;
  }
}

}  // namespace fgmcal::web
