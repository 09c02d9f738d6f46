// The SQLite store: migrations, and every statement of the system (see store.hpp).
#include "fgmcal/store/store.hpp"

#include <SQLiteCpp/Statement.h>
#include <SQLiteCpp/Transaction.h>
#include <SQLiteCpp/VariadicBind.h>
#include <sqlite3.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <thread>

#include "fgmcal/core/fault.hpp"
#include "fgmcal/core/time.hpp"

namespace fgmcal::store {
namespace {

// Ordered migrations: element k takes the schema from version k to k + 1.
const std::vector<const char*> kMigrations = {
    R"sql(
CREATE TABLE ingest_day (
  date TEXT PRIMARY KEY,
  counts_json TEXT NOT NULL,
  rejected_json TEXT NOT NULL,
  complete INTEGER NOT NULL DEFAULT 0,
  updated_utc TEXT NOT NULL
);
CREATE TABLE scalar_day (
  date TEXT PRIMARY KEY,
  usable INTEGER NOT NULL,
  rms_nT REAL,
  record_json TEXT NOT NULL,
  software_version TEXT NOT NULL,
  config_hash TEXT NOT NULL,
  computed_utc TEXT NOT NULL
);
CREATE TABLE euler_segment (
  start_utc TEXT PRIMARY KEY,
  end_utc TEXT NOT NULL,
  usable INTEGER NOT NULL,
  alpha_deg REAL, beta_deg REAL, gamma_deg REAL,
  record_json TEXT NOT NULL,
  software_version TEXT NOT NULL,
  config_hash TEXT NOT NULL,
  computed_utc TEXT NOT NULL
);
CREATE TABLE residual_stats (
  segment_start_utc TEXT NOT NULL,
  kind TEXT NOT NULL,
  component TEXT NOT NULL,
  n INTEGER NOT NULL, mean REAL, std REAL, rms REAL,
  PRIMARY KEY (segment_start_utc, kind, component)
);
CREATE TABLE calibration_version (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  scalar_date TEXT NOT NULL,
  scalar_computed_utc TEXT NOT NULL,
  euler_start_utc TEXT NOT NULL,
  euler_computed_utc TEXT NOT NULL,
  created_utc TEXT NOT NULL,
  UNIQUE (scalar_date, scalar_computed_utc, euler_start_utc, euler_computed_utc)
);
CREATE TABLE product (
  date TEXT PRIMARY KEY,
  path TEXT NOT NULL,
  calibration_version INTEGER NOT NULL REFERENCES calibration_version(id),
  rows INTEGER NOT NULL,
  written_utc TEXT NOT NULL
);
CREATE TABLE cursor (
  service TEXT NOT NULL,
  key TEXT NOT NULL,
  value TEXT NOT NULL,
  updated_utc TEXT NOT NULL,
  PRIMARY KEY (service, key)
);
)sql",
    R"sql(
CREATE TABLE periodogram (
  param TEXT PRIMARY KEY,
  n INTEGER NOT NULL,
  period_days REAL, power REAL, false_alarm REAL,
  computed_utc TEXT NOT NULL
);
CREATE TABLE index_file (
  path TEXT PRIMARY KEY,
  format TEXT NOT NULL,
  n_values INTEGER NOT NULL,
  problems_json TEXT NOT NULL,
  modified TEXT NOT NULL,
  checked_utc TEXT NOT NULL
);
)sql",
    R"sql(
CREATE TABLE inversion (
  name TEXT NOT NULL,
  period_start TEXT NOT NULL,
  period_end TEXT NOT NULL,
  alpha_deg REAL, beta_deg REAL, gamma_deg REAL,
  sigma_alpha_arcsec REAL, sigma_beta_arcsec REAL, sigma_gamma_arcsec REAL,
  converged INTEGER NOT NULL,
  iterations INTEGER NOT NULL,
  n_values INTEGER NOT NULL,
  shc_file TEXT NOT NULL,
  report_json TEXT NOT NULL,
  software_version TEXT NOT NULL,
  computed_utc TEXT NOT NULL,
  PRIMARY KEY (name, period_start, period_end)
);
)sql",
    R"sql(
ALTER TABLE ingest_day ADD COLUMN revision INTEGER NOT NULL DEFAULT 0;
ALTER TABLE scalar_day ADD COLUMN source_revision INTEGER NOT NULL DEFAULT 0;
ALTER TABLE scalar_day ADD COLUMN revision INTEGER NOT NULL DEFAULT 0;
ALTER TABLE euler_segment ADD COLUMN source_revision INTEGER NOT NULL DEFAULT 0;
ALTER TABLE euler_segment ADD COLUMN revision INTEGER NOT NULL DEFAULT 0;
ALTER TABLE index_file ADD COLUMN revision INTEGER NOT NULL DEFAULT 0;
CREATE TABLE counter (name TEXT PRIMARY KEY, value INTEGER NOT NULL);
INSERT INTO counter VALUES ('revision', 0);
CREATE TABLE archive_file (
  date TEXT PRIMARY KEY,
  octets INTEGER NOT NULL,
  updated_utc TEXT NOT NULL
);
CREATE TABLE unit_failure (
  kind TEXT NOT NULL,
  unit TEXT NOT NULL,
  attempts INTEGER NOT NULL,
  reason TEXT NOT NULL,
  first_utc TEXT NOT NULL,
  last_utc TEXT NOT NULL,
  PRIMARY KEY (kind, unit)
);
)sql",
    R"sql(
