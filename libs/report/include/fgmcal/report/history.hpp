// The stored history as JSON, one array of records per kind: the output of
// `fgmcal history --format json` and of the dashboard's /api/*, so that both
// give the same numbers. An unusable unit's estimates are null beside its
// reason, also in records written before they were stored that way.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fgmcal/store/store.hpp"

namespace fgmcal::report {

/// The kinds: scalar, euler, residuals, ingest, inversions, periodogram, indices, products, applied
/// (what each product applies, from its calibration product), failures, status.
const std::vector<std::string>& history_kinds();

/// The processing baseline BB and file version VV of a product file's name (ICD §7:
/// MSS1A_<type>_…_BBVV.<extension>); empty strings for a name without them.
std::pair<std::string, std::string> baseline_and_file_version(const std::string& path);

/// The records of one kind in [from, to) (UTC dates; empty: open; ignored by the kinds
/// that are not per day). Throws std::invalid_argument for an unknown kind.
nlohmann::json history_json(store::Store& s, const std::string& kind, const std::string& from = "",
                            const std::string& to = "");

}  // namespace fgmcal::report
