#include "fgmcal/store/store.hpp"

#include <SQLiteCpp/Statement.h>
#include <SQLiteCpp/Transaction.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <ctime>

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

}  // namespace

std::string now_utc() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[96];
  std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  return b;
}

Store::Store(const std::string& path, Mode mode) try
    : path_(path), db_(path, open_flags(mode), 5000), read_only_(mode == Mode::read_only) {
  if (!read_only_) {
    db_.exec("PRAGMA journal_mode=WAL");
    db_.exec("PRAGMA synchronous=NORMAL");
    db_.exec("PRAGMA foreign_keys=ON");
    migrate();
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

void Store::put_ingest_day(const IngestDay& d) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  SQLite::Statement q(db_,
                      "INSERT INTO ingest_day (date, counts_json, rejected_json, complete, updated_utc) "
                      "VALUES (?, ?, ?, ?, ?) ON CONFLICT(date) DO UPDATE SET counts_json = excluded.counts_json, "
                      "rejected_json = excluded.rejected_json, complete = excluded.complete, updated_utc = excluded.updated_utc");
  q.bind(1, d.date);
  q.bind(2, d.counts.dump());
  q.bind(3, d.rejected.dump());
  q.bind(4, d.complete ? 1 : 0);
  q.bind(5, d.updated_utc.empty() ? now_utc() : d.updated_utc);
  q.exec();
  tx.commit();
}

std::vector<IngestDay> Store::ingest_days(const std::string& from, const std::string& to) {
  SQLite::Statement q(db_, "SELECT date, counts_json, rejected_json, complete, updated_utc FROM ingest_day WHERE 1=1" +
                               range_sql("date", from, to) + " ORDER BY date");
  bind_range(q, from, to);
  std::vector<IngestDay> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(), nlohmann::json::parse(q.getColumn(1).getString()),
                   nlohmann::json::parse(q.getColumn(2).getString()), q.getColumn(3).getInt() != 0,
                   q.getColumn(4).getString()});
  }
  return out;
}

void Store::put_scalar(const ScalarRecord& r) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  SQLite::Statement q(db_,
                      "INSERT INTO scalar_day (date, usable, rms_nT, record_json, software_version, config_hash, computed_utc) "
                      "VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT(date) DO UPDATE SET usable = excluded.usable, "
                      "rms_nT = excluded.rms_nT, record_json = excluded.record_json, software_version = excluded.software_version, "
                      "config_hash = excluded.config_hash, computed_utc = excluded.computed_utc");
  q.bind(1, r.date);
  q.bind(2, r.record.value("usable", false) ? 1 : 0);
  q.bind(3, r.record.value("rms_nT", 0.0));
  q.bind(4, r.record.dump());
  q.bind(5, r.software_version);
  q.bind(6, r.config_hash);
  q.bind(7, r.computed_utc.empty() ? now_utc() : r.computed_utc);
  q.exec();
  tx.commit();
}

std::optional<ScalarRecord> Store::scalar(const std::string& date) {
  const auto v = scalar_days(date, date + "~");
  if (v.empty() || v.front().date != date) return std::nullopt;
  return v.front();
}

std::vector<ScalarRecord> Store::scalar_days(const std::string& from, const std::string& to) {
  SQLite::Statement q(db_, "SELECT date, record_json, software_version, config_hash, computed_utc FROM scalar_day WHERE 1=1" +
                               range_sql("date", from, to) + " ORDER BY date");
  bind_range(q, from, to);
  std::vector<ScalarRecord> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(), nlohmann::json::parse(q.getColumn(1).getString()),
                   q.getColumn(2).getString(), q.getColumn(3).getString(), q.getColumn(4).getString()});
  }
  return out;
}

void Store::put_euler(const EulerRecord& r) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  SQLite::Statement q(db_,
                      "INSERT INTO euler_segment (start_utc, end_utc, usable, alpha_deg, beta_deg, gamma_deg, record_json, "
                      "software_version, config_hash, computed_utc) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
                      "ON CONFLICT(start_utc) DO UPDATE SET end_utc = excluded.end_utc, usable = excluded.usable, "
                      "alpha_deg = excluded.alpha_deg, beta_deg = excluded.beta_deg, gamma_deg = excluded.gamma_deg, "
                      "record_json = excluded.record_json, software_version = excluded.software_version, "
                      "config_hash = excluded.config_hash, computed_utc = excluded.computed_utc");
  q.bind(1, r.start_utc);
  q.bind(2, r.end_utc);
  q.bind(3, r.record.value("usable", false) ? 1 : 0);
  const auto e = r.record.value("euler_deg", std::vector<double>{0, 0, 0});
  q.bind(4, e.at(0));
  q.bind(5, e.at(1));
  q.bind(6, e.at(2));
  q.bind(7, r.record.dump());
  q.bind(8, r.software_version);
  q.bind(9, r.config_hash);
  q.bind(10, r.computed_utc.empty() ? now_utc() : r.computed_utc);
  q.exec();
  SQLite::Statement del(db_, "DELETE FROM residual_stats WHERE segment_start_utc = ?");
  del.bind(1, r.start_utc);
  del.exec();
  for (const char* kind : {"model", "vfm"}) {
    if (!r.residuals.contains(kind)) continue;
    for (const auto& [comp, s] : r.residuals[kind].items()) {
      SQLite::Statement ins(db_, "INSERT INTO residual_stats VALUES (?, ?, ?, ?, ?, ?, ?)");
      ins.bind(1, r.start_utc);
      ins.bind(2, kind);
      ins.bind(3, comp);
      ins.bind(4, s.value("n", std::int64_t{0}));
      ins.bind(5, s.value("mean", 0.0));
      ins.bind(6, s.value("std", 0.0));
      ins.bind(7, s.value("rms", 0.0));
      ins.exec();
    }
  }
  tx.commit();
}

