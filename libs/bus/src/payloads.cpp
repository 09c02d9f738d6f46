// The topic table, from the payload structs (see payloads.hpp).
#include "fgmcal/bus/payloads.hpp"

namespace fgmcal::bus {
namespace {

template <class V>
const char* type_name() {
  if constexpr (std::is_same_v<V, std::string>) return "string";
  else if constexpr (std::is_same_v<V, bool>) return "bool";
  else if constexpr (std::is_integral_v<V>) return "integer";
  else return "number";
}

template <class T>
TopicDoc describe() {
  TopicDoc d{T::topic, T::about, {}};
  T p;
  T::fields(p, [&](const char* key, auto& value, const char* meaning) {
    d.fields.push_back({key, type_name<std::remove_reference_t<decltype(value)>>(), meaning});
  });
  return d;
}

}  // namespace

std::vector<TopicDoc> describe_topics() {
  return {{topic::packets, "ingest: accepted packets of one UTC day, concatenated CCSDS packets (ICD §3)", {}},
          {topic::raw, "live input (PUSH → PULL): octets as received from the ground station", {}},
          describe<DayComplete>(),
          describe<LateData>(),
          describe<IndicesUpdated>(),
          describe<ScalarDone>(),
          describe<EulerDone>(),
          describe<CurveDone>(),
          describe<ProductDone>(),
          describe<Heartbeat>()};
}

std::string topics_markdown() {
  std::string s = "| topic | sent by, when | payload fields |\n| --- | --- | --- |\n";
  for (const auto& t : describe_topics()) {
    std::string f;
    for (const auto& x : t.fields) f += (f.empty() ? "" : "; ") + ("`" + x.name + "` (" + x.type + "): " + x.meaning);
    s += "| `" + t.topic + "` | " + t.about + " | " + (t.fields.empty() ? "binary" : f) + " |\n";
  }
  return s;
}

}  // namespace fgmcal::bus