CREATE TABLE product_version (
  date TEXT NOT NULL,
  fingerprint TEXT NOT NULL,
  version INTEGER NOT NULL,
  inputs_json TEXT NOT NULL,
  created_utc TEXT NOT NULL,
  PRIMARY KEY (date, fingerprint),
  UNIQUE (date, version)
);
CREATE TABLE product_v5 (
  date TEXT PRIMARY KEY,
  path TEXT NOT NULL,
  calibration_version INTEGER NOT NULL,
  rows INTEGER NOT NULL,
  written_utc TEXT NOT NULL,
  sha256 TEXT NOT NULL DEFAULT '',
  files_json TEXT NOT NULL DEFAULT '[]'
);
INSERT INTO product_v5 (date, path, calibration_version, rows, written_utc)
  SELECT date, path, calibration_version, rows, written_utc FROM product;
DROP TABLE product;
ALTER TABLE product_v5 RENAME TO product;
DROP TABLE calibration_version;
)sql",
    // v6: the state of each service, recorded by the service itself, for the dashboard and /metrics.
    R"sql(
CREATE TABLE service_status (
  service TEXT PRIMARY KEY,
  state TEXT NOT NULL,
  host TEXT NOT NULL DEFAULT '',
  pid INTEGER NOT NULL DEFAULT 0,
  started_utc TEXT NOT NULL,
  heartbeat_utc TEXT NOT NULL,
  last_unit_kind TEXT NOT NULL DEFAULT '',
  last_unit TEXT NOT NULL DEFAULT '',
  last_unit_utc TEXT NOT NULL DEFAULT '',
  units_done INTEGER NOT NULL DEFAULT 0,
  units_failed INTEGER NOT NULL DEFAULT 0,
  interval_s REAL NOT NULL DEFAULT 5
);
)sql",
    // v7: the scalar calibration as a B-spline curve in time (calibration.model = spline): each fit of a
    // trailing window with its revision, and the curve at 12:00 UTC of each day (the latest fit covering it).
    R"sql(
CREATE TABLE scalar_curve (
  revision INTEGER PRIMARY KEY,
  window_from TEXT NOT NULL,
  window_to TEXT NOT NULL,
  usable INTEGER NOT NULL,
  curve_json TEXT NOT NULL,
  software_version TEXT NOT NULL,
  config_hash TEXT NOT NULL,
  computed_utc TEXT NOT NULL,
  source_revision INTEGER NOT NULL
);
CREATE TABLE scalar_spline_day (
  date TEXT PRIMARY KEY,
  usable INTEGER NOT NULL,
  rms_nT REAL,
  record_json TEXT NOT NULL,
  curve_revision INTEGER NOT NULL,
  computed_utc TEXT NOT NULL
);
)sql",
    // v8: the Euler angles as a B-spline curve in time, in the same shape: each fit of a trailing
    // window, and the curve at the middle of each segment (the latest fit covering it).
    R"sql(
CREATE TABLE euler_curve (
  revision INTEGER PRIMARY KEY,
  window_from TEXT NOT NULL,
  window_to TEXT NOT NULL,
  usable INTEGER NOT NULL,
  curve_json TEXT NOT NULL,
  software_version TEXT NOT NULL,
  config_hash TEXT NOT NULL,
  computed_utc TEXT NOT NULL,
  source_revision INTEGER NOT NULL
);
CREATE TABLE euler_spline_segment (
  start_utc TEXT PRIMARY KEY,
  end_utc TEXT NOT NULL,
  usable INTEGER NOT NULL,
  record_json TEXT NOT NULL,
  curve_revision INTEGER NOT NULL,
  computed_utc TEXT NOT NULL
);
)sql",
};

int open_flags(Store::Mode m) {
  return m == Store::Mode::read_only ? SQLite::OPEN_READONLY : (SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
}

std::string range_sql(const char* column, const std::string& from, const std::string& to) {
  std::string w;
  if (!from.empty()) w += std::string(" AND ") + column + " >= :from";
  if (!to.empty()) w += std::string(" AND ") + column + " < :to";
  return w;
}

void bind_range(SQLite::Statement& q, const std::string& from, const std::string& to) {
  if (!from.empty()) q.bind(":from", from);
  if (!to.empty()) q.bind(":to", to);
}

// A number of a record, or NaN (bound as SQL NULL) where it is missing or null (an unusable estimate).
double number_or_null(const nlohmann::json& j, const char* key) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>() : std::nan("");
}

// One statement with its values bound in order (bool and long as SQLite integers).
template <class... V>
void exec_bound(SQLite::Database& db, const std::string& sql, const V&... v) {
  SQLite::Statement q(db, sql);
  SQLite::bind(q, v...);
  q.exec();
}

// An upsert: INSERT INTO table (columns) VALUES (?, …) and, on a conflict on `key`,
// every other column from the new row.
std::string upsert_sql(const char* table, const std::vector<const char*>& columns, const char* key) {
  std::string cols, marks, set;
  const std::string k = std::string(", ") + key + ",";
  for (const char* c : columns) {
    cols += std::string(cols.empty() ? "" : ", ") + c;
    marks += marks.empty() ? "?" : ", ?";
    if (k.find(std::string(" ") + c + ",") == std::string::npos) set += std::string(set.empty() ? "" : ", ") + c + " = excluded." + c;
  }
  return std::string("INSERT INTO ") + table + " (" + cols + ") VALUES (" + marks + ") ON CONFLICT(" + key +
         ") DO UPDATE SET " + set;
}

