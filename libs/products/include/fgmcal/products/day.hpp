// The content of a day's calibrated product (ICD §7): one row per valid FGM
// sample of the UTC day, as columns ready for the CDF and CSV writers, with
// the flags of ICD §7.2 set from the data actually available.
//
// Conventions (ICD §2): B_FGM = calibrated sensor output in the orthogonal
// FGM frame; B_ASC = R(ε)ᵀ B_FGM; B_CRF = R(q)ᵀ B_ASC with q the star-tracker
// attitude at the sample; B_ITRF = C2T · B_CRF (IAU 2006/2000A); B_NEC from
// the geocentric spherical frame at the GPS position. q_NEC_CRF is the unit
// quaternion with R(q_NEC_CRF) = R_NEC_ITRF · C2T, stored in Swarm's order
// (q1, q2, q3, q4), q4 the scalar part, q4 ≥ 0 (ICD §7.1, issue 3).
// Geometry (attitude, position, Earth rotation) is evaluated at the tag plus
// the scalar calibration's time shift, as in the Euler estimation.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "fgmcal/auxdata/indices.hpp"
#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/calib/scalar.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/euler/day_geometry.hpp"
#include "fgmcal/euler/euler.hpp"
#include "fgmcal/products/applicable.hpp"
#include "fgmcal/spline/euler_spline.hpp"
#include "fgmcal/spline/scalar_spline.hpp"

