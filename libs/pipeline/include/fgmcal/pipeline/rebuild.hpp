// The ingest history rebuilt from the archive, for a database lost (or never
// backed up) while the archive survived: the archive is the record of what was
// accepted, so each day's valid packets per APID, the archive sizes, the time
// cursor and the completion of each day follow from it. What only the lost
// database knew (duplicates, conflicts and rejects counted before the loss) is
// not invented: those counts start again from zero, and the rebuild is
// recorded (cursor ingest/rebuilt). Spool files whose every packet is in the
// archive are marked read to their end; the others are read again from their
// start by ingest, the archive judging each packet.
//
// Also the start-up rule that makes a lost database an error instead of a new
// history: a database that is missing or empty beside a non-empty archive is
// refused, naming both and this rebuild.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "fgmcal/config/config.hpp"

namespace fgmcal::pipeline {

/// The day archives of a folder (MSS1A_YYYY-MM-DD.bin), by date: (date, path).
std::vector<std::pair<std::string, std::string>> archive_days(const std::string& folder);

/// Throws std::runtime_error when `database` is missing or zero-length while the archive
/// folder holds a non-empty day archive: the history would silently start again and judge
/// every archived packet a duplicate.
void require_database_beside_archive(const std::string& database, const std::string& archive_folder);

struct RebuildReport {
  std::size_t days = 0, complete_days = 0;
  std::uint64_t packets = 0, octets = 0;
  std::size_t spool_files_read = 0;    ///< every packet archived: marked read to the end
  std::size_t spool_files_reread = 0;  ///< left to be read again from the start
};

/// Rebuilds the ingest tables of c.paths.database from c.paths.archive (creating the database
/// if it is missing or empty). Refuses a database that already has an ingest history unless
/// `force`. Throws std::runtime_error naming an archive that is not a sequence of valid packets.
/// The services must be stopped.
RebuildReport rebuild_ingest_history(const config::Config& c, bool force);

}  // namespace fgmcal::pipeline