// An upsert in its own write transaction.
template <class... V>
void upsert(SQLite::Database& db, const char* table, const std::vector<const char*>& columns, const char* key,
            const V&... v) {
  SQLite::Transaction tx(db, SQLite::TransactionBehavior::IMMEDIATE);
  exec_bound(db, upsert_sql(table, columns, key), v...);
  tx.commit();
}

std::int64_t i64(long v) { return static_cast<std::int64_t>(v); }
// JSON text of a value; octets that are not UTF-8 (from a bad input file) become U+FFFD rather than an error.
std::string text(const nlohmann::json& j) { return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace); }

// The next revision, inside the caller's write transaction.
std::int64_t next_revision(SQLite::Database& db) {
  db.exec("UPDATE counter SET value = value + 1 WHERE name = 'revision'");
  return db.execAndGet("SELECT value FROM counter WHERE name = 'revision'").getInt64();
}
// A JSON column of a row. A text that does not parse is the database's damage: reading for a
// service (read-write), it is an error naming the table and the row; reading for a view
// (read-only: the dashboard, the history), the row is kept as {"unreadable": why} and named in
// `unreadable`, so one bad record does not hide the others.
nlohmann::json json_of(SQLite::Statement& q, int col, const char* table, std::vector<std::string>* unreadable) {
  const std::string text = q.getColumn(col).getString();
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    const std::string why = std::string(table) + " " + q.getColumn(0).getString() + ": column " +
                            q.getColumnName(col) + " is not valid JSON (" + e.what() + ")";
    if (!unreadable) throw StoreError(why);
    if (std::find(unreadable->begin(), unreadable->end(), why) == unreadable->end()) unreadable->push_back(why);
    return {{"unreadable", why}};
  }
}

int flag(bool b) { return b ? 1 : 0; }
std::string stamp(const std::string& t) { return t.empty() ? time::now_utc() : t; }

}  // namespace

bool Store::is_busy(const std::exception& e) {
  const auto* s = dynamic_cast<const SQLite::Exception*>(&e);
  return s && (s->getErrorCode() == SQLITE_BUSY || s->getErrorCode() == SQLITE_LOCKED);
}

Store::Store(const std::string& path, Mode mode, int busy_timeout_ms) try
    : path_(path), db_(path, open_flags(mode), busy_timeout_ms), read_only_(mode == Mode::read_only) {
  if (!read_only_) {
    // Services starting together all open (and the first creates) the database: setting WAL
    // and migrating wait up to 30 s for each other, then writes wait busy_timeout_ms.
    // SQLite answers some of these at once with SQLITE_BUSY rather than calling the busy
    // handler (switching to WAL while another connection opens a new file, a lock upgrade it
    // would deadlock on): tried again, with a growing pause, until the same 30 s have passed.
    db_.setBusyTimeout(std::max(busy_timeout_ms, 30000));
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::milliseconds(std::max(busy_timeout_ms, 30000));
    for (int pause_ms = 20;; pause_ms = std::min(2 * pause_ms, 1000)) {
      try {
        db_.exec("PRAGMA journal_mode=WAL");
        db_.exec("PRAGMA synchronous=NORMAL");
        db_.exec("PRAGMA foreign_keys=ON");
        migrate();
        break;
      } catch (const SQLite::Exception& e) {
        if (!is_busy(e) || std::chrono::steady_clock::now() >= give_up) throw;
        std::this_thread::sleep_for(std::chrono::milliseconds(pause_ms));
      }
    }
    db_.setBusyTimeout(busy_timeout_ms);
  } else if (schema_version() > kSchemaVersion) {
    throw StoreError(path + ": schema version " + std::to_string(schema_version()) + " is newer than this program's " +
                     std::to_string(kSchemaVersion));
  }
} catch (const SQLite::Exception& e) {
  throw StoreError(path + ": " + e.what());
}

int Store::schema_version() { return db_.execAndGet("PRAGMA user_version").getInt(); }

void Store::migrate() {
  const int v = schema_version();
  if (v > kSchemaVersion) {
    throw StoreError(path_ + ": schema version " + std::to_string(v) + " is newer than this program's " +
                     std::to_string(kSchemaVersion));
  }
  for (int k = v; k < kSchemaVersion; ++k) {
    // Under the write lock, look again: another process may have migrated meanwhile.
    SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
    if (schema_version() > k) continue;
    db_.exec(kMigrations[static_cast<std::size_t>(k)]);
    db_.exec("PRAGMA user_version = " + std::to_string(k + 1));
    tx.commit();
  }
}

namespace {
const std::vector<const char*> kIngestColumns{"date", "counts_json", "rejected_json", "complete", "updated_utc", "revision"};
}  // namespace

void Store::put_ingest_day(const IngestDay& d) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  exec_bound(db_, upsert_sql("ingest_day", kIngestColumns, "date"), d.date, text(d.counts), text(d.rejected),
             flag(d.complete), stamp(d.updated_utc), next_revision(db_));
  tx.commit();
}

void Store::commit_ingest(const std::string& service, const IngestBatch& b) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  const std::string now = time::now_utc();
  for (const auto& d : b.days) {
    exec_bound(db_, upsert_sql("ingest_day", kIngestColumns, "date"), d.date, text(d.counts), text(d.rejected),
               flag(d.complete), now, next_revision(db_));
  }
  for (const auto& [date, octets] : b.archive_octets) {
    exec_bound(db_, upsert_sql("archive_file", {"date", "octets", "updated_utc"}, "date"), date,
               static_cast<std::int64_t>(octets), now);
  }
  for (const auto& [key, value] : b.cursors) {
    exec_bound(db_, upsert_sql("cursor", {"service", "key", "value", "updated_utc"}, "service, key"), service, key, value, now);
  }
  fault::point("store.commit_ingest");  // the write lock held, the transaction open
  tx.commit();
}

