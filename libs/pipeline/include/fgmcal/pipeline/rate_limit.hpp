// Rate-limited structured warnings: the same event is logged at most
// `per_minute` times a minute, and the count suppressed meanwhile is reported
// with the next one let through ("event=… suppressed=N …").
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <spdlog/spdlog.h>
#include <string>

namespace fgmcal::pipeline {

class RateLimited {
 public:
  explicit RateLimited(double per_minute) : per_minute_(per_minute) {}
  template <class... A>
  void warn(const std::string& event, fmt::format_string<A...> f, A&&... a) {
    auto& s = state_[event];
    const auto now = std::chrono::steady_clock::now();
    if (now - s.window > std::chrono::seconds(60)) {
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

}  // namespace fgmcal::pipeline
