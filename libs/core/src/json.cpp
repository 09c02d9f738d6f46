// Strict JSON (see json.hpp): nlohmann's parser with a callback that keeps each
// open object's keys.
#include "fgmcal/core/json.hpp"

#include <set>
#include <vector>

namespace fgmcal::json_strict {
namespace {

nlohmann::json parse_any(auto&& input) {
  struct Open {
    std::set<std::string> keys;
    std::string last;  // the key being read, for the path
  };
  std::vector<Open> open;
  const nlohmann::json::parser_callback_t cb = [&](int, nlohmann::json::parse_event_t ev, nlohmann::json& v) {
    using E = nlohmann::json::parse_event_t;
    if (ev == E::object_start) {
      open.emplace_back();
    } else if (ev == E::object_end) {
      if (!open.empty()) open.pop_back();
    } else if (ev == E::key && !open.empty()) {
      const std::string k = v.get<std::string>();
      open.back().last = k;
      if (!open.back().keys.insert(k).second) {
        std::string path;
        for (const auto& o : open) path += (path.empty() ? "" : ".") + o.last;
        throw DuplicateKey(path);
      }
    }
    return true;
  };
  return nlohmann::json::parse(input, cb);
}

}  // namespace

DuplicateKey::DuplicateKey(const std::string& p) : std::runtime_error("the key '" + p + "' is given twice"), path(p) {}

nlohmann::json parse(std::istream& in) { return parse_any(in); }
nlohmann::json parse(const std::string& text) { return parse_any(text); }

}  // namespace fgmcal::json_strict