std::vector<std::pair<std::string, std::uint64_t>> Store::archive_sizes() {
  SQLite::Statement q(db_, "SELECT date, octets FROM archive_file ORDER BY date");
  std::vector<std::pair<std::string, std::uint64_t>> out;
  while (q.executeStep()) out.emplace_back(q.getColumn(0).getString(), static_cast<std::uint64_t>(q.getColumn(1).getInt64()));
  return out;
}

long Store::revision() { return static_cast<long>(db_.execAndGet("SELECT value FROM counter WHERE name = 'revision'").getInt64()); }

void Store::record_failure(const std::string& kind, const std::string& unit, const std::string& reason) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  const std::string now = time::now_utc();
  exec_bound(db_,
             "INSERT INTO unit_failure (kind, unit, attempts, reason, first_utc, last_utc) VALUES (?, ?, 1, ?, ?, ?) "
             "ON CONFLICT(kind, unit) DO UPDATE SET attempts = attempts + 1, reason = excluded.reason, last_utc = excluded.last_utc",
             kind, unit, reason, now, now);
  tx.commit();
}

void Store::clear_failure(const std::string& kind, const std::string& unit) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  exec_bound(db_, "DELETE FROM unit_failure WHERE kind = ? AND unit = ?", kind, unit);
  tx.commit();
}

std::vector<UnitFailure> Store::failures() {
  SQLite::Statement q(db_, "SELECT kind, unit, reason, attempts, first_utc, last_utc FROM unit_failure ORDER BY kind, unit");
  std::vector<UnitFailure> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(), q.getColumn(1).getString(), q.getColumn(2).getString(),
                   static_cast<long>(q.getColumn(3).getInt64()), q.getColumn(4).getString(), q.getColumn(5).getString()});
  }
  return out;
}

void Store::put_service_status(const ServiceStatus& st) {
  upsert(db_, "service_status",
         {"service", "state", "host", "pid", "started_utc", "heartbeat_utc", "last_unit_kind", "last_unit", "last_unit_utc",
          "units_done", "units_failed", "interval_s"},
         "service", st.service, st.state, st.host, i64(st.pid), st.started_utc, stamp(st.heartbeat_utc), st.last_unit_kind,
         st.last_unit, st.last_unit_utc, i64(st.units_done), i64(st.units_failed), st.interval_s);
}

void Store::touch_service_status(const std::string& service, const std::string& state, const std::string& heartbeat_utc) {
  SQLite::Statement q(db_, "UPDATE service_status SET state = ?, heartbeat_utc = ? WHERE service = ?");
  q.bind(1, state);
  q.bind(2, stamp(heartbeat_utc));
  q.bind(3, service);
  q.exec();
}

std::vector<ServiceStatus> Store::service_status() {
  SQLite::Statement q(db_, "SELECT service, state, host, pid, started_utc, heartbeat_utc, last_unit_kind, last_unit, "
                           "last_unit_utc, units_done, units_failed, interval_s FROM service_status ORDER BY service");
  std::vector<ServiceStatus> out;
  while (q.executeStep()) {
    ServiceStatus st;
    st.service = q.getColumn(0).getString();
    st.state = q.getColumn(1).getString();
    st.host = q.getColumn(2).getString();
    st.pid = static_cast<long>(q.getColumn(3).getInt64());
    st.started_utc = q.getColumn(4).getString();
    st.heartbeat_utc = q.getColumn(5).getString();
    st.last_unit_kind = q.getColumn(6).getString();
    st.last_unit = q.getColumn(7).getString();
    st.last_unit_utc = q.getColumn(8).getString();
    st.units_done = static_cast<long>(q.getColumn(9).getInt64());
    st.units_failed = static_cast<long>(q.getColumn(10).getInt64());
    st.interval_s = q.getColumn(11).getDouble();
    out.push_back(st);
  }
  return out;
}

std::vector<IngestDay> Store::ingest_days(const std::string& from, const std::string& to, bool with_counts) {
  SQLite::Statement q(db_, std::string("SELECT date, ") + (with_counts ? "counts_json, rejected_json" : "NULL, NULL") +
                               ", complete, updated_utc, revision FROM ingest_day WHERE 1=1" + range_sql("date", from, to) +
                               " ORDER BY date");
  bind_range(q, from, to);
  std::vector<IngestDay> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(),
                   with_counts ? json_of(q, 1, "ingest_day", tolerant()) : nlohmann::json(),
                   with_counts ? json_of(q, 2, "ingest_day", tolerant()) : nlohmann::json(),
                   q.getColumn(3).getInt() != 0, q.getColumn(4).getString(), static_cast<long>(q.getColumn(5).getInt64())});
  }
  return out;
}

void Store::put_scalar(const ScalarRecord& r) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  exec_bound(db_,
             upsert_sql("scalar_day",
                        {"date", "usable", "rms_nT", "record_json", "software_version", "config_hash", "computed_utc",
                         "source_revision", "revision"},
                        "date"),
             r.date, flag(r.record.value("usable", false)), number_or_null(r.record, "rms_nT"), text(r.record),
             r.software_version, r.config_hash, stamp(r.computed_utc), i64(r.source_revision), next_revision(db_));
  fault::point("store.put_scalar");
  tx.commit();
}

