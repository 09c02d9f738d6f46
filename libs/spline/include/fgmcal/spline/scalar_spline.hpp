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
#include <limits>
#include <memory>
#include <span>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/core/paged.hpp"
#include "fgmcal/spline/bspline.hpp"
#include "fgmcal/spline/fit.hpp"
#include "fgmcal/spline/linearized.hpp"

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
  /// A curve fitted from linearized bins: the bound on the second-order term left out
  /// (scalar_linearization_bound_nT, the largest over the bins); NaN for a fit of the pairs.
  double linearization_bound_nT = std::numeric_limits<double>::quiet_NaN();
  bool from_bins = false;  ///< fitted from linearized bins, not from the pairs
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

/// The bins of a day's curve data: 6 h (a whole number of them in a day, so that windows of
/// whole days with knots on bin boundaries need no other split).
inline constexpr double kScalarBinSeconds = 21600.0;

/// The pairs of [t_begin, t_end) linearized at `at` (a fit of them: the day's daily fit; its
/// parameters where finite, nominal ones elsewhere), in bins of `bin_seconds`, with the Huber
/// threshold and gross-outlier limit of `o` and the MAD of the residuals at `at` as the scale.
std::vector<LinearizedBin> linearize_pairs(std::span<const calib::ScalarPair> pairs, const calib::ScalarParameters& at,
                                           double t_begin, double t_end, const calib::ScalarOptions& o,
                                           double bin_seconds = kScalarBinSeconds);

/// The curve over [t_begin, t_end) from linearized bins (fit_linearized) on the grid
/// UniformCubic::over_bins(t_begin, t_end, knot spacing, the bins' length), with the same
/// usability rules as the fit of the pairs. Bins must come from linearize_pairs with the
/// options of o.scalar; their length is that of the first.
ScalarSplineResult calibrate_scalar_spline(const std::vector<const LinearizedBin*>& bins, double t_begin, double t_end,
                                           const ScalarSplineOptions& o);

/// Bound on the second-order term a bin's linearization leaves out at the curve, in nT:
/// |δb|²/B_min + 2·B_max·(|δS|² + |δu|²) with δ the largest departure of the curve from the
/// linearization point over the bin (max_departure) and B the range of |B_CDSM| in it. For
/// r = |P⁻¹S⁻¹(F − b)| − B the second derivatives are about 1/|B| in b and 2|B| in S and u
/// (in rad), so this is at least twice the term; the optional terms are not in it.
double scalar_linearization_bound_nT(const LinearizedBin& bin, const SplineFit& fit);

/// The day records (as spline_days) of a curve fitted from bins: `day_bins[k]` are the
/// bins of daily[k]'s day; pair counts and residual statistics from them.
std::vector<calib::DayResult> spline_days(const ScalarSplineResult& s,
                                          const std::vector<std::vector<const LinearizedBin*>>& day_bins,
                                          const std::vector<calib::DayResult>& daily);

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
