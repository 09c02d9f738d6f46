// Joint estimation of the FGM Euler angles and a spherical-harmonic field
// model (the self-consistent approach, section 3.2 of the source paper).
//
// Model (eq. 9 of the paper), a = 6371.2 km, one epoch (no secular variation):
//   V = a Σ_{n≤N_IN} (a/r)^{n+1} Σ_m (g cos mφ + h sin mφ) P_n^m
//     + a Σ_{n≤N_EX} (r/a)^n     Σ_m (q cos mφ + s sin mφ) P_n^m
//     + a Dst [(r/a) + Q1 (a/r)²] Σ_{m≤1} (q̃ cos mφ + s̃ sin mφ) P_1^m
// with geocentric (geographic) coordinates, plus the 3-2-3 angles ε of the
// FGM ← ASC rotation, one set for the period or one per segment.
//
// Data, all as residuals in the local geocentric frame:
//   MSS-1 vector: B_NEC,obs(ε) = M_NEC←ASC · R(ε)ᵀ · B_FGM (calibrated FGM data)
//   Swarm vector: B_NEC as delivered;  Swarm scalar: F (rows linearised about
//   the current model: ∂F = B̂ · ∂B).
// Huber-weighted Gauss–Newton: each iteration the scale of every data class
// (satellite × component) is re-estimated robustly, the normal equations are
// assembled in blocks of rows across threads (the design matrix never exists
// in full) and solved by Cholesky; convergence on the relative change of the
// misfit. Covariance: the inverse normal matrix times the misfit per degree
// of freedom.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "fgmcal/core/progress.hpp"

namespace fgmcal::invert {

enum class Kind : std::uint8_t { mss1_vector, swarm_vector, swarm_scalar };

/// One observation (a vector sample or a scalar value) with its geometry.
struct Observation {
  Kind kind = Kind::swarm_vector;
  double mjd2000 = 0.0;                //!< [d] UTC
  double r_km = 0.0, theta = 0.0, phi = 0.0;  //!< geocentric radius [km], colatitude, longitude [rad]
  double dst = 0.0;                    //!< [nT] at the time
  Eigen::Vector3d value = Eigen::Vector3d::Zero();  //!< B_FGM (MSS-1), B_NEC (Swarm vector) or (F, 0, 0)
  Eigen::Matrix3d nec_from_asc = Eigen::Matrix3d::Identity();  //!< MSS-1: dcm_NEC←ASC
  int segment = 0;                     //!< Euler-angle set (MSS-1)
};

/// Data classes for weights and statistics.
enum DataClass : int {
  kSwarmF = 0, kSwarmN, kSwarmE, kSwarmC, kMssN, kMssE, kMssC, kClassCount
};
const char* class_name(int c);

struct SolverOptions {
  int internal_degree = 19;
  int external_degree = 3;
  double q1_induction = 0.27;
  int euler_sets = 1;
  double huber_k = 1.5;
  int max_iterations = 20;
  double misfit_tolerance = 1e-4;  ///< relative change of the misfit that ends the iterations
  int threads = 0;                 ///< 0: the hardware's
  double max_condition = 1e13;     ///< of the Jacobi-scaled normal matrix
  progress::Callback progress;     ///< after each iteration (of max_iterations)
};

/// Parameter layout: internal (g, h) | external (q, s) | Dst (q̃10, q̃11, s̃11) | ε per set.
struct Layout {
  int ni = 0, ne = 0, nd = 3, sets = 1;
  [[nodiscard]] int internal_at() const { return 0; }
  [[nodiscard]] int external_at() const { return ni; }
  [[nodiscard]] int dst_at() const { return ni + ne; }
  [[nodiscard]] int euler_at(int set) const { return ni + ne + nd + 3 * set; }
  [[nodiscard]] int size() const { return ni + ne + nd + 3 * sets; }
};

struct Solution {
  Layout layout;
  Eigen::VectorXd parameters;       ///< Euler angles in radians
  Eigen::VectorXd sigma;            ///< 1σ of each parameter (same units): inverse normal matrix × misfit
  /// 1σ allowing for residuals correlated along the track (unmodelled field): σ times
  /// sqrt(τ), τ the integrated autocorrelation time of the residuals [samples] — of the
  /// MSS-1 classes for the angles, of all classes (weighted by count) otherwise.
  Eigen::VectorXd sigma_correlated;
  std::array<double, kClassCount> correlation_time{};  ///< τ per class [samples]
  bool converged = false;
  int iterations = 0;
  double condition = 0.0;           ///< of the Jacobi-scaled normal matrix at the solution
  double misfit_scale = 0.0;        ///< sqrt(Σ w r²/σ² / (N − p))
  std::vector<double> misfit_history;   ///< mean Huber loss per datum, start and after each iteration
  std::array<double, kClassCount> class_sigma{};  ///< robust scale per class [nT]
  std::vector<std::array<double, 3>> residuals;   ///< per observation, obs − model: NEC [nT] or (F, 0, 0)
  std::size_t n_data = 0;           ///< scalar values fitted (a vector counts 3)
  std::size_t n_downweighted = 0;
};

/// Starting point: internal coefficients (missing degrees are zero) and angles per set [rad].
struct Start {
  std::vector<double> internal;
  std::vector<std::array<double, 3>> euler_rad;
};

/// The estimation. Throws std::runtime_error with the reason when the normal
/// matrix is singular or too ill-conditioned (naming the least constrained parameter).
Solution solve(const std::vector<Observation>& obs, const SolverOptions& o, const Start& start);

/// Name of parameter k ("g_3^1", "q_1^0", "dst_q_1^1", "alpha[0]" …).
std::string parameter_name(const Layout& l, int k);

}  // namespace fgmcal::invert