namespace {
const char* curve_table(Curve k) { return k == Curve::scalar ? "scalar_curve" : "euler_curve"; }
}  // namespace

long Store::put_curve(Curve kind, const CurveRecord& c, const std::vector<std::pair<std::string, nlohmann::json>>& units) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  const std::int64_t rev = next_revision(db_);
  const std::string when = stamp(c.computed_utc);
  exec_bound(db_,
             std::string("INSERT INTO ") + curve_table(kind) +
                 " (revision, window_from, window_to, usable, curve_json, software_version, config_hash, "
                 "computed_utc, source_revision) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
             rev, c.window_from, c.window_to, flag(c.curve.value("usable", false)), text(c.curve), c.software_version,
             c.config_hash, when, i64(c.source_revision));
  for (const auto& [key, rec] : units) {
    if (kind == Curve::scalar) {
      exec_bound(db_,
                 upsert_sql("scalar_spline_day", {"date", "usable", "rms_nT", "record_json", "curve_revision", "computed_utc"},
                            "date"),
                 key, flag(rec.value("usable", false)), number_or_null(rec, "rms_nT"), text(rec), rev, when);
    } else {
      exec_bound(db_,
                 upsert_sql("euler_spline_segment",
                            {"start_utc", "end_utc", "usable", "record_json", "curve_revision", "computed_utc"}, "start_utc"),
                 key, rec.value("end_utc", std::string()), flag(rec.value("usable", false)), text(rec), rev, when);
    }
  }
  tx.commit();
  return static_cast<long>(rev);
}

namespace {
// The columns of a curve row, in the order both curve queries select them.
constexpr const char* kCurveColumns =
    "window_from, window_to, software_version, config_hash, computed_utc, source_revision, revision, usable";
CurveRecord curve_row(SQLite::Statement& q, bool with_curve, std::vector<std::string>* unreadable) {
  CurveRecord c;
  c.window_from = q.getColumn(0).getString();
  c.window_to = q.getColumn(1).getString();
  c.software_version = q.getColumn(2).getString();
  c.config_hash = q.getColumn(3).getString();
  c.computed_utc = q.getColumn(4).getString();
  c.source_revision = static_cast<long>(q.getColumn(5).getInt64());
  c.revision = static_cast<long>(q.getColumn(6).getInt64());
  c.usable = q.getColumn(7).getInt() != 0;
  if (with_curve) c.curve = json_of(q, 8, "curve", unreadable);
  return c;
}
}  // namespace

std::vector<CurveRecord> Store::curves(Curve kind, bool with_curve) {
  SQLite::Statement q(db_, std::string("SELECT ") + kCurveColumns + (with_curve ? ", curve_json" : "") + " FROM " +
                               curve_table(kind) + " ORDER BY revision");
  std::vector<CurveRecord> out;
  while (q.executeStep()) out.push_back(curve_row(q, with_curve, tolerant()));
  return out;
}

std::optional<CurveRecord> Store::curve_covering(Curve kind, const std::string& date) {
  SQLite::Statement q(db_, std::string("SELECT ") + kCurveColumns + ", curve_json FROM " + curve_table(kind) +
                               " WHERE usable = 1 AND window_from <= ? AND ? < window_to "
                               "ORDER BY window_to, revision DESC LIMIT 1");
  q.bind(1, date);
  q.bind(2, date);
  if (!q.executeStep()) return std::nullopt;
  return curve_row(q, true, tolerant());
}

std::string euler_curve_window_end(const std::vector<EulerRecord>& segments) {
  for (auto it = segments.rbegin(); it != segments.rend(); ++it)
    if (it->record.value("usable", false)) return it->end_utc.substr(0, 10);
  return "";
}

std::string euler_curve_window_end(const std::vector<SegmentIndex>& segments) {
  for (auto it = segments.rbegin(); it != segments.rend(); ++it)
    if (it->usable) return it->end_utc.substr(0, 10);
  return "";
}

std::optional<CurveRecord> Store::curve(Curve kind, long revision) {
  SQLite::Statement q(db_, std::string("SELECT ") + kCurveColumns + ", curve_json FROM " + curve_table(kind) +
                               " WHERE revision = ?");
  q.bind(1, static_cast<std::int64_t>(revision));
  if (!q.executeStep()) return std::nullopt;
  return curve_row(q, true, tolerant());
}

std::optional<CurveRecord> Store::curve_ending_by(Curve kind, const std::string& date) {
  SQLite::Statement q(db_, std::string("SELECT ") + kCurveColumns + ", curve_json FROM " + curve_table(kind) +
                               " WHERE usable = 1 AND window_to <= ? ORDER BY window_to DESC, revision DESC LIMIT 1");
  q.bind(1, date);
  if (!q.executeStep()) return std::nullopt;
  return curve_row(q, true, tolerant());
}

