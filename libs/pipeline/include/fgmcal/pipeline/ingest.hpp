// The ingest service: reads new octets of the spool files (offsets in the
// store) and of the live input (ZeroMQ PULL, appended to the spool first),
// validates them with the ICD §3 reader, appends accepted packets to the
// daily archive (fsync'd before the offset moves), publishes them, records
// per-day counts and declares days complete: when data `day_grace_s` into the
// next day has arrived, or when the spool has been idle `idle_complete_s`.
// It also watches the index folder: each new or rewritten file is read,
// recorded with its problems, and announced (indices.updated).
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "fgmcal/pipeline/service.hpp"
#include "fgmcal/telemetry/packets.hpp"

namespace fgmcal::pipeline {

class Ingest final : public Service {
 public:
  explicit Ingest(const config::Config& c, zmq::context_t* shared = nullptr);

 private:
  struct Day {
    std::array<std::uint64_t, 6> valid{};  // per APID, in the order of kAllApids
    nlohmann::json rejected = {{"crc", 0}, {"length", 0}, {"version", 0}, {"apid", 0}, {"truncated", 0}, {"non_finite", 0}};
    bool complete = false;
    bool dirty = false;
    [[nodiscard]] nlohmann::json counts() const {
      nlohmann::json j = nlohmann::json::object();
      for (telemetry::Apid a : telemetry::kAllApids) j[std::string(telemetry::apid_name(a))] = {{"valid", valid[telemetry::apid_index(a)]}};
      return j;
    }
  };
  enum class Read { none, all, held };

  void work(const bus::Message* m) override;
  void take_live_input();
  void take_index_files();
  Read read_new_bytes(const std::string& path);

  std::map<std::string, Day> days_;
  std::map<std::string, std::pair<std::uintmax_t, std::chrono::steady_clock::time_point>> sizes_;  // size, since when
  std::set<std::string> complete_now_;
  std::string last_date_;  // day of the last accepted packet
  double max_time_ = 0.0;
  std::chrono::steady_clock::time_point last_data_ = std::chrono::steady_clock::now();
  zmq::socket_t input_;
  std::map<std::string, std::string> index_seen_;  // path → size@mtime read last
};

}  // namespace fgmcal::pipeline
