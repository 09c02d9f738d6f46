// Fault-injection points: named places inside a commit window (an archive appended and not
// yet committed, a write transaction open) where a test can make the process die at once,
// as a SIGKILL or a power loss would at that instruction. Armed only when the environment
// variable FGMCAL_FAULT_DIR names a folder: a point fires when a file of its name exists
// there (the file is removed first, so the restarted process runs on). Unarmed, a point is
// one branch on a cached flag.
#pragma once

namespace fgmcal::fault {

/// Dies (SIGKILL to itself) if the point `name` is armed; otherwise returns.
void point(const char* name);

}  // namespace fgmcal::fault
