// Attitude conventions of ICD §2.
//
// Quaternions are scalar first, q = (q0, q1, q2, q3), Hamilton convention, and
// describe the passive rotation (direction-cosine matrix) dcm_BA that maps
// components in frame A to frame B: v_B = R(q) · v_A, with R(q) exactly the
// matrix printed in ICD §2. q and −q are the same attitude.
//
// Euler angles are the "3-2-3" sequence ε = (α, β, γ):
// R(ε) = R3(γ) · R2(β) · R3(α), with the passive elementary rotations of ICD §2.
#pragma once

#include <Eigen/Core>
#include <array>

namespace fgmcal::rotation {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

struct Quaternion {
  double q0 = 1.0, q1 = 0.0, q2 = 0.0, q3 = 0.0;  //!< scalar first

  [[nodiscard]] double norm() const;
  [[nodiscard]] Quaternion normalized() const;
  /// The representative with q0 ≥ 0 (sign ambiguity removed).
  [[nodiscard]] Quaternion canonical() const;
  [[nodiscard]] Quaternion negated() const { return {-q0, -q1, -q2, -q3}; }
};

/// R(q) of ICD §2 (the quaternion is normalised first).
Mat3 dcm_from_quaternion(const Quaternion& q);
/// Inverse of dcm_from_quaternion, robust for every rotation; returns q0 ≥ 0.
Quaternion quaternion_from_dcm(const Mat3& dcm);
/// Angle between two attitudes [rad], insensitive to the sign of either.
double attitude_difference(const Quaternion& a, const Quaternion& b);
/// Spherical linear interpolation between attitudes (sign-safe: takes the short way), w in [0, 1].
Quaternion slerp(const Quaternion& a, const Quaternion& b, double w);

/// Passive elementary rotations of ICD §2.
Mat3 r2(double x);
Mat3 r3(double x);

/// R(ε) = R3(γ) R2(β) R3(α); angles in radians.
Mat3 dcm_from_euler323(const std::array<double, 3>& alpha_beta_gamma);
/// The same with the angles in degrees.
Mat3 dcm_from_euler323_deg(const std::array<double, 3>& alpha_beta_gamma_deg);
/// ∂R/∂α, ∂R/∂β, ∂R/∂γ of dcm_from_euler323.
std::array<Mat3, 3> dcm_euler323_partials(const std::array<double, 3>& alpha_beta_gamma);
/// Angles from a rotation matrix: β in [0, π], α and γ in (−π, π]. At β = 0
/// or π only α ± γ is defined; α is then set to 0 and γ carries the rotation.
std::array<double, 3> euler323_from_dcm(const Mat3& dcm);

}  // namespace fgmcal::rotation
