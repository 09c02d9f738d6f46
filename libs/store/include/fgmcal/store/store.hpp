// The pipeline's state and parameter history in one SQLite database file.
//
// One class owns every SQL statement, so no service writes SQL of its own.
// The file is in WAL mode (operators read while the pipeline writes); the
// schema version is PRAGMA user_version, raised by ordered migrations, each
// in its own transaction. Every logical write is one transaction.
#pragma once

#include <SQLiteCpp/Database.h>

#include <nlohmann/json.hpp>
#include <array>
#include <cstdint>
#include <utility>
#include <optional>
#include <functional>
#include <string>
#include <vector>

namespace fgmcal::store {

inline constexpr int kSchemaVersion = 8;

struct IngestDay {
  std::string date;           ///< YYYY-MM-DD (UTC)
  nlohmann::json counts;      ///< per APID: valid, gaps, missing, duplicates, late
  nlohmann::json rejected;    ///< by reason
  bool complete = false;      ///< the day was declared complete
  std::string updated_utc;
  long revision = 0;          ///< set by the store: raised whenever the day's data change
};

struct ScalarRecord {
  std::string date;
  nlohmann::json record;      ///< the day's JSON (keys of `fgmcal calibrate-scalar --json`)
  std::string software_version, config_hash, computed_utc;
  long source_revision = 0;   ///< the ingest day's revision the result was computed from
  long revision = 0;          ///< set by the store when the record is written
};

/// The calibrations fitted as B-spline curves in time (calibration.model = spline).
enum class Curve { scalar, euler };

/// A fit of a calibration as B-splines over a window of days (calibration.model = spline).
struct CurveRecord {
  std::string window_from, window_to;  ///< first date, and the day after the last
  nlohmann::json curve;                ///< spline::spline_json (empty when listed without it)
  std::string software_version, config_hash, computed_utc;
  long source_revision = 0;            ///< the highest ingest revision of the window's days
  long revision = 0;                   ///< set by the store
  bool usable = false;
};

/// A stored unit's revisions without its record (what the services' plans need).
struct UnitRevision {
  std::string key;           ///< the date of a scalar day, the start of an Euler segment
  long source_revision = 0;  ///< the input revision it was computed from
  long revision = 0;         ///< its own revision
  bool usable = false;       ///< the record's `usable` (its column)
};

/// An Euler segment without its record: what a curve's window needs to know of it.
struct SegmentIndex {
  std::string start_utc, end_utc;
  bool usable = false;
  long source_revision = 0, revision = 0;
};

/// A usable Euler segment's angles (the columns beside its record).
struct SegmentAngles {
  std::string start_utc, end_utc;
  std::array<double, 3> euler_deg{};
};

struct EulerRecord {
  std::string start_utc, end_utc;
  nlohmann::json record;      ///< the segment's JSON (keys of `fgmcal estimate-euler --json`)
  nlohmann::json residuals;   ///< model and VFM residual statistics of the segment
  std::string software_version, config_hash, computed_utc;
  long source_revision = 0;   ///< the newest revision among its inputs (scalar days, index files) when read
  long revision = 0;          ///< set by the store when the record is written
};

struct ProductRecord {
  std::string date, path;      ///< path: the day's main product file
  long calibration_version = 0;
  long rows = 0;
  std::string written_utc;
  std::string sha256;          ///< of the main file
  nlohmann::json files = nlohmann::json::array();  ///< every file of the day: {kind, path, sha256}
};

struct PeriodogramRecord {
  std::string param;  ///< alpha, beta or gamma
  long n = 0;         ///< segments in the series
  double period_days = 0.0, power = 0.0, false_alarm = 1.0;
  std::string computed_utc;
};

struct IndexFileRecord {
  std::string path, format;
  long values = 0;
  nlohmann::json problems = nlohmann::json::array();
  std::string modified, checked_utc;
  long revision = 0;  ///< set by the store when the record is written
};

/// What one ingest batch changes, committed as one transaction.
struct IngestBatch {
  std::vector<IngestDay> days;                            ///< the days touched, with their new totals
  std::vector<std::pair<std::string, std::uint64_t>> archive_octets;  ///< date → archive size after the append
  std::vector<std::pair<std::string, std::string>> cursors;           ///< the ingest service's cursors
};

/// A unit of work (a day, a segment, a product, a spool file) whose computation failed.
struct UnitFailure {
  std::string kind, unit, reason;
  long attempts = 0;
  std::string first_utc, last_utc;
};

/// The state of a service as it records it: at start, every web.status_interval_s, after
/// each unit of work and at stop (state: running, stopped).
struct ServiceStatus {
  std::string service, state, host;
  long pid = 0;
  std::string started_utc, heartbeat_utc;
  std::string last_unit_kind, last_unit, last_unit_utc;  ///< the last unit done (a day, a segment, a product, a file)
  long units_done = 0, units_failed = 0;                 ///< since the service started
  double interval_s = 5.0;                               ///< how often it records its state
};

/// One joint inversion (`fgmcal invert --db`): the angles with σ and the whole report.
struct InversionRecord {
  std::string name, period_start, period_end;  ///< the configuration's name and period (UTC dates)
  std::array<double, 3> euler_deg{}, sigma_arcsec{};
  bool converged = false;
  long iterations = 0, n_values = 0;
  std::string shc_file;
  nlohmann::json report;  ///< the JSON of `fgmcal invert --json`
  std::string software_version, computed_utc;
};

/// The end date (exclusive) of the Euler curve's trailing window, given the segments in time
/// order: that of the newest usable segment ("" when none is usable).
std::string euler_curve_window_end(const std::vector<EulerRecord>& segments);
/// The same from the segments' index (Store::euler_segment_index: nothing parsed).
std::string euler_curve_window_end(const std::vector<SegmentIndex>& segments);

class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Store {
 public:
  enum class Mode { read_write, read_only };
  /// Opens (and in read-write mode creates and migrates) the database.
  /// `busy_timeout_ms`: how long a write waits for another writer's lock before it fails
  /// with "database is locked" (services keep it short, to stay responsive, and retry).
  explicit Store(const std::string& path, Mode mode = Mode::read_write, int busy_timeout_ms = 5000);
  /// True when `e` is the failure of a write that found the database locked.
  static bool is_busy(const std::exception& e);

