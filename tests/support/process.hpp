// Running a command and collecting its exit status and output (tests only).
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace fgmcal::test {

struct RunResult {
  int status;       ///< exit status of the command
  std::string out;  ///< its standard output (and standard error when `with_stderr`)
};

inline RunResult run_command(const std::string& cmd, bool with_stderr = true) {
  FILE* p = popen((cmd + (with_stderr ? " 2>&1" : " 2>/dev/null")).c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int st = pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

/// The fgmcal tool of this build.
inline std::string fgmcal_bin() { return std::string(FGMCAL_BIN_DIR) + "/fgmcal"; }

}  // namespace fgmcal::test
