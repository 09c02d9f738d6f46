// Independent units of work (days, segments) on several threads: f(i) for
// every i in [0, n), each i exactly once, results written by index by the
// caller, so the outcome does not depend on the number of threads.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace fgmcal::parallel {

/// The threads to use for `threads` (0: every core) and n units.
inline std::size_t thread_count(int threads, std::size_t n) {
  const std::size_t hw = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t t = threads <= 0 ? hw : static_cast<std::size_t>(threads);
  return std::max<std::size_t>(1, std::min(t, n));
}

/// Runs f(i) for i in [0, n) on thread_count(threads, n) threads; the first exception
/// thrown by any f is rethrown here after every thread has stopped.
template <class F>
void for_each_index(std::size_t n, int threads, F&& f) {
  const std::size_t t = thread_count(threads, n);
  if (t <= 1) {
    for (std::size_t i = 0; i < n; ++i) f(i);
    return;
  }
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex m;
  std::vector<std::thread> pool;
  for (std::size_t k = 0; k < t; ++k) {
    pool.emplace_back([&] {
      for (std::size_t i; !failed && (i = next++) < n;) {
        try {
          f(i);
        } catch (...) {
          std::lock_guard<std::mutex> lock(m);
          if (!error) error = std::current_exception();
          failed = true;
        }
      }
    });
  }
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace fgmcal::parallel
