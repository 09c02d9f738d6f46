// Progress of long work for the command-line tools: on a terminal (stderr is a
// TTY) a bar redrawn in place with the rate and the time left; otherwise one
// log line per step (spdlog); with --quiet nothing.
#pragma once

#include <chrono>
#include <cstddef>
#include <string>

#include "fgmcal/core/progress.hpp"

namespace fgmcal::cli {

class ProgressBar {
 public:
  /// `what`: the command; `unit`: what a step is ("days", "segments", "iterations", "files").
  ProgressBar(std::string what, std::string unit, bool quiet);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;
  void update(std::size_t done, std::size_t total, const std::string& label);
  /// The callback for the libraries' long work.
  progress::Callback callback();
  /// Ends the bar's line (the destructor does it too).
  void finish();

 private:
  std::string what_, unit_;
  bool quiet_, tty_, open_ = false;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now(), drawn_{};
};

}  // namespace fgmcal::cli
