// Robust Gauss–Newton for the scalar calibration (see scalar.hpp for the model).
#include "fgmcal/calib/scalar.hpp"

#include "fgmcal/core/frames.hpp"
#include "fgmcal/robust/huber.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>

namespace fgmcal::calib {
constexpr double kDeg = frames::kDegToRad;

Eigen::Vector3d calibrated_field(const ScalarParameters& p, const std::array<double, 3>& f, double dT,
                                 const std::array<double, 5>* hk) {
  double y[3];
  for (int i = 0; i < 3; ++i) {
    double be = p.offsets_nT[i] + p.offset_nT_per_degC[i] * dT;
    if (hk)
      for (int k = 0; k < 5; ++k) be += p.hk_coupling_nT[i][k] * (*hk)[k];
    y[i] = (f[i] - be) / (p.sensitivities[i] * (1.0 + p.scale_per_degC[i] * dT));
  }
  const double s1 = std::sin(p.nonorthogonality_deg[0] * kDeg), c1 = std::cos(p.nonorthogonality_deg[0] * kDeg);
  const double s2 = std::sin(p.nonorthogonality_deg[1] * kDeg), s3 = std::sin(p.nonorthogonality_deg[2] * kDeg);
  const double w = std::sqrt(1.0 - s2 * s2 - s3 * s3);
  // P is lower triangular (ICD §2): B = P⁻¹ y by forward substitution.
  const double B1 = y[0], B2 = (y[1] + s1 * B1) / c1;
  return {B1, B2, (y[2] - s2 * B1 - s3 * B2) / w};
}

Eigen::Matrix<double, 3, 9> calibrated_field_jacobian(const ScalarParameters& p, const Eigen::Vector3d& B, double dT) {
  const double u1 = p.nonorthogonality_deg[0] * kDeg, u2 = p.nonorthogonality_deg[1] * kDeg, u3 = p.nonorthogonality_deg[2] * kDeg;
  const double s1 = std::sin(u1), c1 = std::cos(u1), s2 = std::sin(u2), c2 = std::cos(u2), s3 = std::sin(u3), c3 = std::cos(u3);
  const double w = std::sqrt(1.0 - s2 * s2 - s3 * s3);
  auto solve = [&](const Eigen::Vector3d& v) {  // P⁻¹ v, as in calibrated_field
    const double b1 = v[0], b2 = (v[1] + s1 * b1) / c1;
    return Eigen::Vector3d(b1, b2, (v[2] - s2 * b1 - s3 * b2) / w);
  };
  const Eigen::Vector3d y(B[0], -s1 * B[0] + c1 * B[1], s2 * B[0] + s3 * B[1] + w * B[2]);  // P B
  Eigen::Matrix<double, 3, 9> J;
  for (int i = 0; i < 3; ++i) {
    J.col(i) = -solve(Eigen::Vector3d::Unit(i) / (p.sensitivities[i] * (1.0 + p.scale_per_degC[i] * dT)));
    J.col(3 + i) = -solve(Eigen::Vector3d::Unit(i) * (y[i] / p.sensitivities[i]));
  }
  J.col(6) = -solve(Eigen::Vector3d(0.0, -c1 * B[0] - s1 * B[1], 0.0));
  J.col(7) = -solve(Eigen::Vector3d(0.0, 0.0, c2 * B[0] - s2 * c2 / w * B[2]));
  J.col(8) = -solve(Eigen::Vector3d(0.0, 0.0, c3 * B[1] - s3 * c3 / w * B[2]));
  return J;
}

ScalarModel::ScalarModel(const ScalarOptions& o) : o_(o) {
  names_ = {"b1", "b2", "b3", "S1", "S2", "S3", "u1", "u2", "u3"};
  n_ = 9;
  if (o.time_shift) {
    i_shift_ = n_++;
    names_.push_back("time_shift");
  }
  if (o.hk_coupling) {
    i_hk_ = n_;
    n_ += 15;
    static const char* cols[5] = {"solar_array", "battery", "mtq_x", "mtq_y", "mtq_z"};
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 5; ++k) names_.push_back("hk_" + std::to_string(i + 1) + "_" + cols[k]);
  }
  if (o.temperature_terms) {
    i_temp_ = n_;
    n_ += 6;
    for (int i = 0; i < 3; ++i) names_.push_back("ks" + std::to_string(i + 1));
    for (int i = 0; i < 3; ++i) names_.push_back("ko" + std::to_string(i + 1));
  }
}

