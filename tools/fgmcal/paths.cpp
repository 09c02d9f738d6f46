#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "commands.hpp"

namespace fgmcal::cli {

std::string model_dir() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("FGMCAL_DATA_DIR")) {
    if (fs::is_directory(fs::path(env) / "models")) return (fs::path(env) / "models").string();
  }
  for (const fs::path& p : {fs::path(FGMCAL_SOURCE_DIR) / "config" / "models", fs::path(FGMCAL_INSTALL_DATADIR) / "models"}) {
    if (fs::is_directory(p)) return p.string();
  }
  throw std::runtime_error("no model folder found (set FGMCAL_DATA_DIR to a folder holding models/)");
}

std::string resolve_model(const std::string& name) {
  namespace fs = std::filesystem;
  if (fs::exists(name)) return name;
  if (name.find('/') == std::string::npos) {
    const fs::path p = fs::path(model_dir()) / name;
    if (fs::exists(p)) return p.string();
  }
  throw std::runtime_error("model file not found: " + name);
}

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t comma = s.find(',', start);
    const std::string part = s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (!part.empty()) out.push_back(part);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

}  // namespace fgmcal::cli