std::vector<EulerRecord> Store::euler_segments(const std::string& from, const std::string& to) {
  SQLite::Statement q(db_, "SELECT start_utc, end_utc, record_json, software_version, config_hash, computed_utc FROM "
                           "euler_segment WHERE 1=1" + range_sql("start_utc", from, to) + " ORDER BY start_utc");
  bind_range(q, from, to);
  std::vector<EulerRecord> out;
  while (q.executeStep()) {
    EulerRecord r;
    r.start_utc = q.getColumn(0).getString();
    r.end_utc = q.getColumn(1).getString();
    r.record = nlohmann::json::parse(q.getColumn(2).getString());
    r.software_version = q.getColumn(3).getString();
    r.config_hash = q.getColumn(4).getString();
    r.computed_utc = q.getColumn(5).getString();
    SQLite::Statement rs(db_, "SELECT kind, component, n, mean, std, rms FROM residual_stats WHERE segment_start_utc = ?");
    rs.bind(1, r.start_utc);
    while (rs.executeStep()) {
      r.residuals[rs.getColumn(0).getString()][rs.getColumn(1).getString()] = {
          {"n", rs.getColumn(2).getInt64()}, {"mean", rs.getColumn(3).getDouble()}, {"std", rs.getColumn(4).getDouble()},
          {"rms", rs.getColumn(5).getDouble()}};
    }
    out.push_back(std::move(r));
  }
  return out;
}

long Store::calibration_version(const std::string& sd, const std::string& sc, const std::string& es, const std::string& ec) {
  {
    SQLite::Statement q(db_,
                        "SELECT id FROM calibration_version WHERE scalar_date = ? AND scalar_computed_utc = ? AND "
                        "euler_start_utc = ? AND euler_computed_utc = ?");
    q.bind(1, sd);
    q.bind(2, sc);
    q.bind(3, es);
    q.bind(4, ec);
    if (q.executeStep()) return q.getColumn(0).getInt64();
  }
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  SQLite::Statement ins(db_,
                        "INSERT OR IGNORE INTO calibration_version (scalar_date, scalar_computed_utc, euler_start_utc, "
                        "euler_computed_utc, created_utc) VALUES (?, ?, ?, ?, ?)");
  ins.bind(1, sd);
  ins.bind(2, sc);
  ins.bind(3, es);
  ins.bind(4, ec);
  ins.bind(5, now_utc());
  ins.exec();
  SQLite::Statement q(db_,
                      "SELECT id FROM calibration_version WHERE scalar_date = ? AND scalar_computed_utc = ? AND "
                      "euler_start_utc = ? AND euler_computed_utc = ?");
  q.bind(1, sd);
  q.bind(2, sc);
  q.bind(3, es);
  q.bind(4, ec);
  q.executeStep();
  const long id = q.getColumn(0).getInt64();
  tx.commit();
  return id;
}

void Store::put_product(const ProductRecord& p) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  SQLite::Statement q(db_,
                      "INSERT INTO product (date, path, calibration_version, rows, written_utc) VALUES (?, ?, ?, ?, ?) "
                      "ON CONFLICT(date) DO UPDATE SET path = excluded.path, calibration_version = excluded.calibration_version, "
                      "rows = excluded.rows, written_utc = excluded.written_utc");
  q.bind(1, p.date);
  q.bind(2, p.path);
  q.bind(3, static_cast<std::int64_t>(p.calibration_version));
  q.bind(4, static_cast<std::int64_t>(p.rows));
  q.bind(5, p.written_utc.empty() ? now_utc() : p.written_utc);
  q.exec();
  tx.commit();
}