Eigen::VectorXd ScalarModel::initial() const {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n_);
  x.segment<3>(3).setOnes();  // nominal sensitivities; offsets, angles and the rest zero
  return x;
}

namespace {
// sin and cos of an angle. The non-orthogonality angles are far below 0.05 rad, where
// the series to a⁹ and a¹⁰ leave out less than 1e-21 (relative): the libm values to
// rounding, in a fifth of the time (the spline fit prepares the model at every pair).
inline void sin_cos(double a, double& s, double& c) {
  if (!(std::abs(a) <= 0.05)) {
    s = std::sin(a);
    c = std::cos(a);
    return;
  }
  const double a2 = a * a;
  s = a * (1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0))));
  c = 1.0 - a2 / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0 * (1.0 - a2 / 90.0))));
}
}  // namespace

ScalarModel::Prepared ScalarModel::prepare(const double* x) const {
  Prepared q{x, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0};
  sin_cos(x[6], q.s1, q.c1);
  sin_cos(x[7], q.s2, q.c2);
  sin_cos(x[8], q.s3, q.c3);
  q.w = std::sqrt(1.0 - q.s2 * q.s2 - q.s3 * q.s3);
  return q;
}

double ScalarModel::residual(const Prepared& q, const ScalarPair& p, double* J) const {
  const double* x = q.x;
  const double dT = p.dt_sensor_degC;
  double se[3], y[3], fac[3];
  for (int i = 0; i < 3; ++i) {
    double be = x[i];
    fac[i] = 1.0;
    if (i_temp_ >= 0) {
      fac[i] = 1.0 + x[i_temp_ + i] * dT;
      be += x[i_temp_ + 3 + i] * dT;
    }
    if (i_hk_ >= 0) {
      for (int k = 0; k < 5; ++k) be += x[i_hk_ + 5 * i + k] * p.hk[k];
    }
    se[i] = x[3 + i] * fac[i];
    y[i] = (p.f_nT[i] - be) / se[i];
  }
  const double s1 = q.s1, c1 = q.c1, s2 = q.s2, c2 = q.c2, s3 = q.s3, c3 = q.c3, w = q.w;
  // B = P⁻¹ y by forward substitution (P lower triangular, ICD §2).
  const double B1 = y[0];
  const double B2 = (y[1] + s1 * B1) / c1;
  const double B3 = (y[2] - s2 * B1 - s3 * B2) / w;
  const double nb = std::sqrt(B1 * B1 + B2 * B2 + B3 * B3);
  const double shift = i_shift_ >= 0 ? x[i_shift_] : 0.0;
  const double r = nb - (p.b_cdsm_nT + shift * p.db_cdsm_dt);
  if (!J) return r;
  const double g1 = B1 / nb, g2 = B2 / nb, g3 = B3 / nb;
  // v = (∂B/∂y)ᵀ g, with ∂B/∂y = P⁻¹.
  const double v[3] = {g1 + g2 * s1 / c1 - g3 * (s2 + s3 * s1 / c1) / w, g2 / c1 - g3 * s3 / (c1 * w), g3 / w};
  for (int i = 0; i < 3; ++i) {
    J[i] = -v[i] / se[i];                // ∂r/∂b_i
    J[3 + i] = -v[i] * y[i] / x[3 + i];  // ∂r/∂S_i
  }
  const double dB2du1 = B1 + B2 * s1 / c1;
  J[6] = (g2 - g3 * s3 / w) * dB2du1;
  J[7] = g3 * (-c2 * B1 / w + B3 * s2 * c2 / (w * w));
  J[8] = g3 * (-c3 * B2 / w + B3 * s3 * c3 / (w * w));
  if (i_shift_ >= 0) J[i_shift_] = -p.db_cdsm_dt;
  if (i_hk_ >= 0) {
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 5; ++k) J[i_hk_ + 5 * i + k] = -v[i] * p.hk[k] / se[i];
  }
  if (i_temp_ >= 0) {
    for (int i = 0; i < 3; ++i) {
      J[i_temp_ + i] = -v[i] * y[i] * dT / fac[i];
      J[i_temp_ + 3 + i] = -v[i] * dT / se[i];
    }
  }
  return r;
}

