// The pipeline configuration (config/mss1a.json): a typed struct with
// defaults; reading validates every value and rejects unknown keys, naming
// the key path (e.g. "endpoints.ingest").
#pragma once

#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "fgmcal/config/section.hpp"

namespace fgmcal::config {


struct Paths {
  std::string spool = "spool";          ///< telemetry arrives here (files, possibly growing)
  std::string indices = "indices";      ///< Kp, Dst, OMNI2 files
  std::string preflight = "preflight.json";
  std::string archive = "archive";      ///< accepted packets, one file per UTC day
  std::string products = "products";
  std::string database = "fgmcal.db";
  std::string models = "";              ///< folder of model files ("" = the installed config/models)
};

struct Endpoints {
  std::string ingest = "tcp://127.0.0.1:5601";    ///< ingest publishes packets and day notifications
  std::string scalar = "tcp://127.0.0.1:5602";    ///< scalar-calibration results
  std::string euler = "tcp://127.0.0.1:5603";     ///< Euler-angle results
  std::string products = "tcp://127.0.0.1:5604";  ///< product notifications
  std::string input = "tcp://127.0.0.1:5600";     ///< live telemetry input (PULL)
  double heartbeat_s = 1.0;
};

struct Ingest {
  double reorder_window_s = 5.0;
  double day_grace_s = 600.0;  ///< a day is complete when data this far into the next day has arrived
  double idle_complete_s = 0.0; ///< > 0: every day seen is complete after the spool is idle this long (replays)
  int poll_ms = 200;
  /// The mission window (UTC dates, end exclusive): packets dated outside are rejected as `time`.
  std::string mission_start = "2023-05-21", mission_end = "2043-01-01";
  double max_time_jump_s = 86400.0;  ///< packets this far from the stream's recent time are rejected as `time`
  double max_future_s = 3600.0;      ///< packets dated later than the wall clock plus this are rejected as `time`
  double dedup_horizon_s = 86400.0;  ///< how far back the reader recognises duplicates by itself
  /// Live input: each peer's stream is written to spool segments (live-*.bin), closed after this
  /// long or this size and removed once archived; at most live_max_octets of them on disk (then
  /// receiving waits); each peer address may send at most live_peer_junk_octets_per_s of octets
  /// that are no packet (bursts of two seconds' worth), packets without bound.
  double live_rotate_s = 10.0;
  std::size_t live_rotate_octets = std::size_t{16} << 20;
  std::size_t live_max_octets = std::size_t{1} << 30;
  std::size_t live_peer_junk_octets_per_s = std::size_t{64} << 10;
};

struct Scalar {
  bool time_shift = false, hk_coupling = false, temperature_terms = false;
  double huber_k = 1.5;
  std::size_t min_pairs = 3600;
};

struct Euler {
  std::vector<std::string> models{"CHAOS-7.18_core.shc", "CHAOS-7_static.shc"};
  int model_nmax = 60;
  double segment_days = 1.0;
  std::string selection = "night";  ///< paper, night or none
  std::string external = "dst";     ///< none or dst
  /// A day's geometry (positions, attitude, Earth rotation, Sun, model field) kept beside the
  /// archive (`<archive>/geometry/`, 128 octets per FGM sample), computed once by the
  /// Euler service and read by the products service (euler/day_geometry.hpp).
  bool geometry_cache = true;
  /// The cache files kept: those of this many days up to the day last written (older ones
  /// are removed; a day asked for again is computed again). 0: all are kept.
  int geometry_cache_days = 35;
};

/// How the calibration is modelled in time: `daily` (one scalar fit per UTC day
/// and one Euler estimate per segment, the source paper's method) or `spline`
/// (besides those, the scalar service refits every parameter as a cubic B-spline
/// over the trailing `window_days` complete days whenever a day completes, and the
/// Euler service the angles over the trailing window of segments, knots
/// `knot_spacing_days` apart; each curve is stored with its revision and the
/// products apply the curves). The default is the one closer to the truth on
/// simulation (docs/calibration.md, "Which model by default").
struct Calibration {
  std::string model = "spline";
  double knot_spacing_days = 10.0;
  double window_days = 30.0;
  /// With `spline`, what the products apply: `best` (the default), the rule of
  /// docs/calibration.md ("What the products apply": the curve only where it is at
  /// least as precise as the day's own fit and consistent with it), or `curve`
  /// (the curve wherever one holds the day: for studies of the curves themselves).
  std::string apply = "best";
};

/// The daily products (ICD §7).
struct Products {
  std::string format = "cdf";  ///< cdf (ICD §7) or csv (the same columns as text)
  /// The products service writes a due day once its inputs have been the same for this long
  /// (at the latest 10 × this after it fell due), so that a day whose next day's results are
  /// seconds away (a replay, a catch-up) is written once, not once per result. [s], 0: at once.
  double settle_s = 1.0;
};

/// CURVE authentication of the endpoints that are not on this host (ZeroMQ CURVE;
/// key files from `fgmcal keygen DIR`). Loopback, ipc and inproc need none.
struct Security {
  std::string key;                 ///< this host's key pair (NAME.key_secret): server of its binds, client of its connects
  std::string server_public_key;   ///< NAME.key of the remote servers this host connects to
  std::vector<std::string> authorized_keys;  ///< NAME.key files of the clients admitted (everyone else is refused)
};

/// The dashboard service (fgmcal-web): read-only on the database.
struct Web {
  std::string listen = "127.0.0.1:8600";                 ///< host:port; loopback unless set otherwise
  std::string dygraphs = "/usr/share/javascript/dygraphs";  ///< Debian's libjs-dygraphs, served as /js/
  double status_interval_s = 5.0;  ///< how often each service records its state for the dashboard
};

struct Logging {
  std::string level = "info";       ///< trace, debug, info, warn, error
  double max_repeats_per_minute = 10;  ///< the same event is logged at most this often
};

struct Config {
  std::string mission = "MSS-1A";
  Paths paths;
  Endpoints endpoints;
  Ingest ingest;
  Scalar scalar;
  Euler euler;
  Calibration calibration;
  Products products;
  Security security;
  Web web;
  Logging logging;

  static Config from_json(const nlohmann::json& j);
  static Config read(const std::string& path);
  [[nodiscard]] nlohmann::json to_json() const;
  /// Throws ConfigError naming the first bad value.
  void validate() const;
  /// Relative paths resolved against a base folder.
  [[nodiscard]] Config resolved(const std::string& base) const;
  /// The archive file of a UTC day (YYYY-MM-DD): accepted packets of that day.
  [[nodiscard]] std::string archive_file(const std::string& date) const;
  /// The day cache of a UTC day's geometry (Euler::geometry_cache).
  [[nodiscard]] std::string geometry_file(const std::string& date) const;
  /// The selected samples of the Euler segment starting at `start_utc` linearized at its fit,
  /// in bins (spline::write_bins), kept beside the archive: what the Euler curve's windows
  /// are fitted from (calibration.model = spline).
  [[nodiscard]] std::string euler_bins_file(const std::string& start_utc) const;
  /// A short hash of the configuration (stored with every result).
  [[nodiscard]] std::string hash() const;
};

}  // namespace fgmcal::config
