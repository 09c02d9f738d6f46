// The payload of every notification topic of the bus, as a typed struct: the
// only place a topic's fields are named. Each struct lists its fields once,
// in fields(), with their meaning; JSON encoding and decoding and the topic
// table of docs/architecture.md (topics_markdown) all come from that list.
// Decoding is strict: a missing field, a field of the wrong type or a field
// the struct does not have is an error naming the topic and the key.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace fgmcal::bus {

/// Topics (frame 1). Subscribers filter on prefixes of these strings.
namespace topic {
inline constexpr const char* packets = "tm.packets";         ///< binary: concatenated CCSDS packets (ICD §3) of one UTC day
inline constexpr const char* raw = "tm.raw";                 ///< binary, live input (PUSH → PULL): recorded octets as received
inline constexpr const char* day_complete = "day.complete";
inline constexpr const char* late_data = "day.late";
inline constexpr const char* indices = "indices.updated";
inline constexpr const char* scalar_done = "scalar.done";
inline constexpr const char* euler_done = "euler.done";
inline constexpr const char* curve_done = "curve.done";
inline constexpr const char* product_done = "product.done";
inline constexpr const char* heartbeat = "hb";
}  // namespace topic

class PayloadError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DayComplete {
  static constexpr const char* topic = topic::day_complete;
  static constexpr const char* about = "ingest: a UTC day's telemetry is complete";
  std::string date;
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v("date", s.date, "UTC day, YYYY-MM-DD");
  }
};

struct LateData {
  static constexpr const char* topic = topic::late_data;
  static constexpr const char* about = "ingest: packets arrived for a day already complete";
  std::string date;
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v("date", s.date, "UTC day, YYYY-MM-DD");
  }
};

struct IndicesUpdated {
  static constexpr const char* topic = topic::indices;
  static constexpr const char* about = "ingest: an index file was read (new or changed)";
  std::string path, format;
  std::uint64_t values = 0, problems = 0;
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v("path", s.path, "the file");
    v("format", s.format, "kp, dst or omni2, recognised by content");
    v("values", s.values, "values read");
    v("problems", s.problems, "lines refused (logged and stored)");
  }
};

struct ScalarDone {
  static constexpr const char* topic = topic::scalar_done;
  static constexpr const char* about = "scalar: a day's scalar calibration is stored";
  std::string date;
  bool usable = false;
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v("date", s.date, "UTC day, YYYY-MM-DD");
    v("usable", s.usable, "the fit is usable (else the record says why not)");
  }
};

struct EulerDone {
  static constexpr const char* topic = topic::euler_done;
  static constexpr const char* about = "euler: a segment's Euler angles are stored";
  std::string start_utc, end_utc;
  bool usable = false;
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v("start_utc", s.start_utc, "segment start, ISO-8601 UTC");
    v("end_utc", s.end_utc, "segment end (exclusive), ISO-8601 UTC");
    v("usable", s.usable, "the estimate is usable");
  }
};

struct CurveDone {
  static constexpr const char* topic = topic::curve_done;
  static constexpr const char* about = "scalar, euler (calibration.model = spline): a window's curve is stored";
  std::string kind, window_from, window_to;
  std::int64_t revision = 0;
  bool usable = false;
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v("kind", s.kind, "scalar or euler");
    v("window_from", s.window_from, "the window's first UTC day, YYYY-MM-DD");
    v("window_to", s.window_to, "the day after the window's last, YYYY-MM-DD");
    v("revision", s.revision, "the curve's revision in the store");
    v("usable", s.usable, "the fit is usable (else the curve's record says why not)");
  }
};

struct ProductDone {
  static constexpr const char* topic = topic::product_done;
  static constexpr const char* about = "products: a day's calibrated product is written and recorded";
  std::string date, path;
  std::int64_t calibration_version = 0;
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v("date", s.date, "UTC day, YYYY-MM-DD");
    v("path", s.path, "the product file");
    v("calibration_version", s.calibration_version, "calibration version of the product");
  }
};

struct Heartbeat {
  static constexpr const char* topic = topic::heartbeat;
  static constexpr const char* about = "every service, every heartbeat_s";
  std::string service, state;
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v("service", s.service, "ingest, scalar, euler or products");
    v("state", s.state, "up; busy while a round of work lasts longer than heartbeat_s");
  }
};

template <class T>
nlohmann::json to_json(const T& p) {
  nlohmann::json j = nlohmann::json::object();
  T::fields(p, [&](const char* key, const auto& value, const char*) { j[key] = value; });
  return j;
}

template <class T>
T from_json(const nlohmann::json& j) {
  if (!j.is_object()) throw PayloadError(std::string(T::topic) + ": payload is not a JSON object");
  T p;
  std::size_t known = 0;
  T::fields(p, [&](const char* key, auto& value, const char*) {
    using V = std::remove_reference_t<decltype(value)>;
    const auto it = j.find(key);
    if (it == j.end()) throw PayloadError(std::string(T::topic) + ": field '" + key + "' is missing");
    const bool ok = std::is_same_v<V, std::string>  ? it->is_string()
                    : std::is_same_v<V, bool>       ? it->is_boolean()
                    : std::is_unsigned_v<V>         ? it->is_number_unsigned()
                    : std::is_integral_v<V>         ? it->is_number_integer()
                                                    : it->is_number();
    if (!ok) throw PayloadError(std::string(T::topic) + ": field '" + key + "' has the wrong type");
    value = it->template get<V>();
    ++known;
  });
  if (known != j.size()) {
    for (const auto& item : j.items()) {
      const std::string k = item.key();
      bool listed = false;
      T::fields(p, [&](const char* key, auto&, const char*) { listed = listed || k == key; });
      if (!listed) throw PayloadError(std::string(T::topic) + ": unknown field '" + k + "'");
    }
  }
  return p;
}

/// One row of the topic table.
struct FieldDoc {
  std::string name, type, meaning;
};
struct TopicDoc {
  std::string topic, about;
  std::vector<FieldDoc> fields;  ///< empty for binary topics
};
/// Every topic with its fields, from the structs above.
std::vector<TopicDoc> describe_topics();
/// The topic table as Markdown (docs/architecture.md holds exactly this).
std::string topics_markdown();

}  // namespace fgmcal::bus