ScalarParameters ScalarModel::unpack(const Eigen::VectorXd& x) const {
  ScalarParameters p;
  for (int i = 0; i < 3; ++i) {
    p.offsets_nT[i] = x[i];
    p.sensitivities[i] = x[3 + i];
    p.nonorthogonality_deg[i] = x[6 + i] / kDeg;
  }
  if (i_shift_ >= 0) p.time_shift_s = x[i_shift_];
  if (i_hk_ >= 0) {
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 5; ++k) p.hk_coupling_nT[i][k] = x[i_hk_ + 5 * i + k];
  }
  if (i_temp_ >= 0) {
    for (int i = 0; i < 3; ++i) {
      p.scale_per_degC[i] = x[i_temp_ + i];
      p.offset_nT_per_degC[i] = x[i_temp_ + 3 + i];
    }
  }
  return p;
}

Eigen::VectorXd ScalarModel::pack(const ScalarParameters& p) const {
  Eigen::VectorXd x(n_);
  for (int i = 0; i < 3; ++i) {
    x[i] = p.offsets_nT[i];
    x[3 + i] = p.sensitivities[i];
    x[6 + i] = p.nonorthogonality_deg[i] * kDeg;
  }
  if (i_shift_ >= 0) x[i_shift_] = p.time_shift_s;
  if (i_hk_ >= 0) {
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 5; ++k) x[i_hk_ + 5 * i + k] = p.hk_coupling_nT[i][k];
  }
  if (i_temp_ >= 0) {
    for (int i = 0; i < 3; ++i) {
      x[i_temp_ + i] = p.scale_per_degC[i];
      x[i_temp_ + 3 + i] = p.offset_nT_per_degC[i];
    }
  }
  return x;
}

namespace {

// Residuals of all active pairs, and (when `normal`) the Huber-weighted normal
// equations at threshold huber_c, with the sandwich sums when asked.
void evaluate(const ScalarModel& m, const Eigen::VectorXd& x, std::span<const ScalarPair> pairs,
              const std::vector<std::uint32_t>& active, std::vector<double>& r, double huber_c,
              robust::HuberNormal* normal, bool sandwich) {
  const ScalarModel::Prepared q = m.prepare(x);
  r.resize(active.size());
  if (!normal) {
    for (std::size_t k = 0; k < active.size(); ++k) r[k] = m.residual(q, pairs[active[k]], nullptr);
    return;
  }
  normal->reset(m.size(), sandwich);
  std::vector<double> jrow(static_cast<std::size_t>(m.size()));
  for (std::size_t k = 0; k < active.size(); ++k) {
    r[k] = m.residual(q, pairs[active[k]], jrow.data());
    normal->add(jrow.data(), r[k], huber_c);
  }
  normal->finish();
}

double scale(const std::vector<double>& r, std::vector<double>& scratch) {
  return std::max(robust::mad_sigma(r, scratch), 1e-6);
}

}  // namespace

