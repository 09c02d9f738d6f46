// Where the shipped model files are (see io.hpp).
#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "fgmcal/geomag/io.hpp"

namespace fgmcal::geomag {
namespace fs = std::filesystem;

std::string model_dir(const std::string& configured) {
  if (!configured.empty()) {
    if (!fs::is_directory(configured)) throw std::runtime_error("model folder " + configured + " does not exist");
    return configured;
  }
  if (const char* env = std::getenv("FGMCAL_DATA_DIR")) {
    if (fs::is_directory(fs::path(env) / "models")) return (fs::path(env) / "models").string();
  }
  for (const fs::path& p : {fs::path(FGMCAL_SOURCE_DIR) / "config" / "models", fs::path(FGMCAL_INSTALL_DATADIR) / "models"}) {
    if (fs::is_directory(p)) return p.string();
  }
  throw std::runtime_error("no model folder found (set FGMCAL_DATA_DIR to a folder holding models/)");
}

std::string resolve_model(const std::string& name, const std::string& configured_dir) {
  if (fs::exists(name)) return name;
  if (name.find('/') == std::string::npos) {
    const fs::path p = fs::path(model_dir(configured_dir)) / name;
    if (fs::exists(p)) return p.string();
  }
  throw std::runtime_error("model file not found: " + name);
}

std::vector<std::string> resolve_models(const std::vector<std::string>& names, const std::string& configured_dir) {
  std::vector<std::string> out;
  for (const auto& n : names) out.push_back(resolve_model(n, configured_dir));
  return out;
}

}  // namespace fgmcal::geomag
