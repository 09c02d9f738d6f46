// Euler angles between the FGM and the star tracker against a reference
// field model (section 3.1 of the source paper).
//
// Geometry chain, per calibrated FGM sample (ICD §2):
//   B_FGM = R(ε) · R(q) · C2T(t)ᵀ · B_ITRF(model at the GPS position)
// with R(q) from the ASC quaternion (slerp to the FGM tag when the tags
// differ), C2T the CRF → ITRF matrix (IAU 2006/2000A) and R(ε) the 3-2-3
// rotation. The measured B_FGM = P⁻¹ S⁻¹ (F − b) uses the scalar calibration
// of the sample's day.
//
// The estimator minimises the vector residuals with Huber weights over a
// segment, from the closed-form solution of Wahba's problem (SVD of the
// cross-covariance), optionally with a degree-1 external field and its
// Dst-driven part (eq. 9 of the paper, Q1 = 0.27) estimated with the angles.
#pragma once

#include <Eigen/Core>
#include <array>
#include <map>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "fgmcal/auxdata/indices.hpp"
#include "fgmcal/auxdata/preflight.hpp"
#include "fgmcal/calib/daily.hpp"
#include "fgmcal/dataset/dataset.hpp"
#include "fgmcal/geomag/field_model.hpp"
#include "fgmcal/robust/stats.hpp"

