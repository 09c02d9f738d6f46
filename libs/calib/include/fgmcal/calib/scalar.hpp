// Scalar calibration of the FGM against the CDSM field magnitude (section 2
// of the source paper).
//
// Model (ICD §2): F = S·P·B + b, so B = P⁻¹ S⁻¹ (F − b) and the residual of
// a pair is r = |P⁻¹ S⁻¹ (F − b)| − B_CDSM, with m = (b1..3, S1..3, u1..3).
// Optional terms, each off by default:
//  * time shift δ [s]: the FGM samples the field δ later than its tag says,
//    so it is compared with B_CDSM(t + δ) ≈ B_CDSM(t) + δ·dB_CDSM/dt;
//  * spacecraft disturbance: F − C·h with h = (solar-array current,
//    battery current, magnetorquer dipole x, y, z) from HK, C 3 × 5 [nT per unit];
//  * residual temperature terms: S_i(1 + ks_i ΔT), b_i + ko_i ΔT with
//    ΔT = T_sensor − T_ref (the pre-flight reference).
// The estimate minimises Σ ρ(r/σ) with Huber's ρ (threshold k·σ, σ from the
// MAD of the residuals) by iteratively reweighted Gauss–Newton with the
// analytic Jacobian; gross outliers (beyond `gross_sigma` robust σ) are
// rejected after a first robust pass. No I/O here.
#pragma once

#include <Eigen/Core>
#include <array>
#include <span>
#include <string>
#include <vector>

namespace fgmcal::calib {

/// One FGM–CDSM pair.
struct ScalarPair {
  double t = 0.0;                      //!< [s] TAI since 1958 (the FGM tag)
  std::array<double, 3> f_nT{};        //!< sensor output F after the pre-flight correction
  double b_cdsm_nT = 0.0;              //!< CDSM magnitude at t
  double db_cdsm_dt = 0.0;             //!< [nT/s] its rate (for the time-shift term)
  std::array<double, 5> hk{};          //!< HK quantities at t
  double dt_sensor_degC = 0.0;         //!< T_sensor − T_ref
  double t_sensor_degC = 0.0, t_electronics_degC = 0.0;
};

struct ScalarOptions {
  bool time_shift = false;
  bool hk_coupling = false;
  bool temperature_terms = false;
  double huber_k = 1.5;          ///< Huber threshold in robust σ
  double gross_sigma = 10.0;     ///< pairs beyond this many robust σ are rejected
  int max_iterations = 50;
  double tolerance = 1e-9;       ///< convergence: relative change of the robust cost
  std::size_t min_pairs = 3600;  ///< fewer usable pairs: the day is not fitted
  /// Of the column-scaled normal matrix: a day of orbit gives O(10); a field
  /// confined to a few degrees of one direction gives > 1e7.
  double max_condition = 1e6;
};

/// The parameters, in physical units.
struct ScalarParameters {
  std::array<double, 3> offsets_nT{0.0, 0.0, 0.0};
  std::array<double, 3> sensitivities{1.0, 1.0, 1.0};
  std::array<double, 3> nonorthogonality_deg{0.0, 0.0, 0.0};
  double time_shift_s = 0.0;
  std::array<std::array<double, 5>, 3> hk_coupling_nT{};
  std::array<double, 3> scale_per_degC{0.0, 0.0, 0.0};
  std::array<double, 3> offset_nT_per_degC{0.0, 0.0, 0.0};
};

struct ScalarResult {
  ScalarParameters parameters;
  ScalarParameters sigma;                 ///< 1σ of each parameter, same layout
  std::vector<std::string> names;         ///< of the estimated parameters, in covariance order
  Eigen::MatrixXd covariance;             ///< in the units of `names` (deg for angles)
  Eigen::MatrixXd correlation;
  int iterations = 0;
  bool converged = false;
  bool usable = false;
  std::string reason;                     ///< why not usable
  std::size_t n_pairs = 0;                ///< offered
  std::size_t n_used = 0;
  std::size_t n_rejected = 0;             ///< non-finite + gross outliers
  std::size_t n_rejected_nonfinite = 0;
  std::size_t n_rejected_outliers = 0;
  std::size_t n_downweighted = 0;         ///< beyond the Huber threshold at the end
  double rms_nT = 0.0;                    ///< of the residuals of the used pairs
  double robust_sigma_nT = 0.0;
  double condition = 0.0;
  double mean_t_sensor_degC = 0.0, mean_t_electronics_degC = 0.0;
};

/// Residual and its Jacobian row for one pair at parameters `x` (layout of
/// ScalarModel::names); exposed for the tests of the analytic derivatives.
class ScalarModel {
 public:
  explicit ScalarModel(const ScalarOptions& o);
  [[nodiscard]] int size() const { return n_; }
  [[nodiscard]] const std::vector<std::string>& names() const { return names_; }
  [[nodiscard]] Eigen::VectorXd initial() const;
  /// Parameter-dependent constants (trigonometry of the angles), computed once per x.
  struct Prepared {
    const double* x;
    double s1, c1, s2, c2, s3, c3, w;
  };
  [[nodiscard]] Prepared prepare(const double* x) const;
  [[nodiscard]] Prepared prepare(const Eigen::VectorXd& x) const { return prepare(x.data()); }
  double residual(const Prepared& q, const ScalarPair& p, double* jacobian_row) const;
  double residual(const Eigen::VectorXd& x, const ScalarPair& p, double* jacobian_row) const {
    return residual(prepare(x), p, jacobian_row);
  }
  [[nodiscard]] ScalarParameters unpack(const Eigen::VectorXd& x) const;
  /// The inverse of unpack: the parameters in the layout of names() (angles in rad).
  [[nodiscard]] Eigen::VectorXd pack(const ScalarParameters& p) const;

 private:
  ScalarOptions o_;
  int n_ = 9, i_shift_ = -1, i_hk_ = -1, i_temp_ = -1;
  std::vector<std::string> names_;
};

ScalarResult calibrate_scalar(std::span<const ScalarPair> pairs, const ScalarOptions& options = {});

/// The calibrated field in the FGM frame, B = P⁻¹ S⁻¹ (F − b − C·h), with the
/// temperature terms at ΔT = T_sensor − T_ref; `hk` may be null (no coupling).
/// Whether a parameter set carries an HK coupling (then the calibration needs the HK sample in force).
inline bool uses_hk_coupling(const ScalarParameters& p) {
  for (const auto& row : p.hk_coupling_nT)
    for (double v : row)
      if (v != 0.0) return true;
  return false;
}

/// ∂B/∂(b, S, u) of calibrated_field (u in rad) at parameters p, for the calibrated field B it gave
/// at ΔT: ∂B/∂b_i = −P⁻¹ e_i / S_i, ∂B/∂S_i = −P⁻¹ e_i (P B)_i / S_i, ∂B/∂u_k = −P⁻¹ (∂P/∂u_k) B,
/// with S_i in the first the effective sensitivity S_i (1 + ks_i ΔT). The HK coupling, the
/// temperature terms and the time shift are not among the columns.
Eigen::Matrix<double, 3, 9> calibrated_field_jacobian(const ScalarParameters& p, const Eigen::Vector3d& B, double dt_sensor_degC);

Eigen::Vector3d calibrated_field(const ScalarParameters& p, const std::array<double, 3>& f_nT, double dt_sensor_degC,
                                 const std::array<double, 5>* hk);

}  // namespace fgmcal::calib
