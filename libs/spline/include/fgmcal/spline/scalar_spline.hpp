// The scalar calibration as smooth functions of time: every parameter of the
// scalar model (calib/scalar.hpp: b, S, u and each optional term switched on)
// is a uniform cubic B-spline in time (bspline.hpp) with knots about K days
// apart, estimated from every FGM–CDSM pair of a period in one Huber-robust
// least-squares problem solved with Ceres.
// The fit, its formulation for Ceres and its covariance (the Huber sandwich
// of all coefficients) are fit_spline's (fit.hpp); one residual per pair. The
// parameters and their σ at any time follow from the coefficients and the
// covariance blocks of the four coefficients in force.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/core/paged.hpp"
#include "fgmcal/spline/bspline.hpp"
#include "fgmcal/spline/fit.hpp"

namespace fgmcal::spline {

/// FGM–CDSM pairs in columns, in time order: what the spline fit needs of
/// each pair (40 octets a pair, more only for the optional terms switched on).
/// The columns are held in blocks that appending another set of columns shares
/// rather than copies: a window made of the days' columns costs no second copy
/// of them (the scalar service keeps the days and fits windows of them).
/// A block can be moved to a file (spill): its pairs are then read back a page
/// of kPage pairs at a time into a page of the reading thread, so that a window
/// of many days holds about one page per thread in memory instead of its pairs.
class PairColumns {
 public:
  static constexpr std::size_t kPage = paged::kPage;

  explicit PairColumns(const calib::ScalarOptions& o = {}) : o_(o) {}
  void reserve(std::size_t n);
  /// Appends a pair (its time must not precede the last one's).
  void append(const calib::ScalarPair& p);
  /// Appends another period's columns (later than this one's, same options), sharing their storage.
  void append(const PairColumns& o);
  [[nodiscard]] std::size_t size() const { return ends_.empty() ? 0 : ends_.back(); }
  [[nodiscard]] double t(std::size_t i) const {
    const auto [c, k] = columns(i);
    return c->t[k];
  }
  /// Index of the first pair at or after time x (size() when none is).
  [[nodiscard]] std::size_t lower_index(double x) const;
  /// The pair i with the fields the model uses (the rest zero).
  [[nodiscard]] calib::ScalarPair pair(std::size_t i) const;
  [[nodiscard]] const calib::ScalarOptions& options() const { return o_; }

  /// Moves the columns of every block held in memory to an unnamed file in `dir` (created
  /// with O_TMPFILE, or created and unlinked at once: nothing is left behind, even after a
  /// crash with O_TMPFILE) and frees them. The values read back are the same. Throws
  /// naming the directory when a file cannot be created or written; the blocks not moved
  /// stay in memory, unchanged.
  void spill(const std::string& dir);
  /// Pairs held in memory (those of blocks not moved to a file).
  [[nodiscard]] std::size_t pairs_in_memory() const;

  struct Columns {
    std::vector<double> t, b, db, dT;
    std::vector<std::array<double, 3>> f;
    std::vector<std::array<double, 5>> hk;
  };
  struct Block;

 private:
  /// The columns holding pair i (the block's, or a page read from its file) and the pair's index in them.
  [[nodiscard]] std::pair<const Columns*, std::size_t> columns(std::size_t i) const;
  /// The last block when no other columns share it and it is in memory, else a new one.
  Block& writable();

  calib::ScalarOptions o_;
  std::vector<std::shared_ptr<Block>> blocks_;
  std::vector<std::size_t> ends_;  ///< one past the last pair of each block
};

struct ScalarSplineOptions {
  calib::ScalarOptions scalar;    ///< model terms, Huber k, gross-outlier limit, minimum pairs
  double knot_spacing_days = 10.0;
  int threads = 0;                ///< Ceres' evaluation threads (0: every core); same result
  int max_outer = 8;              ///< robust-scale re-estimations
  int max_solver_iterations = 100;
  std::size_t chunk_pairs = 32768;
  /// Minimum pairs in each knot interval: fewer and the fit is not usable
  /// (the coefficients of that interval are not determined).
  std::size_t min_pairs_per_interval = 3600;
};

struct ScalarSplineResult {
  SplineFit fit;                    ///< coefficients in the model's internal units (angles in rad); one residual a pair [nT]
  std::vector<std::string> names;   ///< the model's parameters (calib::ScalarModel::names)
  calib::ScalarOptions options;

  /// The parameters at time t (TAI s since 1958).
  [[nodiscard]] calib::ScalarParameters parameters_at(double t) const;
  /// The same with the model of `options` built once by the caller (per-sample evaluation).
  [[nodiscard]] calib::ScalarParameters parameters_at(double t, const calib::ScalarModel& m) const { return m.unpack(fit.at(t)); }
  /// The parameters at t with their covariance, σ and correlation in the
  /// layout of a daily fit (angles in degrees), statistics left empty.
  [[nodiscard]] calib::ScalarResult at(double t) const;
};

/// The pairs of the days of `daily` (their pairing as in calibrate_days with `o`), in one set of columns.
PairColumns pair_columns(const dataset::Dataset& d, const auxdata::Preflight& pre, const std::vector<calib::DayResult>& daily,
                         const calib::DailyOptions& o);

ScalarSplineResult calibrate_scalar_spline(const PairColumns& pairs, double t_begin, double t_end,
                                           const ScalarSplineOptions& o);

/// The spline evaluated at 12:00 UTC of each of the daily results' days, as day
/// results (the same record as a daily fit: day_json works on them), with that
/// day's pair counts and residual statistics from the spline fit.
std::vector<calib::DayResult> spline_days(const ScalarSplineResult& s, const PairColumns& pairs,
                                          const std::vector<calib::DayResult>& daily);

/// The `spline` object of calibrate-scalar's JSON: the curve (fit_json: knots,
/// coefficients in nT, 1 and deg, covariance blocks, statistics, residuals in
/// nT), the model's options, and `days` (day records at 12:00 UTC).
nlohmann::json spline_json(const ScalarSplineResult& s, const std::vector<calib::DayResult>& days,
                           double knot_spacing_days_requested);

/// The spline curve read back from spline_json (coefficients and covariance
/// blocks); throws naming the key of a malformed object.
ScalarSplineResult read_spline_json(const nlohmann::json& j);

}  // namespace fgmcal::spline