  [[nodiscard]] int schema_version();
  [[nodiscard]] const std::string& path() const { return path_; }

  // Ingest.
  void put_ingest_day(const IngestDay& d);
  /// The days in date order; without `with_counts`, counts and rejected are left null (nothing is parsed).
  std::vector<IngestDay> ingest_days(const std::string& from = "", const std::string& to = "", bool with_counts = true);
  /// The days, the archive sizes and the cursors of one batch in one transaction
  /// (each day's revision raised): all of it is committed, or none.
  void commit_ingest(const std::string& service, const IngestBatch& b);
  /// The committed size of every day's archive file (date → octets).
  std::vector<std::pair<std::string, std::uint64_t>> archive_sizes();

  /// The newest revision given out so far (every write of a day, result or index file takes the next).
  long revision();

  // Units whose computation failed: recorded with the reason and the attempt count, cleared on success.
  void record_failure(const std::string& kind, const std::string& unit, const std::string& reason);
  void clear_failure(const std::string& kind, const std::string& unit);
  std::vector<UnitFailure> failures();

  // The services' own state records (one row a service).
  void put_service_status(const ServiceStatus& s);
  /// A recorded service's state and heartbeat only (a service inside a long unit: "busy").
  void touch_service_status(const std::string& service, const std::string& state, const std::string& heartbeat_utc);
  std::vector<ServiceStatus> service_status();

  // Scalar calibration per day (replaces the day's previous record).
  void put_scalar(const ScalarRecord& r);
  std::optional<ScalarRecord> scalar(const std::string& date);
  std::vector<ScalarRecord> scalar_days(const std::string& from = "", const std::string& to = "");
  /// The same, one record at a time (a long history is never held parsed all at once).
  void scalar_days(const std::string& from, const std::string& to, const std::function<void(ScalarRecord&)>& each);

