// Fault-injection points (see fault.hpp).
#include "fgmcal/core/fault.hpp"

#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

namespace fgmcal::fault {

void point(const char* name) {
  static const char* const dir = std::getenv("FGMCAL_FAULT_DIR");
  if (dir == nullptr || *dir == '\0') return;
  const std::string trigger = std::string(dir) + "/" + name;
  if (::unlink(trigger.c_str()) != 0) return;  // not armed (or armed for another process, which took it)
  ::kill(::getpid(), SIGKILL);
}

}  // namespace fgmcal::fault