namespace fgmcal::euler {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

/// One FGM sample with everything the estimator and the validation need.
struct VectorSample {
  double t = 0.0;            //!< [s] TAI since 1958
  double mjd2000 = 0.0;
  Vec3 b_fgm = Vec3::Zero();             //!< calibrated field, FGM frame [nT]
  Mat3 dcm_asc_itrf = Mat3::Identity();  //!< R(q) · C2Tᵀ
  Vec3 r_itrf_m = Vec3::Zero();
  Vec3 b_model_itrf = Vec3::Zero();      //!< reference model at the position [nT]
  std::optional<Vec3> b_vfm; //!< VFM sample at the same tag, VFM frame [nT]
  double dst = 0.0;          //!< interpolated Dst [nT] (NaN if unknown)
  double kp = 0.0, ddst_dt = 0.0, imf_by = 0.0;
  double mlt_h = 0.0, mlat_deg = 0.0, sza_deg = 0.0, lt_h = 0.0;  // dipole MLT, dipole latitude, solar zenith angle, local time
  std::uint32_t flags = 0;   ///< selection criteria that reject it (bits of Criterion)
};

/// Scalar calibration in force per UTC day (see calib::parameters_by_day).
using ScalarByDay = calib::ParametersByDay;

struct Selection;

struct GeometryOptions {
  double max_attitude_gap_s = 0.0;  ///< 0: 1.5 × the ASC cadence
  double max_position_gap_s = 0.0;  ///< 0: 1.5 × the GPS cadence
  int model_nmax = 60;
  /// The reference field exactly at nodes this far apart along the track, cubic between
  /// them (≤ 0.002 nT at degree 60 for 10 s; 0: exact at every sample).
  double model_node_spacing_s = 10.0;
  double min_spacing_s = 0.0;  ///< > 0: keep samples at least this far apart (decimation before selection)
  /// The day cache (day_geometry.hpp): the file holding a UTC day's geometry rows, given the
  /// date (YYYY-MM-DD). Used when the period is whole UTC days, one archive file each; unset
  /// or empty: rows in memory only.
  std::function<std::string(const std::string& date)> cache_file;
  std::string model_id;  ///< SHA-256 of the model files (the cache's key)
  /// Set: only the samples this selection keeps are returned (their flags 0); the others are
  /// counted per criterion in GeometryStats::unselected (a segment's fit needs no more, and
  /// a day's samples take a fifth of the memory with the night selection).
  const Selection* keep_selected = nullptr;
};

struct GeometryStats {
  std::size_t fgm = 0, built = 0, no_scalar = 0, no_attitude = 0, no_position = 0, decimated = 0;
  std::size_t cache_read = 0, cache_written = 0;  ///< days of the day cache read, and computed and written
  std::vector<std::string> cache_problems;        ///< why a day's cache file could not be written
  /// GeometryOptions::keep_selected: samples built but not kept, in all and per criterion.
  std::size_t unselected = 0;
  std::map<std::string, std::size_t> unselected_by;
  /// Northward equator crossings between consecutive built samples (< 120 s apart): time of
  /// the second sample, its local time and magnetic local time.
  struct Crossing {
    double t, lt_h, mlt_h;
  };
  std::vector<Crossing> ascending;
  GeometryStats& operator+=(const GeometryStats& o) {
    fgm += o.fgm;
    unselected += o.unselected;
    for (const auto& [k, v] : o.unselected_by) unselected_by[k] += v;
    ascending.insert(ascending.end(), o.ascending.begin(), o.ascending.end());
    cache_read += o.cache_read;
    cache_written += o.cache_written;
    cache_problems.insert(cache_problems.end(), o.cache_problems.begin(), o.cache_problems.end());
    built += o.built;
    no_scalar += o.no_scalar;
    no_attitude += o.no_attitude;
    no_position += o.no_position;
    decimated += o.decimated;
    return *this;
  }
};

/// Builds the samples of [t_from, t_to) (TAI s): calibration, interpolated
/// attitude and position, model field, indices and geometry for selection.
std::vector<VectorSample> build_samples(const dataset::Dataset& d, const ScalarByDay& scalar,
                                        const auxdata::Preflight& pre, const geomag::FieldModel& model,
                                        const auxdata::GeomagneticIndices& indices, double t_from, double t_to,
                                        const GeometryOptions& o, GeometryStats& stats);

// ---- Selection -----------------------------------------------------------
enum Criterion : std::uint32_t {
  kKp = 1u << 0,
  kDst = 1u << 1,
  kDstRate = 1u << 2,
  kImfBy = 1u << 3,
  kMlt = 1u << 4,
  kIndexMissing = 1u << 5,
  kLatitude = 1u << 6,
  kSza = 1u << 7,
};
const char* criterion_name(Criterion c);

struct Selection {
  std::optional<double> kp_max;                 ///< Kp ≤ kp_max (or < with strict)
  bool kp_strict = false;
  std::optional<double> dst_abs_max_nT;         ///< |Dst| < max (strict), or ≤ with dst_inclusive
  bool dst_inclusive = false;
  std::optional<double> ddst_dt_abs_max_nT_per_h;
  std::optional<double> imf_by_abs_max_nT;
  std::optional<std::array<double, 2>> mlt_window_h;  ///< [from, to), may wrap midnight
  std::optional<double> abs_mlat_max_deg;       ///< |dipole latitude| ≤ max
  std::optional<double> sza_min_deg;            ///< sun below the horizon by this much
  /// Presets: "none"; "paper" = |Dst| < 15 nT and Kp < 2 (section 3.1);
  /// "night" = paper + MLT 21–03 and |IMF By| < 3 nT.
  static Selection preset(const std::string& name);
};

/// The criteria (bits of Criterion) one sample fails; a missing index sets kIndexMissing.
std::uint32_t selection_flags(const Selection& sel, double kp, double dst, double ddst_dt, double imf_by, double mlt_h,
                              double mlat_deg, double sza_deg);

/// Sets the flags of each sample; returns the count of samples each criterion rejects.
std::map<std::string, std::size_t> apply_selection(std::vector<VectorSample>& s, const Selection& sel);

// ---- Estimator -------------------------------------------------------------
struct EulerOptions {
  bool external_dst = false;  ///< co-estimate q10, q11, s11 and q̃10, q̃11, s̃11
  double q1_induction = 0.27;
  double huber_k = 1.5;
  int max_iterations = 30;
  std::size_t min_samples = 500;
};

struct EulerResult {
  std::array<double, 3> euler_deg{};
  std::array<double, 3> sigma_arcsec{};  ///< the sandwich σ, as if the residuals were independent
  /// σ with the along-track correlation of the residuals: sigma_arcsec · √τ (the honest one).
  std::array<double, 3> sigma_correlated_arcsec{};
  double correlation_time = 1.0;         ///< τ of the residuals [samples], mean over the FGM axes
  std::array<double, 6> external_nT{};  ///< q10, q11, s11, q̃10, q̃11, s̃11 (with external_dst)
  std::array<double, 6> external_sigma_nT{};
  Eigen::MatrixXd covariance;           ///< angles [rad²] first, then the external terms
  std::size_t n_used = 0, n_rejected = 0, n_downweighted = 0;
  int iterations = 0;
  bool converged = false, usable = false;
  std::string reason;
  std::array<robust::Summary, 3> residual_fgm;  ///< per FGM axis [nT]
  double robust_sigma_nT = 0.0;
};

/// Wahba's problem: the rotation R minimising Σ |b_i − R a_i|² (SVD).
Mat3 wahba(const std::vector<Vec3>& a, const std::vector<Vec3>& b);
/// The same from the attitude profile matrix B = Σ b·aᵀ (summed by the caller, in the same order).
Mat3 wahba(const Mat3& profile);

/// Fits ε (and the external terms) to the samples whose flags are 0.
EulerResult estimate_euler(const std::vector<VectorSample>& s, const EulerOptions& o = {});

/// The external-field design in the ITRF: columns q10, q11, s11 (uniform
/// degree-1 field) and q̃10, q̃11, s̃11 (their Dst-driven part with induction Q1).
Eigen::Matrix<double, 3, 6> external_design(double dst, const Vec3& r_itrf_m, double q1);

/// The model field in the ITRF with the external terms of a result (for residuals).
Vec3 external_field_itrf(const std::array<double, 6>& p, double dst, const Vec3& r_itrf_m, double q1);

// ---- Periodogram -------------------------------------------------------------
struct Periodogram {
  double period_days = 0.0, power = 0.0, false_alarm = 1.0;
  std::vector<double> periods_days, powers;
};
/// Lomb–Scargle periodogram (Scargle 1982, normalised by the variance) of an
/// unevenly sampled series, periods from `min_period` to `max_period` days;
/// false-alarm probability 1 − (1 − e^−P)^M with M the number of independent frequencies.
Periodogram lomb_scargle(const std::vector<double>& t_days, const std::vector<double>& y, double min_period_days,
                         double max_period_days, int n_frequencies = 2000);
/// The periodogram of an Euler-angle series (one value per segment, at its middle): periods
/// from 2.5 mean spacings (at least 2 days) to the span (at least 3 mean spacings). The one
/// rule for the Euler service's stored periodograms, `fgmcal periodogram` and the report.
/// Needs 6 points (throws std::runtime_error otherwise).
Periodogram series_periodogram(const std::vector<double>& t_days, const std::vector<double>& y);

// ---- Validation ----------------------------------------------------------------
/// Per component N, E, C, F [nT]: statistics and a histogram of 0.5 nT bins over ±20 nT.
struct ResidualStats {
  /// N, E, C, F; histograms of 0.1 nT bins over ±20 nT (the report's Figs. 3 and 4).
  std::array<robust::Accumulator, 4> necf{robust::Accumulator(-20.0, 0.1, 400), robust::Accumulator(-20.0, 0.1, 400),
                                          robust::Accumulator(-20.0, 0.1, 400), robust::Accumulator(-20.0, 0.1, 400)};
  void merge(const ResidualStats& part) {
    for (int k = 0; k < 4; ++k) necf[k].merge(part.necf[k]);
  }
};
/// FGM − model in NEC (and F), for the selected samples, with the angles (and external terms) given.
ResidualStats model_residuals(const std::vector<VectorSample>& s, const EulerResult& r, const EulerOptions& o,
                              bool selected_only = true);
/// FGM − VFM, both rotated to NEC (VFM with ε_VFM from the pre-flight file).
ResidualStats vfm_residuals(const std::vector<VectorSample>& s, const EulerResult& r,
                            const std::array<double, 3>& vfm_euler_deg, bool selected_only = true);

}  // namespace fgmcal::euler
