// What the machine can give a test, probed the way the test would use it (tests only).
// Each probe answers "" when the capability is there, or a sentence naming what is
// missing and the system call that said so. A test skips (GTEST_SKIP) only on a
// non-empty answer; where the capability is there and the test's own use of it
// breaks, the test fails as usual.
#pragma once

#include <fcntl.h>
#include <sched.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace fgmcal::test {

/// "" when a pseudo-terminal can be made here (posix_openpt, grantpt, unlockpt and the
/// slave side opened), else what failed: a chroot or container without /dev/pts has none.
inline std::string pty_unavailable() {
  const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
  if (master < 0) return std::string("no pseudo-terminal can be made here (posix_openpt: ") + std::strerror(errno) + ")";
  std::string why;
  if (::grantpt(master) != 0 || ::unlockpt(master) != 0) {
    why = std::string("no pseudo-terminal can be made here (grantpt/unlockpt: ") + std::strerror(errno) + ")";
  } else if (const char* name = ::ptsname(master); name == nullptr) {
    why = std::string("no pseudo-terminal can be made here (ptsname: ") + std::strerror(errno) + ")";
  } else if (const int slave = ::open(name, O_RDWR | O_NOCTTY); slave < 0) {
    why = std::string("no pseudo-terminal can be made here (open ") + name + ": " + std::strerror(errno) + "; is /dev/pts mounted?)";
  } else {
    ::close(slave);
  }
  ::close(master);
  return why;
}

/// "" when this process may create a network namespace (unshare(CLONE_NEWNET) in a child,
/// which needs CAP_SYS_ADMIN: root outside an unprivileged container), else why not.
inline std::string netns_unavailable() {
  const pid_t pid = ::fork();
  if (pid < 0) return std::string("cannot probe for network namespaces (fork: ") + std::strerror(errno) + ")";
  if (pid == 0) _exit(::unshare(CLONE_NEWNET) == 0 ? 0 : (errno & 0x7f) + 1);
  int st = 0;
  if (::waitpid(pid, &st, 0) != pid || !WIFEXITED(st)) return "cannot probe for network namespaces (the probe did not exit)";
  if (WEXITSTATUS(st) == 0) return "";
  return std::string("this process may not create network namespaces (unshare(CLONE_NEWNET): ") +
         std::strerror(WEXITSTATUS(st) - 1) + "; it needs root with CAP_SYS_ADMIN)";
}

}  // namespace fgmcal::test