namespace {
// An Euler record from the columns start_utc, end_utc, record_json, software_version, config_hash,
// computed_utc, source_revision, revision (the order both Euler queries select them in).
EulerRecord euler_row(SQLite::Statement& q, std::vector<std::string>* unreadable) {
  EulerRecord r;
  r.start_utc = q.getColumn(0).getString();
  r.end_utc = q.getColumn(1).getString();
  r.record = json_of(q, 2, "euler_segment", unreadable);
  r.software_version = q.getColumn(3).getString();
  r.config_hash = q.getColumn(4).getString();
  r.computed_utc = q.getColumn(5).getString();
  r.source_revision = static_cast<long>(q.getColumn(6).getInt64());
  r.revision = static_cast<long>(q.getColumn(7).getInt64());
  return r;
}

// The segment's residual statistics (the prepared statement of residual_stats, reset after use).
void read_residuals(SQLite::Statement& rs, EulerRecord& r) {
  rs.bind(1, r.start_utc);
  while (rs.executeStep()) {
    r.residuals[rs.getColumn(0).getString()][rs.getColumn(1).getString()] = {
        {"n", rs.getColumn(2).getInt64()}, {"mean", rs.getColumn(3).getDouble()}, {"std", rs.getColumn(4).getDouble()},
        {"rms", rs.getColumn(5).getDouble()}};
  }
  rs.reset();
}
}  // namespace

std::vector<EulerRecord> Store::euler_spline_segments(const std::string& from, const std::string& to) {
  SQLite::Statement q(db_, "SELECT d.start_utc, d.end_utc, d.record_json, c.software_version, c.config_hash, d.computed_utc, "
                           "c.source_revision, d.curve_revision FROM euler_spline_segment d JOIN euler_curve c "
                           "ON c.revision = d.curve_revision WHERE 1=1" + range_sql("d.start_utc", from, to) +
                           " ORDER BY d.start_utc");
  bind_range(q, from, to);
  std::vector<EulerRecord> out;
  while (q.executeStep()) {
    out.push_back(euler_row(q, tolerant()));
  }
  return out;
}

std::vector<ScalarRecord> Store::scalar_spline_days(const std::string& from, const std::string& to) {
  SQLite::Statement q(db_, "SELECT d.date, d.record_json, c.software_version, c.config_hash, d.computed_utc, "
                           "c.source_revision, d.curve_revision FROM scalar_spline_day d JOIN scalar_curve c "
                           "ON c.revision = d.curve_revision WHERE 1=1" + range_sql("d.date", from, to) +
                           " ORDER BY d.date");
  bind_range(q, from, to);
  std::vector<ScalarRecord> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(), json_of(q, 1, "scalar_spline_day", tolerant()),
                   q.getColumn(2).getString(), q.getColumn(3).getString(), q.getColumn(4).getString(),
                   static_cast<long>(q.getColumn(5).getInt64()), static_cast<long>(q.getColumn(6).getInt64())});
  }
  return out;
}

std::optional<ScalarRecord> Store::scalar(const std::string& date) {
  const auto v = scalar_days(date, date + "~");
  if (v.empty() || v.front().date != date) return std::nullopt;
  return v.front();
}

std::vector<ScalarRecord> Store::scalar_days(const std::string& from, const std::string& to) {
  std::vector<ScalarRecord> out;
  scalar_days(from, to, [&](ScalarRecord& r) { out.push_back(std::move(r)); });
  return out;
}

void Store::scalar_days(const std::string& from, const std::string& to, const std::function<void(ScalarRecord&)>& each) {
  SQLite::Statement q(db_, "SELECT date, record_json, software_version, config_hash, computed_utc, source_revision, revision "
                           "FROM scalar_day WHERE 1=1" + range_sql("date", from, to) + " ORDER BY date");
  bind_range(q, from, to);
  while (q.executeStep()) {
    ScalarRecord r{q.getColumn(0).getString(), json_of(q, 1, "scalar_day", tolerant()),
                   q.getColumn(2).getString(), q.getColumn(3).getString(), q.getColumn(4).getString(),
                   static_cast<long>(q.getColumn(5).getInt64()), static_cast<long>(q.getColumn(6).getInt64())};
    each(r);
  }
}

void Store::put_euler(const EulerRecord& r) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  // An unusable segment has no angles: the columns are NULL (SQLite stores a bound NaN as NULL).
  const double nan = std::nan("");
  const auto e = r.record.contains("euler_deg") && r.record["euler_deg"].is_array()
                     ? r.record["euler_deg"].get<std::vector<double>>()
                     : std::vector<double>{nan, nan, nan};
  exec_bound(db_,
             "INSERT OR REPLACE INTO euler_segment (start_utc, end_utc, usable, alpha_deg, beta_deg, gamma_deg, record_json, "
             "software_version, config_hash, computed_utc, source_revision, revision) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
             r.start_utc, r.end_utc, flag(r.record.value("usable", false)), e.at(0), e.at(1), e.at(2), text(r.record),
             r.software_version, r.config_hash, stamp(r.computed_utc), i64(r.source_revision), next_revision(db_));
  exec_bound(db_, "DELETE FROM residual_stats WHERE segment_start_utc = ?", r.start_utc);
  for (const char* kind : {"model", "vfm"}) {
    if (!r.residuals.contains(kind)) continue;
    for (const auto& [comp, st] : r.residuals[kind].items()) {
      exec_bound(db_, "INSERT INTO residual_stats VALUES (?, ?, ?, ?, ?, ?, ?)", r.start_utc, kind, comp,
                 st.value("n", std::int64_t{0}), st.value("mean", 0.0), st.value("std", 0.0), st.value("rms", 0.0));
    }
  }
  fault::point("store.put_euler");
  tx.commit();
}

namespace {
std::vector<UnitRevision> revisions_of(SQLite::Database& db, const std::string& sql) {
  SQLite::Statement q(db, sql);
  std::vector<UnitRevision> out;
  while (q.executeStep())
    out.push_back({q.getColumn(0).getString(), static_cast<long>(q.getColumn(1).getInt64()),
                   static_cast<long>(q.getColumn(2).getInt64()), q.getColumn(3).getInt() != 0});
  return out;
}
}  // namespace

