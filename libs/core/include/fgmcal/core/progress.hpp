// What long work (a simulation, daily fits, Euler segments, inversion
// iterations, a replay, products) reports as it goes: after each step, how
// many of how many are done and what the step was. The command-line tools
// draw it as a progress bar on a terminal and as log lines otherwise.
#pragma once

#include <cstddef>
#include <functional>
#include <string>

namespace fgmcal::progress {

/// `done` of `total` steps finished; `label` names the step just finished (a day, a segment, …).
using Callback = std::function<void(std::size_t done, std::size_t total, const std::string& label)>;

}  // namespace fgmcal::progress
