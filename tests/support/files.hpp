// Whole files as strings (tests only).
#pragma once

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace fgmcal::test {

/// The bytes of a file ("" when it cannot be opened).
inline std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace fgmcal::test
