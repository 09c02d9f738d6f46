// What ingest and the rebuild of its history share (internal to fgmcal::pipeline): the
// identity of a spool file at a read offset, the reader options of the configuration, and
// the shape of a day's counts in the store.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "fgmcal/config/config.hpp"
#include "fgmcal/telemetry/reader.hpp"

namespace fgmcal::pipeline::spool {

/// A spool file's identity at a read offset: SHA-256 of its first 64 KiB, of the 64 KiB before
/// the offset, and of the offset.
std::string prefix_identity(const std::string& path, std::uint64_t offset);

/// The reader options of ingest (the mission window without the wall-clock bound).
telemetry::ReaderOptions reader_options(const config::Config& c);

using PerApid = std::array<std::uint64_t, 6>;  // in the order of telemetry::kAllApids
/// A day's counts as stored: per APID name, valid, duplicates and conflicts.
nlohmann::json counts_json(const PerApid& valid, const PerApid& duplicates, const PerApid& conflicts, const PerApid& gaps = {},
                           const PerApid& missing_packets = {});
/// A day's rejects as stored: every reason of the reader, with its count (0 when absent), and
/// the live input's reasons (live_frame, live_rate, live_full) when present.
nlohmann::json rejected_json(const std::map<std::string, std::uint64_t>& rejected);

}  // namespace fgmcal::pipeline::spool
