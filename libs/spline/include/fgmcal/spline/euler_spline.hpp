// The Euler angles (3-2-3, ASC → FGM) as cubic B-splines in time, knots
// about K days apart, from the selected samples of a period in one robust
// problem (fit.hpp), with the external degree-1 field and its Dst-driven part
// (euler::external_design, Q1 = 0.27) co-estimated on the same knots when
// asked: the smooth counterpart of the per-segment estimates of
// euler/euler.hpp, with the same residuals b_FGM − R(ε)·R(q)·C2Tᵀ·(B_model +
// G·p), three per sample, and the same Huber weights.
//
// σ: the sandwich covariance of the coefficients treats the residuals as
// independent; the residuals are correlated along the track (unmodelled
// fields), so, as for the segments, the reported correlated σ is the formal
// σ times √τ, with τ the integrated autocorrelation time of the residuals
// (robust::correlation_time), averaged over the fit's chunks and the three axes.
#pragma once

#include <array>
#include <limits>
#include <memory>
#include <string>
#include <nlohmann/json.hpp>
#include <vector>

#include "fgmcal/euler/euler.hpp"
#include "fgmcal/spline/fit.hpp"
#include "fgmcal/spline/linearized.hpp"

namespace fgmcal::spline {

/// The selected samples of a period, in time order, with what the fit needs:
/// a = R(q)·C2Tᵀ·B_model and b_FGM (and R(q)·C2Tᵀ·G with the external terms).
/// The samples are held in parts that appending another set of columns shares
/// rather than copies; a part read from a file of write() stays in the file and
/// is read back a page of paged::kPage samples at a time into a page of the
/// reading thread, so that a window of many segments costs about a page per
/// thread of memory instead of its samples.
class EulerColumns {
 public:
  using Mat36 = Eigen::Matrix<double, 3, 6>;
  /// With the external terms, G of induction ratio q1 (euler::EulerOptions::q1_induction).
  explicit EulerColumns(bool external_dst = false, double q1 = 0.27) : external_(external_dst), q1_(q1) {}
  /// Appends the samples whose flags are 0 (and with a finite Dst, with the external terms).
  void append_selected(const std::vector<euler::VectorSample>& s);
  /// Appends another period's columns (later than this one's, same options), sharing their storage.
  void append(const EulerColumns& o);
  [[nodiscard]] std::size_t size() const { return ends_.empty() ? 0 : ends_.back(); }
  [[nodiscard]] bool external() const { return external_; }
  [[nodiscard]] double q1_induction() const { return q1_; }
  [[nodiscard]] double t(std::size_t i) const {
    const auto [c, k] = columns(i);
    return c->t[k];
  }
  [[nodiscard]] euler::Vec3 a(std::size_t i) const {
    const auto [c, k] = columns(i);
    return c->a[k];
  }
  [[nodiscard]] euler::Vec3 b(std::size_t i) const {
    const auto [c, k] = columns(i);
    return c->b[k];
  }
  [[nodiscard]] Mat36 g(std::size_t i) const {
    const auto [c, k] = columns(i);
    return c->g[k];
  }
  /// Samples held in memory (those of parts not read from a file).
  [[nodiscard]] std::size_t samples_in_memory() const;

  /// Writes the columns to `path` whole or not at all (a binary file: a header naming the
  /// format, the options and `tag`, then the columns in native doubles), so that a service
  /// refitting a curve over many segments reads their samples instead of recomputing them.
  void write(const std::string& path, long tag) const;
  /// The samples of a file of write(), left in the file (open while any columns share them)
  /// and read a page at a time as they are used. The header, the file's length and the order
  /// of the times are checked here; throws naming the file and what is wrong (not such a
  /// file, cut short, other options, times decreasing). `tag` receives the tag written with it.
  static EulerColumns read(const std::string& path, long& tag);
  /// The tag of a file of write(), from its header alone; throws as read() does.
  static long read_tag(const std::string& path);

