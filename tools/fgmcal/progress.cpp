// Progress bars and progress log lines (see progress.hpp).
#include "progress.hpp"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace fgmcal::cli {
namespace {
std::string clock(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = std::lround(s);
  char b[32];
  if (t >= 3600) std::snprintf(b, sizeof b, "%ld:%02ld:%02ld", t / 3600, t / 60 % 60, t % 60);
  else std::snprintf(b, sizeof b, "%ld:%02ld", t / 60, t % 60);
  return b;
}
}  // namespace

ProgressBar::ProgressBar(std::string what, std::string unit, bool quiet)
    : what_(std::move(what)), unit_(std::move(unit)), quiet_(quiet), tty_(isatty(STDERR_FILENO) == 1) {}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::finish() {
  if (open_) std::fputc('\n', stderr);
  open_ = false;
}

progress::Callback ProgressBar::callback() {
  return [this](std::size_t done, std::size_t total, const std::string& label) { update(done, total, label); };
}

void ProgressBar::update(std::size_t done, std::size_t total, const std::string& label) {
  if (quiet_) return;
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0.0;
  const double left = rate > 0 && total >= done ? static_cast<double>(total - done) / rate : NAN;
  if (!tty_) {
    // Compact, to stay within 100 columns with the time stamp (the rate follows from done and the time).
    spdlog::info("event=progress command={} done={}/{} {} step=\"{}\" left_s={:.0f}", what_, done, total, unit_, label,
                 std::isfinite(left) ? left : -1.0);
    return;
  }
  // Redrawn at most ten times a second, and always at the last step.
  if (done < total && now - drawn_ < std::chrono::milliseconds(100)) return;
  drawn_ = now;
  constexpr int kWidth = 30;
  const double f = total > 0 ? std::min(1.0, static_cast<double>(done) / static_cast<double>(total)) : 0.0;
  const int filled = static_cast<int>(std::lround(f * kWidth));
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(kWidth, '.');
  std::fprintf(stderr, "\r%s [%s] %zu/%zu %s  %.2f/s  %s left  %-20.20s\x1b[K", what_.c_str(), bar.c_str(), done, total,
               unit_.c_str(), rate, clock(left).c_str(), label.c_str());
  std::fflush(stderr);
  open_ = true;
  if (done >= total) finish();
}

}  // namespace fgmcal::cli