ScalarResult calibrate_scalar(std::span<const ScalarPair> pairs, const ScalarOptions& o) {
  ScalarResult res;
  const ScalarModel model(o);
  const int n = model.size();
  res.names = model.names();
  res.n_pairs = pairs.size();

  // Non-finite pairs are rejected before anything else.
  std::vector<std::uint32_t> active;
  active.reserve(pairs.size());
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const ScalarPair& p = pairs[i];
    bool ok = std::isfinite(p.b_cdsm_nT) && std::isfinite(p.t) && std::isfinite(p.db_cdsm_dt) &&
              std::isfinite(p.dt_sensor_degC) && p.b_cdsm_nT > 0.0;
    for (double f : p.f_nT) ok = ok && std::isfinite(f);
    for (double h : p.hk) ok = ok && std::isfinite(h);
    if (ok) {
      active.push_back(static_cast<std::uint32_t>(i));
    } else {
      ++res.n_rejected_nonfinite;
    }
  }
  auto finish_unusable = [&](const std::string& why) {
    res.usable = false;
    res.reason = why;
    res.n_used = active.size();
    res.n_rejected = res.n_rejected_nonfinite + res.n_rejected_outliers;
    return res;
  };
  if (active.size() < std::max<std::size_t>(o.min_pairs, static_cast<std::size_t>(10 * n))) {
    return finish_unusable("too few pairs (" + std::to_string(active.size()) + ")");
  }

  Eigen::VectorXd x = model.initial();
  std::vector<double> r, scratch;
  robust::HuberNormal ne(n);
  // One Gauss–Newton step at x with Huber weights for scale σ; leaves r = residuals at x.
  auto gn_step = [&](double sigma, bool sandwich = false) -> Eigen::VectorXd {
    evaluate(model, x, pairs, active, r, o.huber_k * sigma, &ne, sandwich);
    return ne.step();
  };

  // Stage 1: robust iterations from the nominal parameters until the steps
  // are below the parameters' σ — close enough to judge outliers. The scale is the
  // MAD of the residuals at the start of each step (lagged by one iteration).
  evaluate(model, x, pairs, active, r, 0.0, nullptr, false);
  double sigma = scale(r, scratch);
  for (int it = 0; it < o.max_iterations; ++it) {
    const Eigen::VectorXd dx = gn_step(sigma);
    sigma = scale(r, scratch);
    x += dx;
    ++res.iterations;
    if (ne.step_small(dx, sigma, 1.0)) break;
  }
  // Stage 2: gross outliers out (residuals at the current x).
  evaluate(model, x, pairs, active, r, 0.0, nullptr, false);
  sigma = scale(r, scratch);
  {
    scratch.assign(r.begin(), r.end());
    const double med = robust::median_inplace(scratch);
    std::vector<std::uint32_t> kept;
    kept.reserve(active.size());
    for (std::size_t k = 0; k < active.size(); ++k) {
      if (std::abs(r[k] - med) <= o.gross_sigma * sigma) {
        kept.push_back(active[k]);
      } else {
        ++res.n_rejected_outliers;
      }
    }
    active.swap(kept);
  }
  if (active.size() < std::max<std::size_t>(o.min_pairs, static_cast<std::size_t>(10 * n))) {
    return finish_unusable("too few pairs after outlier rejection (" + std::to_string(active.size()) + ")");
  }
  // Stage 3: iterate to convergence on the cleaned set; the scale is settled.
  // Converged when a step is below 1 % of every parameter's σ (IRLS converges
  // linearly, about ×10 per step here); the pass of that last iteration gives
  // the residuals, weights and covariance at the solution.
  for (int it = 0; it < o.max_iterations; ++it) {
    const Eigen::VectorXd dx = gn_step(sigma, true);
    x += dx;
    ++res.iterations;
    if (ne.step_small(dx, sigma, 1e-2)) {
      res.converged = true;
      break;
    }
  }

  // Scale, weights, covariance (Huber sandwich) and statistics at the solution.
  const double c = o.huber_k * sigma;
  sigma = scale(r, scratch);
  const double m_used = static_cast<double>(active.size());
  double ss = 0.0;
  for (double v : r) {
    ss += v * v;
    res.n_downweighted += std::abs(v) > c;
  }
  res.rms_nT = std::sqrt(ss / m_used);
  res.robust_sigma_nT = sigma;
  res.n_used = active.size();
  res.n_rejected = res.n_rejected_nonfinite + res.n_rejected_outliers;
  for (std::uint32_t i : active) {
    res.mean_t_sensor_degC += pairs[i].t_sensor_degC;
    res.mean_t_electronics_degC += pairs[i].t_electronics_degC;
  }
  res.mean_t_sensor_degC /= m_used;
  res.mean_t_electronics_degC /= m_used;

  // Conditioning of the column-scaled normal matrix; the Huber sandwich covariance.
  res.condition = ne.scaled_condition();
  Eigen::MatrixXd cov = ne.sandwich_covariance(m_used);
  // Angles to degrees for reporting.
  Eigen::VectorXd unit = Eigen::VectorXd::Ones(n);
  for (int i = 6; i < 9; ++i) unit[i] = 1.0 / kDeg;
  cov = unit.asDiagonal() * cov * unit.asDiagonal();
  res.covariance = cov;
  const Eigen::VectorXd sd = cov.diagonal().cwiseSqrt();
  res.correlation = sd.cwiseInverse().asDiagonal() * cov * sd.cwiseInverse().asDiagonal();
  res.parameters = model.unpack(x);
  Eigen::VectorXd sd_internal = sd;
  for (int i = 6; i < 9; ++i) sd_internal[i] = sd[i] * kDeg;  // unpack converts back to degrees
  res.sigma = model.unpack(sd_internal);

  const bool finite = x.allFinite() && cov.allFinite();
  if (!finite) {
    res.usable = false;
    res.reason = "non-finite solution";
  } else if (!res.converged) {
    res.usable = false;
    res.reason = "did not converge in " + std::to_string(o.max_iterations) + " iterations";
  } else if (res.condition > o.max_condition) {
    res.usable = false;
    res.reason = "ill-conditioned (condition " + std::to_string(res.condition) + "): poor attitude coverage";
  } else {
    res.usable = true;
  }
  return res;
}

}  // namespace fgmcal::calib