namespace fgmcal::products {

inline constexpr double kFillDouble = -1.0e31;
inline constexpr std::uint32_t kFillUint4 = 4294967295u;

/// Flags_B bits (ICD §7.2).
enum FlagB : std::uint32_t {
  kNoAttitude = 1u << 0,
  kAttitudeInterpolated = 1u << 1,
  kScalarFromOtherDay = 1u << 2,
  kEulerFromOtherSegment = 1u << 3,
  kDfSpike = 1u << 4,
  kNoPosition = 1u << 5,  ///< no GPS sample within kPositionGapMaxS of the sample
};
/// Flags_F bit 0: no CDSM sample within ±1 s.
inline constexpr std::uint32_t kNoCdsm = 1u << 0;
/// Flags_Selection: the selection criteria (bits 0–5 of euler::Criterion).
inline constexpr std::uint32_t kFlagsSelectionMask = 0x3Fu;

/// Thresholds of ICD §7.2.
inline constexpr double kAttitudeGapInterpolatedS = 1.0;  ///< gaps longer than this are flagged interpolated
inline constexpr double kAttitudeGapMaxS = 10.0;          ///< gaps longer than this: no attitude
inline constexpr double kCdsmWindowS = 1.0;               ///< a CDSM sample within ±this, or F is FILLVAL
inline constexpr double kSpikeSigmas = 5.0;               ///< |dF| > this × the robust σ of the day's dF
/// A position where a GPS sample lies within this of the sample (ICD §7.2 bit 5): interpolated
/// or propagated from it (euler/day_geometry.hpp, kPositionReachS).
inline constexpr double kPositionGapMaxS = 60.0;

/// The scalar calibration applied to the day.
struct AppliedScalar {
  std::string date;                  ///< the day whose fit is applied
  bool own_day = true;               ///< false: the nearest usable day's (Flags_B bit 2)
  calib::ScalarParameters parameters, sigma;  ///< with a curve: its values at 12:00 UTC
  /// calibration.model = spline: the B-spline curve covering the day, evaluated at
  /// each sample's time (no step at midnight); null: the day's parameters above.
  std::shared_ptr<const spline::ScalarSplineResult> curve;
  long curve_revision = 0;           ///< the store's revision of the curve (the operators' handle)
  std::string curve_id;              ///< SHA-256 of the curve's coefficients (what the files name: reproducible)
  std::string curve_window;          ///< first date/day after the last of the curve's window
  /// The curve the previous day's product applies, when it is another one: the first
  /// `blend_s` of the day go from it to `curve` (weight 1 − smoothstep), so that the
  /// calibration is continuous across midnight whatever the refits changed.
  std::shared_ptr<const spline::ScalarSplineResult> curve_before;
  long curve_before_revision = 0;
  double blend_s = 3.0 * 3600.0;
  /// The applicability rule's history (the usable days' fits about the day, the curve in
  /// question: `curve` when it applies) and its decision for the day (applicable.hpp). Its
  /// covariance at each sample gives B_error; not own data: Flags_B bit 2.
  CalibrationHistory history;
  Decision decision;
  std::shared_ptr<const spline::ScalarSplineResult> rule_curve;  ///< the curve history.curve points into
  /// The day's noise level per component [nT] for B_error (the robust σ of the day's dF when 0).
  double noise_nT = 0.0;
};

/// A part of the day with what applies to its Euler angles (applicable.hpp).
struct EulerSpan {
  double t0 = 0.0, t1 = 0.0;
  Decision decision;
};

/// The Euler angles' rule: its history (the usable segments about the day, the curve in
/// question) and the parts of the day in time order, each with its decision: the part of each
/// usable segment in the day, and the parts no segment covers (split at the curve's window end).
struct AppliedEulerRule {
  CalibrationHistory history;
  std::shared_ptr<const spline::EulerSplineResult> curve;  ///< the curve history.curve points into
  std::vector<EulerSpan> spans;
  /// The span holding t (spans cover the day; beyond them, the nearest).
  [[nodiscard]] std::size_t span_at(double t) const;
};

/// A usable Euler segment that may be applied.
struct AppliedSegment {
  double t0 = 0.0, t1 = 0.0;         ///< [s] TAI since 1958, [t0, t1)
  std::string start_utc, end_utc;
  std::array<double, 3> euler_deg{}, sigma_arcsec{};  ///< σ with the along-track correlation (the honest one)
};

/// calibration.model = spline: the Euler angles as a B-spline curve, evaluated at each
/// sample's time (the segments then only say which rows lie in which segment).
struct AppliedEulerCurve {
  std::shared_ptr<const spline::EulerSplineResult> curve;  ///< null: the segments' angles
  long curve_revision = 0;
  std::string curve_id;              ///< SHA-256 of the curve's coefficients
  std::string curve_window;          ///< first date/last date (exclusive) of the curve's window
  /// The curve the previous day's product applies, when it is another one (as for the
  /// scalar curve: the first `blend_s` of the day go from it to `curve`).
  std::shared_ptr<const spline::EulerSplineResult> curve_before;
  long curve_before_revision = 0;
  double blend_s = 3.0 * 3600.0;
};

/// Thrown by compute_day when its cancel flag is raised (a service stopping): not a failure of the day.
struct Cancelled {};

struct DayInputs {
  const dataset::Dataset* data = nullptr;
  const auxdata::Preflight* preflight = nullptr;
  const auxdata::GeomagneticIndices* indices = nullptr;
  AppliedScalar scalar;
  std::vector<AppliedSegment> segments;  ///< at least one
  AppliedEulerCurve euler_curve;         ///< with a curve: its angles where the rule applies it
  AppliedEulerRule euler_rule;           ///< what applies to each part of the day
  euler::Selection selection;
  euler::Vec3 dipole_axis = euler::Vec3::UnitZ();  ///< of the reference model (for MLT)
  const std::atomic<bool>* cancel = nullptr;       ///< looked at every 16 384 rows; raised: throws Cancelled
  /// The day's geometry rows (euler/day_geometry.hpp) that the Euler estimation wrote, opened
  /// by open_geometry; null: computed here at each row's time shift.
  std::shared_ptr<euler::DayGeometry> geometry;
  /// What open_geometry looks for: the day cache file and the rest of its key.
  std::string geometry_file;
  const geomag::FieldModel* model = nullptr;  ///< the Euler estimation's reference model
  int model_nmax = 60;
  double model_node_spacing_s = 10.0;
  std::string model_id;                       ///< SHA-256 of the model files
};

struct DayColumns {
  std::size_t n = 0;
  std::vector<double> mjd2000, epoch, latitude_deg, longitude_deg, radius_m, f_nT, f_error_nT, df_nT;
  std::vector<double> b_fgm, b_nec, q_nec_crf;  ///< 3, 3 and 4 values per row (q: q1, q2, q3, q4 scalar)
  std::vector<double> b_error;                  ///< 3 per row [nT]: B_FGM's 1σ (ICD §7.1)
  std::vector<double> b_nec_model;              ///< 3 per row [nT]: the reference model in NEC
  std::vector<double> att_error_mdeg;           ///< the FGM→NEC rotation's 1σ from the angles applied
  std::vector<double> mlt_h;                    ///< magnetic local time (centred dipole) [h]
  std::vector<std::uint32_t> flags_b, flags_f, flags_selection;
  std::vector<std::size_t> segment;  ///< index into DayInputs::segments applied to each row
  double df_robust_sigma_nT = 0.0;   ///< of the day's dF (the spike threshold / kSpikeSigmas)
  double cdsm_noise_nT = 0.0;        ///< the day's CDSM noise level (third differences; F_error)
  std::map<std::string, std::size_t> counts;  ///< rows per flag name
  /// The geometry: "read" from the day cache, or "memory" (computed here).
  std::string geometry;
};

/// The product rows of the FGM samples in [t_from, t_to) (TAI seconds since 1958).
DayColumns compute_day(const DayInputs& in, double t_from, double t_to);

/// The day cache's rows for [t_from, t_to), opened, when `in.geometry_file` holds them for
/// this data, time shift and model (one time shift for the day: a daily fit, or a scalar
/// curve without a time-shift parameter); else null. With rows,
/// compute_day needs no attitude or position series.
std::shared_ptr<euler::DayGeometry> open_geometry(const DayInputs& in, double t_from, double t_to);

}  // namespace fgmcal::products
