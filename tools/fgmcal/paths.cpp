// Argument helpers shared by the subcommands.
#include "commands.hpp"
#include "fgmcal/core/text.hpp"

namespace fgmcal::cli {

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  for (const auto f : text::split_csv(s))
    if (!f.empty()) out.emplace_back(f);
  return out;
}

}  // namespace fgmcal::cli
