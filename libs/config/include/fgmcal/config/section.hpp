// Strict reading of one JSON object of a configuration: each key the reader
// asks for is typed-checked, and done() rejects every key nobody asked for,
// naming the full key path ("selection.kp_max").
#pragma once

#include <cmath>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace fgmcal::config {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Section {
 public:
  /// `path` is the prefix of the keys in messages: "" at the top, "selection." below;
  /// `noun` names the document in messages ("configuration key …", "scenario key …").
  Section(const nlohmann::json& j, std::string path, std::string noun = "configuration")
      : j_(j), path_(std::move(path)), noun_(std::move(noun)) {
    if (!j_.is_object()) {
      throw ConfigError(noun_ + " key '" + (path_.empty() ? std::string("(top)") : path_.substr(0, path_.size() - 1)) +
                        "' must be an object");
    }
  }
  /// Reads `key` into v when present (v keeps its default otherwise). Types are
  /// strict: a number is not a bool nor a bool a number, an integer key takes no
  /// fraction, an unsigned key no sign, and a real must be finite.
  template <class T>
  Section& operator()(const char* key, T& v) {
    seen_.insert(key);
    if (!j_.contains(key)) return *this;
    const nlohmann::json& x = j_.at(key);
    auto wrong = [&](const char* want) {
      throw ConfigError(noun_ + " key '" + path_ + key + "' has the wrong type (" + want + " expected, got " +
                        x.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + ")");
    };
    if constexpr (std::is_same_v<T, bool>) {
      if (!x.is_boolean()) wrong("true or false");
    } else if constexpr (std::is_integral_v<T> && std::is_unsigned_v<T>) {
      if (!x.is_number_unsigned()) wrong("a whole number >= 0");
    } else if constexpr (std::is_integral_v<T>) {
      if (!x.is_number_integer()) wrong("a whole number");
    } else if constexpr (std::is_floating_point_v<T>) {
      if (!x.is_number() || !std::isfinite(x.get<double>())) wrong("a finite number");
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!x.is_string()) wrong("a string");
    }
    try {
      v = x.get<T>();
    } catch (const nlohmann::json::exception&) {
      throw ConfigError(noun_ + " key '" + path_ + key + "' has the wrong type");
    }
    return *this;
  }
  /// Marks `key` as known without reading it (a sub-section read by its own Section).
  Section& known(const char* key) {
    seen_.insert(key);
    return *this;
  }
  [[nodiscard]] bool has(const char* key) const { return j_.contains(key); }
  void done() const {
    for (const auto& [k, v] : j_.items()) {
      if (!seen_.count(k)) throw ConfigError("unknown " + noun_ + " key '" + path_ + k + "'");
    }
  }
  /// The sub-object at `key`, or an empty object.
  static const nlohmann::json& sub(const nlohmann::json& j, const char* key) {
    static const nlohmann::json empty = nlohmann::json::object();
    return j.contains(key) ? j.at(key) : empty;
  }

 private:
  const nlohmann::json& j_;
  std::string path_, noun_;
  std::set<std::string> seen_;
};

}  // namespace fgmcal::config
