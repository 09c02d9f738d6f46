// The ingest history rebuilt from the archive (see rebuild.hpp).
#include "fgmcal/pipeline/rebuild.hpp"

#include <filesystem>
#include <list>
#include <map>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "dates.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/pipeline/ingest.hpp"
#include "fgmcal/store/store.hpp"
#include "fgmcal/telemetry/reader.hpp"
#include "spool.hpp"

namespace fgmcal::pipeline {
namespace fs = std::filesystem;

std::vector<std::pair<std::string, std::string>> archive_days(const std::string& folder) {
  std::vector<std::pair<std::string, std::string>> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(folder, ec)) {
    const std::string f = e.path().filename().string();
    if (!e.is_regular_file() || f.size() != 20 || f.rfind("MSS1A_", 0) != 0 || f.substr(16) != ".bin") continue;
    out.emplace_back(f.substr(6, 10), e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

void require_database_beside_archive(const std::string& database, const std::string& archive_folder) {
  std::error_code ec;
  const bool present = fs::exists(database, ec);
  const auto size = present ? fs::file_size(database, ec) : 0;
  if (present && (ec || size > 0)) return;
  std::size_t days = 0;
  std::string first, last;
  for (const auto& [date, path] : archive_days(archive_folder)) {
    if (fs::file_size(path, ec) == 0 || ec) continue;
    if (days++ == 0) first = date;
    last = date;
  }
  if (days == 0) return;
  throw std::runtime_error(database + ": the database is " + (present ? "empty" : "missing") + " while the archive " +
                           archive_folder + " holds " + std::to_string(days) + " day(s) (" + first + " to " + last +
                           "); restore the database, or rebuild its ingest history from the archive with "
                           "`fgmcal store rebuild --config FILE`");
}

namespace {

// One archive read in order: its valid packets per APID and its last time tag. An archive holds
// only packets ingest accepted, so anything the reader refuses means the file is damaged.
struct ArchiveDay {
  spool::PerApid valid{};
  std::uint64_t octets = 0, packets = 0;
  double max_time = 0.0;
};

ArchiveDay read_archive(const std::string& path) {
  ArchiveDay d;
  telemetry::ReaderOptions o;
  o.max_time_jump_s = 2 * 86400.0;  // a day's archive spans one day
  o.validate();
  telemetry::PacketReader r(o, [&](const telemetry::Packet& p) {
    d.max_time = std::max(d.max_time, time::TaiTime::from_cuc(p.time).seconds_since_1958());
  }, [&](const telemetry::RejectEvent& e) {
    throw std::runtime_error(path + ": octet " + std::to_string(e.offset) + " of the archive is not a valid packet (" +
                             std::string(telemetry::status_name(e.reason)) + "): the archive is damaged");
  });
  r.feed_files({path});
  for (telemetry::Apid a : telemetry::kAllApids) {
    const auto k = static_cast<std::size_t>(telemetry::apid_index(a));
    d.valid[k] = r.stats().of(a).valid;
    d.packets += d.valid[k];
    if (r.stats().of(a).duplicates + r.stats().of(a).conflicts > 0)
      throw std::runtime_error(path + ": the archive holds a packet twice (" + std::string(telemetry::apid_name(a)) +
                               "): the archive is damaged");
  }
  d.octets = fs::file_size(path);
  return d;
}

// Whether every packet the ingest reader would accept from a spool file is in the archive. The
// days' indexes are loaded a few at a time, as ingest does.
class ArchivedCheck {
 public:
  explicit ArchivedCheck(const config::Config& c) : c_(c) {}
  bool all_archived(const std::string& path) {
    bool all = true;
    std::vector<std::uint8_t> encoded;  // one buffer for the file's packets
    telemetry::PacketReader r(spool::reader_options(c_), [&](const telemetry::Packet& p) {
      if (!all) return;
      encoded.clear();
      telemetry::encode(p, encoded);
      const double t = time::TaiTime::from_cuc(p.time).seconds_since_1958();
      if (index(date_of_(t)).insert(telemetry::packet_key(p.apid, p.time), telemetry::payload_hash(encoded)) !=
          DayIndex::Verdict::duplicate)
        all = false;
    });
    r.feed_files({path});
    return all;
  }

 private:
  DayIndex& index(const std::string& date) {
    auto it = loaded_.find(date);
    if (it != loaded_.end()) return it->second;
    if (loaded_.size() >= 3) {
      loaded_.erase(order_.front());
      order_.pop_front();
    }
    DayIndex d;
    std::error_code ec;
    const std::string f = c_.archive_file(date);
    d.load(f, fs::exists(f, ec) ? fs::file_size(f, ec) : 0);
    order_.push_back(date);
    return loaded_[date] = std::move(d);
  }
  const config::Config& c_;
  dates::DateOf date_of_;
  std::map<std::string, DayIndex> loaded_;
  std::list<std::string> order_;
};

}  // namespace

RebuildReport rebuild_ingest_history(const config::Config& c, bool force) {
  fs::create_directories(fs::absolute(c.paths.database).parent_path());
  std::error_code ec;
  if (fs::exists(c.paths.database, ec) && fs::file_size(c.paths.database, ec) == 0) fs::remove(c.paths.database);
  store::Store db(c.paths.database, store::Store::Mode::read_write);
  if (!force && !db.ingest_days().empty())
    throw std::runtime_error(c.paths.database + ": the database already has an ingest history (" +
                             std::to_string(db.ingest_days().size()) + " days); give --force to replace it from the archive");
  RebuildReport report;
  store::IngestBatch batch;
  std::map<std::string, ArchiveDay> days;
  double max_time = 0.0;
  for (const auto& [date, path] : archive_days(c.paths.archive)) {
    const ArchiveDay d = read_archive(path);
    if (d.octets == 0) continue;
    max_time = std::max(max_time, d.max_time);
    days[date] = d;
  }
  for (const auto& [date, d] : days) {
    const bool complete = max_time >= dates::tai(dates::next(date)) + c.ingest.day_grace_s;
    batch.days.push_back({date, spool::counts_json(d.valid, {}, {}), spool::rejected_json({}), complete, ""});
    batch.archive_octets.emplace_back(date, d.octets);
    ++report.days;
    report.complete_days += complete ? 1 : 0;
    report.packets += d.packets;
    report.octets += d.octets;
  }
  batch.cursors.emplace_back("archive_sizes", "tracked");
  batch.cursors.emplace_back("max_time", std::to_string(max_time));
  batch.cursors.emplace_back("pending_rejected", "{}");
  // The spool: a file whose packets are all archived was read before the loss; any other is
  // read again from its start (the archive judging each packet, so nothing is doubled).
  ArchivedCheck check(c);
  std::vector<std::string> spooled;
  for (const auto& e : fs::directory_iterator(c.paths.spool, ec))
    if (e.is_regular_file() && e.path().filename().string()[0] != '.') spooled.push_back(e.path().string());
  std::sort(spooled.begin(), spooled.end());
  for (const auto& f : spooled) {
    const std::string name = fs::path(f).filename().string();
    if (check.all_archived(f)) {
      const auto size = fs::file_size(f);
      batch.cursors.emplace_back("offset:" + name, std::to_string(size));
      batch.cursors.emplace_back("ident:" + name, spool::prefix_identity(f, size));
      ++report.spool_files_read;
    } else {
      batch.cursors.emplace_back("offset:" + name, "0");
      ++report.spool_files_reread;
    }
  }
  batch.cursors.emplace_back("rebuilt", nlohmann::json{{"utc", time::now_utc()},
                                                      {"days", report.days},
                                                      {"note", "counts of duplicates, conflicts and rejects before the "
                                                               "rebuild were in the lost database"}}.dump());
  db.commit_ingest("ingest", batch);
  spdlog::info("event=ingest_history_rebuilt database={} days={} complete={} packets={} spool_read={} spool_reread={}",
               c.paths.database, report.days, report.complete_days, report.packets, report.spool_files_read,
               report.spool_files_reread);
  return report;
}

}  // namespace fgmcal::pipeline