std::vector<ProductRecord> Store::products(const std::string& from, const std::string& to) {
  SQLite::Statement q(db_, "SELECT date, path, calibration_version, rows, written_utc FROM product WHERE 1=1" +
                               range_sql("date", from, to) + " ORDER BY date");
  bind_range(q, from, to);
  std::vector<ProductRecord> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(), q.getColumn(1).getString(), static_cast<long>(q.getColumn(2).getInt64()),
                   static_cast<long>(q.getColumn(3).getInt64()), q.getColumn(4).getString()});
  }
  return out;
}

void Store::put_periodogram(const PeriodogramRecord& p) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  SQLite::Statement q(db_,
                      "INSERT INTO periodogram (param, n, period_days, power, false_alarm, computed_utc) VALUES (?, ?, ?, ?, ?, ?) "
                      "ON CONFLICT(param) DO UPDATE SET n = excluded.n, period_days = excluded.period_days, "
                      "power = excluded.power, false_alarm = excluded.false_alarm, computed_utc = excluded.computed_utc");
  q.bind(1, p.param);
  q.bind(2, static_cast<std::int64_t>(p.n));
  q.bind(3, p.period_days);
  q.bind(4, p.power);
  q.bind(5, p.false_alarm);
  q.bind(6, p.computed_utc.empty() ? now_utc() : p.computed_utc);
  q.exec();
  tx.commit();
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
  SQLite::Statement q(db_,
                      "INSERT INTO index_file (path, format, n_values, problems_json, modified, checked_utc) VALUES (?, ?, ?, ?, ?, ?) "
                      "ON CONFLICT(path) DO UPDATE SET format = excluded.format, n_values = excluded.n_values, "
                      "problems_json = excluded.problems_json, modified = excluded.modified, checked_utc = excluded.checked_utc");
  q.bind(1, f.path);
  q.bind(2, f.format);
  q.bind(3, static_cast<std::int64_t>(f.values));
  q.bind(4, f.problems.dump());
  q.bind(5, f.modified);
  q.bind(6, f.checked_utc.empty() ? now_utc() : f.checked_utc);
  q.exec();
  tx.commit();
}

std::vector<IndexFileRecord> Store::index_files() {
  SQLite::Statement q(db_, "SELECT path, format, n_values, problems_json, modified, checked_utc FROM index_file ORDER BY path");
  std::vector<IndexFileRecord> out;
  while (q.executeStep()) {
    out.push_back({q.getColumn(0).getString(), q.getColumn(1).getString(), static_cast<long>(q.getColumn(2).getInt64()),
                   nlohmann::json::parse(q.getColumn(3).getString()), q.getColumn(4).getString(), q.getColumn(5).getString()});
  }
  return out;
}

void Store::put_inversion(const InversionRecord& r) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  SQLite::Statement q(db_,
                      "INSERT OR REPLACE INTO inversion (name, period_start, period_end, alpha_deg, beta_deg, gamma_deg, "
                      "sigma_alpha_arcsec, sigma_beta_arcsec, sigma_gamma_arcsec, converged, iterations, n_values, shc_file, "
                      "report_json, software_version, computed_utc) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  int k = 1;
  q.bind(k++, r.name);
  q.bind(k++, r.period_start);
  q.bind(k++, r.period_end);
  for (double v : r.euler_deg) q.bind(k++, v);
  for (double v : r.sigma_arcsec) q.bind(k++, v);
  q.bind(k++, r.converged ? 1 : 0);
  q.bind(k++, static_cast<std::int64_t>(r.iterations));
  q.bind(k++, static_cast<std::int64_t>(r.n_values));
  q.bind(k++, r.shc_file);
  q.bind(k++, r.report.dump());
  q.bind(k++, r.software_version);
  q.bind(k++, r.computed_utc.empty() ? now_utc() : r.computed_utc);
  q.exec();
  tx.commit();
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
    r.report = nlohmann::json::parse(q.getColumn(13).getString());
    r.software_version = q.getColumn(14).getString();
    r.computed_utc = q.getColumn(15).getString();
    out.push_back(std::move(r));
  }
  return out;
}

void Store::set_cursor(const std::string& service, const std::string& key, const std::string& value) {
  SQLite::Transaction tx(db_, SQLite::TransactionBehavior::IMMEDIATE);
  SQLite::Statement q(db_,
                      "INSERT INTO cursor (service, key, value, updated_utc) VALUES (?, ?, ?, ?) "
                      "ON CONFLICT(service, key) DO UPDATE SET value = excluded.value, updated_utc = excluded.updated_utc");
  q.bind(1, service);
  q.bind(2, key);
  q.bind(3, value);
  q.bind(4, now_utc());
  q.exec();
  tx.commit();
}

std::optional<std::string> Store::cursor(const std::string& service, const std::string& key) {
  SQLite::Statement q(db_, "SELECT value FROM cursor WHERE service = ? AND key = ?");
  q.bind(1, service);
  q.bind(2, key);
  if (!q.executeStep()) return std::nullopt;
  return q.getColumn(0).getString();
}

}  // namespace fgmcal::store