  // Euler angles per segment (replaces the segment's previous record).
  void put_euler(const EulerRecord& r);
  std::vector<EulerRecord> euler_segments(const std::string& from = "", const std::string& to = "");
  /// The same, one record at a time.
  void euler_segments(const std::string& from, const std::string& to, const std::function<void(EulerRecord&)>& each);
  /// Revisions of every scalar day and Euler segment, in key order, without parsing records.
  std::vector<UnitRevision> scalar_revisions();
  /// One Euler segment by its start (what a reader that keeps the others needs when it changed).
  std::optional<EulerRecord> euler_segment(const std::string& start_utc);
  /// Stores a curve and, in the same transaction, the curve's unit records, which replace
  /// those of earlier curves: for the scalar curve (date, record at 12:00 UTC), for the Euler
  /// curve (segment start, record at the segment's middle with its `end_utc`); returns the
  /// curve's revision.
  long put_curve(Curve kind, const CurveRecord& c, const std::vector<std::pair<std::string, nlohmann::json>>& units);
  /// Every curve of a kind in revision order (with the curve JSON when asked).
  std::vector<CurveRecord> curves(Curve kind, bool with_curve = false);
  /// The usable curve of the first window that holds the date (the one fitted when the
  /// date completed, or soon after), in its latest revision: a day's product keeps the
  /// curve it was first made with unless that window's data change.
  std::optional<CurveRecord> curve_covering(Curve kind, const std::string& date);
  /// One curve by its revision, with its JSON.
  std::optional<CurveRecord> curve(Curve kind, long revision);
  /// The latest usable curve whose window ends on or before the date (what a day after every
  /// window holds on to).
  std::optional<CurveRecord> curve_ending_by(Curve kind, const std::string& date);
  /// The scalar spline's day records (the latest curve covering each day), with that curve's revision.
  std::vector<ScalarRecord> scalar_spline_days(const std::string& from = "", const std::string& to = "");
  /// The Euler spline's segment records (the latest curve covering each segment), with that curve's revision.
  std::vector<EulerRecord> euler_spline_segments(const std::string& from = "", const std::string& to = "");
  std::vector<UnitRevision> euler_revisions();
  /// Every segment in time order, from the columns beside the records (none is parsed).
  std::vector<SegmentIndex> euler_segment_index();
  /// The angles of every usable segment, in time order.
  std::vector<SegmentAngles> euler_angles();

  /// The calibration version for a (scalar day, Euler segment) pair as computed
  /// at the given times: an existing id, or a new one.
  /// The calibration version of a day's product made from the inputs of `fingerprint`
  /// (described by `inputs`): the version recorded for them, or the day's next (1, 2, …).
  long product_version(const std::string& date, const std::string& fingerprint, const nlohmann::json& inputs);
  /// The version recorded for (date, fingerprint), if any (read-only).
  std::optional<long> find_product_version(const std::string& date, const std::string& fingerprint);
  /// The file version (ICD §7.3's VV) of a day's product version: its place among the day's
  /// versions of the same processing baseline (the inputs' "baseline"; 1 where none is named),
  /// counted from 1. 0 when the version is not recorded.
  long file_version(const std::string& date, long version);

  void put_product(const ProductRecord& p);
  std::vector<ProductRecord> products(const std::string& from = "", const std::string& to = "", bool with_files = true);

  // The periodogram of each Euler angle's series so far.
  void put_periodogram(const PeriodogramRecord& p);
  std::vector<PeriodogramRecord> periodograms();

  // Index files seen by the ingest service, with what reading them gave.
  void put_index_file(const IndexFileRecord& f);
  std::vector<IndexFileRecord> index_files();

  // Joint inversions (replaces a previous run of the same name and period).
  void put_inversion(const InversionRecord& r);
  std::vector<InversionRecord> inversions(const std::string& from = "", const std::string& to = "");

  // Per-service cursors (what each consumer has processed), for restarts.
  void set_cursor(const std::string& service, const std::string& key, const std::string& value);
  std::optional<std::string> cursor(const std::string& service, const std::string& key);
  void delete_cursors(const std::string& service, const std::vector<std::string>& keys);

  /// Read-only connections keep a record whose JSON does not parse as {"unreadable": why}
  /// (a read-write one throws StoreError naming it): the rows so kept since opening, named.
  [[nodiscard]] const std::vector<std::string>& unreadable() const { return unreadable_; }

 private:
  void migrate();
  std::string path_;
  SQLite::Database db_;
  bool read_only_;
  std::vector<std::string> unreadable_;
  std::vector<std::string>* tolerant() { return read_only_ ? &unreadable_ : nullptr; }
};

}  // namespace fgmcal::store