  struct Columns {
    std::vector<double> t;
    std::vector<euler::Vec3> a, b;
    std::vector<Mat36> g;
  };
  struct Part;
  /// The columns holding sample i (the part's, or a page read from its file) and the sample's
  /// index in them: every field of a sample from one look-up. A page stays valid until this
  /// thread reads another.
  [[nodiscard]] std::pair<const Columns*, std::size_t> columns(std::size_t i) const;

 private:
  /// The last part when no other columns share it and it is in memory, else a new one.
  Columns& writable();

  bool external_ = false;
  double q1_ = 0.27;
  std::vector<std::shared_ptr<Part>> parts_;
  std::vector<std::size_t> ends_;  ///< one past the last sample of each part
};

struct EulerSplineOptions {
  euler::EulerOptions euler;  ///< Huber k, minimum samples (external terms and Q1: the columns')
  double knot_spacing_days = 10.0;
  int threads = 0;
  std::size_t min_samples_per_interval = 500;
};

struct EulerSplineResult {
  SplineFit fit;           ///< parameters α, β, γ [rad], then q10 … s̃11 [nT] with the external terms
  bool from_bins = false;  ///< fitted from linearized bins (the segments' samples at their fits)
  /// With from_bins: the bound on the second-order term left out (euler_linearization_bound_nT).
  double linearization_bound_nT = std::numeric_limits<double>::quiet_NaN();
  bool external = false;
  double q1_induction = 0.27;
  double correlation_time = 1.0;  ///< τ of the residuals [samples]

  /// The angles (and external terms) at time t with both σ, as a segment's result.
  [[nodiscard]] euler::EulerResult at(double t) const;
};

EulerSplineResult estimate_euler_spline(const EulerColumns& samples, double t_begin, double t_end,
                                        const EulerSplineOptions& o);

/// The bins of a segment's samples for the curve: 6 h, as the scalar ones.
inline constexpr double kEulerBinSeconds = 21600.0;

/// The samples of [t_begin, t_end) linearized at a segment's result `at` (its angles and,
/// with the external terms, its q10 … s̃11; where it has none, the closed-form rotation of
/// the samples and no external field), with the Huber k of `o` and the MAD of the residuals
/// at `at` as the scale, in bins of `bin_seconds`.
std::vector<LinearizedBin> linearize_samples(const EulerColumns& samples, const euler::EulerResult& at, double t_begin,
                                             double t_end, const euler::EulerOptions& o,
                                             double bin_seconds = kEulerBinSeconds);

/// Bound on the second-order term a bin's linearization leaves out, in nT: with δε the
/// curve's largest departure in the angles (rad) and δp in the external terms over the bin,
/// |B|max·|δε|² + 2·|δε|·|G|·|δp|, |G| ≤ 2 (the degree-1 design at LEO: (r/a)(1 + 0.27) and
/// the uniform part), from |R(ε+δ) − R(ε) − R'δ| ≤ |δ|²/2 · 2 per axis.
double euler_linearization_bound_nT(const LinearizedBin& bin, const SplineFit& fit);

/// The curve over [t_begin, t_end) from the segments' bins (fit_linearized on
/// UniformCubic::over_bins), the correlated σ from τ (the segments' correlation times,
/// weighted by their samples).
EulerSplineResult estimate_euler_spline(const std::vector<const LinearizedBin*>& bins, bool external, double q1,
                                        double tau, double t_begin, double t_end, const EulerSplineOptions& o);

/// The `spline` object of estimate-euler's JSON: knots, coefficients (deg,
/// nT), covariance blocks of coefficients at most three apart, the fit's
/// statistics, and `segments`: the curve at the middle of each segment given
/// (start and end MJD2000), with the keys of the segment records that apply.
/// Reads the curve back from euler_spline_json (its `segments` are not needed); throws
/// naming the key of a malformed object.
EulerSplineResult read_euler_spline_json(const nlohmann::json& j);

nlohmann::json euler_spline_json(const EulerSplineResult& s, const std::vector<std::array<double, 2>>& segments,
                                 double knot_spacing_days_requested);

}  // namespace fgmcal::spline