std::vector<UnitRevision> Store::scalar_revisions() {
  return revisions_of(db_, "SELECT date, source_revision, revision, usable FROM scalar_day ORDER BY date");
}

std::vector<UnitRevision> Store::euler_revisions() {
  return revisions_of(db_, "SELECT start_utc, source_revision, revision, usable FROM euler_segment ORDER BY start_utc");
}

std::vector<SegmentIndex> Store::euler_segment_index() {
  SQLite::Statement q(db_, "SELECT start_utc, end_utc, usable, source_revision, revision FROM euler_segment ORDER BY start_utc");
  std::vector<SegmentIndex> out;
  while (q.executeStep())
    out.push_back({q.getColumn(0).getString(), q.getColumn(1).getString(), q.getColumn(2).getInt() != 0,
                   static_cast<long>(q.getColumn(3).getInt64()), static_cast<long>(q.getColumn(4).getInt64())});
  return out;
}

std::vector<SegmentAngles> Store::euler_angles() {
  SQLite::Statement q(db_, "SELECT start_utc, end_utc, alpha_deg, beta_deg, gamma_deg FROM euler_segment "
                           "WHERE usable = 1 AND alpha_deg IS NOT NULL ORDER BY start_utc");
  std::vector<SegmentAngles> out;
  while (q.executeStep())
    out.push_back({q.getColumn(0).getString(), q.getColumn(1).getString(),
                   {q.getColumn(2).getDouble(), q.getColumn(3).getDouble(), q.getColumn(4).getDouble()}});
  return out;
}

std::vector<EulerRecord> Store::euler_segments(const std::string& from, const std::string& to) {
  std::vector<EulerRecord> out;
  euler_segments(from, to, [&](EulerRecord& r) { out.push_back(std::move(r)); });
  return out;
}

void Store::euler_segments(const std::string& from, const std::string& to, const std::function<void(EulerRecord&)>& each) {
  SQLite::Statement q(db_, "SELECT start_utc, end_utc, record_json, software_version, config_hash, computed_utc, "
                           "source_revision, revision FROM euler_segment WHERE 1=1" +
                               range_sql("start_utc", from, to) + " ORDER BY start_utc");
  bind_range(q, from, to);
  SQLite::Statement rs(db_, "SELECT kind, component, n, mean, std, rms FROM residual_stats WHERE segment_start_utc = ?");
  while (q.executeStep()) {
    EulerRecord r = euler_row(q, tolerant());
    read_residuals(rs, r);
    each(r);
  }
}

std::optional<EulerRecord> Store::euler_segment(const std::string& start_utc) {
  SQLite::Statement q(db_, "SELECT start_utc, end_utc, record_json, software_version, config_hash, computed_utc, "
                           "source_revision, revision FROM euler_segment WHERE start_utc = ?");
  q.bind(1, start_utc);
  if (!q.executeStep()) return std::nullopt;
  EulerRecord r = euler_row(q, tolerant());
  SQLite::Statement rs(db_, "SELECT kind, component, n, mean, std, rms FROM residual_stats WHERE segment_start_utc = ?");
  read_residuals(rs, r);
  return r;
}

std::optional<long> Store::find_product_version(const std::string& date, const std::string& fingerprint) {
  SQLite::Statement q(db_, "SELECT version FROM product_version WHERE date = ? AND fingerprint = ?");
  SQLite::bind(q, date, fingerprint);
  if (!q.executeStep()) return std::nullopt;
  return static_cast<long>(q.getColumn(0).getInt64());
}

long Store::file_version(const std::string& date, long version) {
  SQLite::Statement q(db_, R"sql(
SELECT COUNT(*) FROM product_version AS p
 WHERE p.date = :date AND p.version <= :version
   AND COALESCE(json_extract(p.inputs_json, '$.baseline'), 1) =
       (SELECT COALESCE(json_extract(inputs_json, '$.baseline'), 1) FROM product_version WHERE date = :date AND version = :version)
)sql");
  q.bind(":date", date);
  q.bind(":version", static_cast<std::int64_t>(version));
  q.executeStep();
  return static_cast<long>(q.getColumn(0).getInt64());
}

long Store::product_version(const std::string& date, const std::string& fingerprint, const nlohmann::json& inputs) {
  if (const auto v = find_product_version(date, fingerprint)) return *v;
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  if (const auto v = find_product_version(date, fingerprint)) return *v;  // another writer got there first
  SQLite::Statement q(db_, "SELECT COALESCE(MAX(version), 0) + 1 FROM product_version WHERE date = ?");
  q.bind(1, date);
  q.executeStep();
  const long v = static_cast<long>(q.getColumn(0).getInt64());
  exec_bound(db_, "INSERT INTO product_version (date, fingerprint, version, inputs_json, created_utc) VALUES (?, ?, ?, ?, ?)",
             date, fingerprint, i64(v), text(inputs), time::now_utc());
  tx.commit();
  return v;
}

void Store::put_product(const ProductRecord& p) {
  upsert(db_, "product", {"date", "path", "calibration_version", "rows", "written_utc", "sha256", "files_json"}, "date",
         p.date, p.path, i64(p.calibration_version), i64(p.rows), stamp(p.written_utc), p.sha256, text(p.files));
}

