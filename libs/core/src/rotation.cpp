// Quaternions of ICD §2, elementary rotations and the 3-2-3 Euler angles
// with their partial derivatives (see rotation.hpp).
#include "fgmcal/core/rotation.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>

#include "fgmcal/core/frames.hpp"

namespace fgmcal::rotation {

double Quaternion::norm() const { return std::sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3); }

Quaternion Quaternion::normalized() const {
  const double n = norm();
  if (!(n > 0.0) || !std::isfinite(n)) throw std::invalid_argument("quaternion of zero or non-finite norm");
  return {q0 / n, q1 / n, q2 / n, q3 / n};
}

Quaternion Quaternion::canonical() const { return q0 < 0.0 ? negated() : *this; }

Mat3 dcm_from_quaternion(const Quaternion& q_in) {
  // ICD §2 gives the passive matrix, which is the transpose of Eigen's
  // (active) rotation matrix of the same Hamilton quaternion.
  const Quaternion q = q_in.normalized();
  return Eigen::Quaterniond(q.q0, q.q1, q.q2, q.q3).toRotationMatrix().transpose();
}

Quaternion quaternion_from_dcm(const Mat3& dcm) {
  // Eigen's conversion (Shepperd's method) is stable for every rotation.
  const Eigen::Quaterniond e(Mat3(dcm.transpose()));
  return Quaternion{e.w(), e.x(), e.y(), e.z()}.normalized().canonical();
}

double attitude_difference(const Quaternion& a, const Quaternion& b) {
  const Quaternion x = a.normalized(), y = b.normalized();
  // Relative rotation conj(x)⊗y: its vector part is sin(θ/2), its scalar cos(θ/2).
  // atan2 of the two keeps full precision for tiny angles (acos of the dot does not).
  const double w = x.q0 * y.q0 + x.q1 * y.q1 + x.q2 * y.q2 + x.q3 * y.q3;
  const double vx = x.q0 * y.q1 - x.q1 * y.q0 - x.q2 * y.q3 + x.q3 * y.q2;
  const double vy = x.q0 * y.q2 + x.q1 * y.q3 - x.q2 * y.q0 - x.q3 * y.q1;
  const double vz = x.q0 * y.q3 - x.q1 * y.q2 + x.q2 * y.q1 - x.q3 * y.q0;
  return 2.0 * std::atan2(std::sqrt(vx * vx + vy * vy + vz * vz), std::abs(w));
}

Quaternion slerp(const Quaternion& a, const Quaternion& b, double w) {
  const Quaternion x = a.normalized();
  Quaternion y = b.normalized();
  if (x.q0 * y.q0 + x.q1 * y.q1 + x.q2 * y.q2 + x.q3 * y.q3 < 0.0) y = y.negated();
  const Eigen::Quaterniond ex(x.q0, x.q1, x.q2, x.q3), ey(y.q0, y.q1, y.q2, y.q3);
  const Eigen::Quaterniond r = ex.slerp(w, ey);
  return Quaternion{r.w(), r.x(), r.y(), r.z()}.normalized();
}

Mat3 r2(double x) {
  const double c = std::cos(x), s = std::sin(x);
  Mat3 m;
  m << c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c;
  return m;
}

Mat3 r3(double x) {
  const double c = std::cos(x), s = std::sin(x);
  Mat3 m;
  m << c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0;
  return m;
}

Mat3 dcm_from_euler323(const std::array<double, 3>& e) { return r3(e[2]) * r2(e[1]) * r3(e[0]); }

Mat3 dcm_from_euler323_deg(const std::array<double, 3>& e) {
  constexpr double d = frames::kDegToRad;
  return dcm_from_euler323({e[0] * d, e[1] * d, e[2] * d});
}

std::array<Mat3, 3> dcm_euler323_partials(const std::array<double, 3>& e) {
  auto d3 = [](double x) {
    Mat3 m;
    m << -std::sin(x), std::cos(x), 0, -std::cos(x), -std::sin(x), 0, 0, 0, 0;
    return m;
  };
  auto d2 = [](double x) {
    Mat3 m;
    m << -std::sin(x), 0, -std::cos(x), 0, 0, 0, std::cos(x), 0, -std::sin(x);
    return m;
  };
  return {r3(e[2]) * r2(e[1]) * d3(e[0]), r3(e[2]) * d2(e[1]) * r3(e[0]), d3(e[2]) * r2(e[1]) * r3(e[0])};
}

std::array<double, 3> euler323_from_dcm(const Mat3& m) {
  // From R3(γ)R2(β)R3(α): m20 = sβ cα, m21 = sβ sα, m22 = cβ, m02 = −cγ sβ, m12 = sγ sβ;
  // the upper 2×2 block gives (1+cβ)·(cos, sin)(α+γ) and (1−cβ)·(−cos, sin)(γ−α).
  const double sb = std::hypot(m(2, 0), m(2, 1));
  const double beta = std::atan2(sb, m(2, 2));
  constexpr double kLock = 1e-12;  // sin β below which α and γ are not separable
  if (sb > kLock) {
    return {std::atan2(m(2, 1), m(2, 0)), beta, std::atan2(m(1, 2), -m(0, 2))};
  }
  if (m(2, 2) > 0.0) {  // β ≈ 0: R ≈ R3(α + γ)
    return {0.0, beta, std::atan2(m(0, 1) - m(1, 0), m(0, 0) + m(1, 1))};
  }
  // β ≈ π: R ≈ R3(γ) R2(π) R3(α), only γ − α is defined.
  return {0.0, beta, std::atan2(m(0, 1) + m(1, 0), m(1, 1) - m(0, 0))};
}

}  // namespace fgmcal::rotation
