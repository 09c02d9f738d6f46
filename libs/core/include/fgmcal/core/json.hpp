// JSON read strictly: the one reader of every file a person writes (the pipeline
// configuration, scenarios, inversion presets, the pre-flight file).
#pragma once

#include <istream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace fgmcal::json_strict {

/// A key given twice in one object: `path` names it ("ingest.poll_ms").
struct DuplicateKey : std::runtime_error {
  explicit DuplicateKey(const std::string& path);
  std::string path;
};

/// Parses `in` as nlohmann::json::parse does, and throws DuplicateKey where an
/// object has a key twice (nlohmann keeps the last silently; a reader of the file
/// would see the first). Syntax errors are nlohmann::json::parse_error, as usual.
nlohmann::json parse(std::istream& in);
nlohmann::json parse(const std::string& text);

}  // namespace fgmcal::json_strict