std::vector<ProductRecord> Store::products(const std::string& from, const std::string& to, bool with_files) {
  SQLite::Statement q(db_, std::string("SELECT date, path, calibration_version, rows, written_utc, sha256") +
                               (with_files ? ", files_json" : "") + " FROM product WHERE 1=1" + range_sql("date", from, to) +
                               " ORDER BY date");
  bind_range(q, from, to);
  std::vector<ProductRecord> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(), q.getColumn(1).getString(), static_cast<long>(q.getColumn(2).getInt64()),
                   static_cast<long>(q.getColumn(3).getInt64()), q.getColumn(4).getString(), q.getColumn(5).getString(),
                   with_files ? json_of(q, 6, "product", tolerant()) : nlohmann::json::array()});
  }
  return out;
}

void Store::put_periodogram(const PeriodogramRecord& p) {
  upsert(db_, "periodogram", {"param", "n", "period_days", "power", "false_alarm", "computed_utc"}, "param", p.param,
         i64(p.n), p.period_days, p.power, p.false_alarm, stamp(p.computed_utc));
}

std::vector<PeriodogramRecord> Store::periodograms() {
  SQLite::Statement q(db_, "SELECT param, n, period_days, power, false_alarm, computed_utc FROM periodogram ORDER BY param");
  std::vector<PeriodogramRecord> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(), static_cast<long>(q.getColumn(1).getInt64()), q.getColumn(2).getDouble(),
                   q.getColumn(3).getDouble(), q.getColumn(4).getDouble(), q.getColumn(5).getString()});
  }
  return out;
}

void Store::put_index_file(const IndexFileRecord& f) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  exec_bound(db_,
             upsert_sql("index_file", {"path", "format", "n_values", "problems_json", "modified", "checked_utc", "revision"},
                        "path"),
             f.path, f.format, i64(f.values), text(f.problems), f.modified, stamp(f.checked_utc), next_revision(db_));
  tx.commit();
}

std::vector<IndexFileRecord> Store::index_files() {
  SQLite::Statement q(db_, "SELECT path, format, n_values, problems_json, modified, checked_utc, revision FROM index_file "
                           "ORDER BY path");
  std::vector<IndexFileRecord> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(), q.getColumn(1).getString(), static_cast<long>(q.getColumn(2).getInt64()),
                   json_of(q, 3, "index_file", tolerant()), q.getColumn(4).getString(), q.getColumn(5).getString(),
                   static_cast<long>(q.getColumn(6).getInt64())});
  }
  return out;
}

void Store::put_inversion(const InversionRecord& r) {
  upsert(db_, "inversion",
         {"name", "period_start", "period_end", "alpha_deg", "beta_deg", "gamma_deg", "sigma_alpha_arcsec",
          "sigma_beta_arcsec", "sigma_gamma_arcsec", "converged", "iterations", "n_values", "shc_file", "report_json",
          "software_version", "computed_utc"},
         "name, period_start, period_end", r.name, r.period_start, r.period_end, r.euler_deg[0], r.euler_deg[1],
         r.euler_deg[2], r.sigma_arcsec[0], r.sigma_arcsec[1], r.sigma_arcsec[2], flag(r.converged), i64(r.iterations),
         i64(r.n_values), r.shc_file, text(r.report), r.software_version, stamp(r.computed_utc));
}

std::vector<InversionRecord> Store::inversions(const std::string& from, const std::string& to) {
  SQLite::Statement q(db_, "SELECT name, period_start, period_end, alpha_deg, beta_deg, gamma_deg, sigma_alpha_arcsec, "
                           "sigma_beta_arcsec, sigma_gamma_arcsec, converged, iterations, n_values, shc_file, report_json, "
                           "software_version, computed_utc FROM inversion WHERE 1 = 1" +
                               range_sql("period_start", from, to) + " ORDER BY period_start, name");
  bind_range(q, from, to);
  std::vector<InversionRecord> out;
  while (q.executeStep()) {
    InversionRecord r;
    r.name = q.getColumn(0).getString();
    r.period_start = q.getColumn(1).getString();
    r.period_end = q.getColumn(2).getString();
    for (int a = 0; a < 3; ++a) {
      r.euler_deg[a] = q.getColumn(3 + a).getDouble();
      r.sigma_arcsec[a] = q.getColumn(6 + a).getDouble();
    }
    r.converged = q.getColumn(9).getInt() != 0;
    r.iterations = static_cast<long>(q.getColumn(10).getInt64());
    r.n_values = static_cast<long>(q.getColumn(11).getInt64());
    r.shc_file = q.getColumn(12).getString();
    r.report = json_of(q, 13, "inversion", tolerant());
    r.software_version = q.getColumn(14).getString();
    r.computed_utc = q.getColumn(15).getString();
    out.push_back(std::move(r));
  }
  return out;
}

void Store::delete_cursors(const std::string& service, const std::vector<std::string>& keys) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  for (const auto& k : keys) exec_bound(db_, "DELETE FROM cursor WHERE service = ? AND key = ?", service, k);
  tx.commit();
}

void Store::set_cursor(const std::string& service, const std::string& key, const std::string& value) {
  upsert(db_, "cursor", {"service", "key", "value", "updated_utc"}, "service, key", service, key, value, time::now_utc());
}

std::optional<std::string> Store::cursor(const std::string& service, const std::string& key) {
  SQLite::Statement q(db_, "SELECT value FROM cursor WHERE service = ? AND key = ?");
  q.bind(1, service);
  q.bind(2, key);
  if (!q.executeStep()) return std::nullopt;
  return q.getColumn(0).getString();
}

}  // namespace fgmcal::store
