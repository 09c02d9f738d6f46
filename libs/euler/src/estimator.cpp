// Euler-angle estimation: closed-form start, Huber IRLS, sandwich covariance.
#include <Eigen/Dense>
#include <algorithm>
#include <climits>
#include <cmath>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/euler/euler.hpp"
#include "fgmcal/robust/huber.hpp"
#include "fgmcal/robust/stats.hpp"

namespace fgmcal::euler {
namespace {

constexpr double kArcsecPerRad = frames::kRadToDeg * 3600.0;
constexpr double kA = geomag::kReferenceRadiusKm * 1e3;

double robust_sigma(const std::vector<double>& r) { return std::max(robust::mad_sigma(r), 1e-9); }

}  // namespace

Eigen::Matrix<double, 3, 6> external_design(double dst, const Vec3& r, double q1) {
  Eigen::Matrix<double, 3, 6> G;
  const Vec3 ez = Vec3::UnitZ(), ex = Vec3::UnitX(), ey = Vec3::UnitY();
  G.col(0) = -ez;
  G.col(1) = -ex;
  G.col(2) = -ey;
  const double rn = r.norm();
  const Vec3 rh = r / rn;
  const double k = q1 * std::pow(kA / rn, 3);
  auto dst_col = [&](const Vec3& e) { return Vec3(dst * (-e + k * (3.0 * e.dot(rh) * rh - e))); };
  G.col(3) = dst_col(ez);
  G.col(4) = dst_col(ex);
  G.col(5) = dst_col(ey);
  return G;
}

Vec3 external_field_itrf(const std::array<double, 6>& p, double dst, const Vec3& r, double q1) {
  const Eigen::Matrix<double, 6, 1> v(p.data());
  return external_design(std::isfinite(dst) ? dst : 0.0, r, q1) * v;
}

Mat3 wahba(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  Mat3 B = Mat3::Zero();
  for (std::size_t i = 0; i < a.size(); ++i) B += b[i] * a[i].transpose();
  return wahba(B);
}

Mat3 wahba(const Mat3& B) {
  const Eigen::JacobiSVD<Mat3> svd(B, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 d = Mat3::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

EulerResult estimate_euler(const std::vector<VectorSample>& all, const EulerOptions& o) {
  EulerResult res;
  std::vector<const VectorSample*> s;
  for (const auto& x : all) {
    if (x.flags != 0 || (o.external_dst && !std::isfinite(x.dst))) {
      ++res.n_rejected;
      continue;
    }
    s.push_back(&x);
  }
  if (s.size() < o.min_samples) {
    res.reason = "too few selected samples (" + std::to_string(s.size()) + ")";
    res.n_used = s.size();
    return res;
  }
  const int np = o.external_dst ? 9 : 3;
  // Closed form: R from the model field in the ASC frame to the measured FGM field.
  std::vector<Vec3> a(s.size()), b(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    a[i] = s[i]->dcm_asc_itrf * s[i]->b_model_itrf;
    b[i] = s[i]->b_fgm;
  }
  std::array<double, 3> e = rotation::euler323_from_dcm(wahba(a, b));
  std::array<double, 6> p{};
  std::vector<Eigen::Matrix<double, 3, 6>> G;
  if (o.external_dst) {
    G.resize(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) G[i] = external_design(s[i]->dst, s[i]->r_itrf_m, o.q1_induction);
  }
  std::vector<double> r(3 * s.size());
  robust::HuberNormal ne(np);
  double sigma = 0.0;
  // Sample i's model field in the ASC frame (with the external terms pv), and the Jacobian of its
  // residual b − R a' at it (column k: the row of component k).
  using Design = Eigen::Matrix<double, Eigen::Dynamic, 3>;
  auto model_asc = [&](std::size_t i, const Eigen::Matrix<double, 6, 1>& pv) {
    Vec3 bm = s[i]->b_model_itrf;
    if (o.external_dst) bm += G[i] * pv;
    return Vec3(s[i]->dcm_asc_itrf * bm);
  };
  auto jacobian = [&](std::size_t i, const Vec3& ai, const Mat3& R, const auto& D, Design& Jt) {
    for (int k = 0; k < 3; ++k) Jt.row(k) = -(D[k] * ai).transpose();
    if (o.external_dst) Jt.bottomRows(6) = -(R * s[i]->dcm_asc_itrf * G[i]).transpose();
  };
  // One pass: residuals (b − R a'), and the Huber-weighted normal equations (with the
  // sandwich sums) for threshold c.
  auto pass = [&](double c, bool normal) {
    const Mat3 R = rotation::dcm_from_euler323(e);
    const auto D = rotation::dcm_euler323_partials(e);
    const Eigen::Matrix<double, 6, 1> pv(p.data());
    if (normal) ne.reset(np, true);
    Design Jt(np, 3);
    for (std::size_t i = 0; i < s.size(); ++i) {
      const Vec3 ai = model_asc(i, pv);
      const Vec3 res3 = b[i] - R * ai;
      for (int k = 0; k < 3; ++k) r[3 * i + k] = res3[k];
      if (!normal) continue;
      jacobian(i, ai, R, D, Jt);
      for (int k = 0; k < 3; ++k) ne.add(Jt.col(k).data(), res3[k], c);
    }
    if (normal) ne.finish();
  };
  pass(0.0, false);
  sigma = robust_sigma(r);
  for (int it = 0; it < o.max_iterations; ++it) {
    pass(o.huber_k * sigma, true);
    sigma = robust_sigma(r);
    const Eigen::VectorXd dx = ne.step();
    for (int k = 0; k < 3; ++k) e[k] += dx[k];
    for (int k = 3; k < np; ++k) p[k - 3] += dx[k];
    ++res.iterations;
    if (ne.step_small(dx, sigma, 1e-2)) {
      res.converged = true;
      break;
    }
  }
  // Sandwich covariance at the solution.
  pass(o.huber_k * sigma, true);
  res.covariance = ne.sandwich_covariance(static_cast<double>(r.size()));
  // Bring the angles back to the principal ranges (β in [0, π]).
  const auto canonical = rotation::euler323_from_dcm(rotation::dcm_from_euler323(e));
  for (int k = 0; k < 3; ++k) {
    res.euler_deg[k] = canonical[k] * frames::kRadToDeg;
    res.sigma_arcsec[k] = std::sqrt(res.covariance(k, k)) * kArcsecPerRad;
  }
  if (o.external_dst) {
    for (int k = 0; k < 6; ++k) {
      res.external_nT[k] = p[k];
      res.external_sigma_nT[k] = std::sqrt(res.covariance(3 + k, 3 + k));
    }
  }
  // Along-track correlation: the residuals of neighbouring samples share unmodelled fields
  // (lithosphere beyond the model's degree, magnetospheric and ionospheric fields), so the
  // sandwich σ, which treats them as independent, is too small by √τ, with τ the integrated
  // autocorrelation time of the residuals (robust::correlation_time, as the joint inversion's
  // correlated σ), here the mean over the three FGM axes.
  {
    std::vector<double> t(s.size()), rk(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) t[i] = s[i]->t;
    double tau = 0.0;
    for (int k = 0; k < 3; ++k) {
      for (std::size_t i = 0; i < s.size(); ++i) rk[i] = r[3 * i + k];
      tau += robust::correlation_time(t, rk) / 3.0;
    }
    // Residuals also share fields over hours (an index read hourly, the ring current, the
    // dayside currents of one pass), which the lag sum along the series does not reach when
    // the selection leaves patches of minutes per orbit. The cluster-robust sandwich with
    // hours of time as clusters, A'⁻¹ (Σ_c g_c g_cᵀ) A'⁻¹ · C/(C − 1) with g_c the clusters'
    // summed scores Σ ψ J, gives what the angles' σ are with any correlation within an
    // hour; its ratio to the formal variance, averaged over the angles, is the τ used when
    // larger (with at least 8 clusters).
    const double h = o.huber_k * sigma;
    const Mat3 R = rotation::dcm_from_euler323(e);
    const auto D = rotation::dcm_euler323_partials(e);
    const Eigen::Matrix<double, 6, 1> pv(p.data());
    Eigen::MatrixXd Ap = Eigen::MatrixXd::Zero(np, np), Bc = Eigen::MatrixXd::Zero(np, np);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(np);
    Design Jt(np, 3);
    long cluster = LONG_MIN;
    int clusters = 0;
    for (std::size_t i = 0; i <= s.size(); ++i) {
      const long c = i < s.size() ? static_cast<long>(std::floor(s[i]->t / 3600.0)) : LONG_MAX;
      if (c != cluster) {
        if (cluster != LONG_MIN) {
          Bc += g * g.transpose();
          ++clusters;
        }
        g.setZero();
        cluster = c;
      }
      if (i == s.size()) break;
      jacobian(i, model_asc(i, pv), R, D, Jt);
      for (int k = 0; k < 3; ++k) {
        const double rk3 = r[3 * i + k];
        if (std::abs(rk3) <= h) Ap += Jt.col(k) * Jt.col(k).transpose();
        g += std::clamp(rk3, -h, h) * Jt.col(k);
      }
    }
    double tau_cluster = 0.0;
    if (clusters >= 8) {
      const Eigen::MatrixXd Ai = Ap.inverse();
      const Eigen::MatrixXd Vc = Ai * Bc * Ai * (clusters / (clusters - 1.0));
      for (int k = 0; k < 3; ++k) tau_cluster += Vc(k, k) / res.covariance(k, k) / 3.0;
    }
    res.correlation_time = std::isfinite(tau_cluster) ? std::max(tau, tau_cluster) : tau;
    for (int k = 0; k < 3; ++k) res.sigma_correlated_arcsec[k] = res.sigma_arcsec[k] * std::sqrt(res.correlation_time);
  }
  res.n_used = s.size();
  res.robust_sigma_nT = sigma;
  for (int k = 0; k < 3; ++k) {
    robust::Accumulator acc(0.0, 1.0, 0);
    for (std::size_t i = 0; i < s.size(); ++i) acc.add(r[3 * i + k]);
    res.residual_fgm[k] = acc.summary();
  }
  for (double v : r) res.n_downweighted += std::abs(v) > o.huber_k * sigma;
  const bool finite = res.covariance.allFinite();
  res.usable = res.converged && finite;
  if (!finite) res.reason = "non-finite covariance";
  else if (!res.converged) res.reason = "did not converge";
  return res;
}

Periodogram lomb_scargle(const std::vector<double>& t, const std::vector<double>& y, double pmin, double pmax, int nf) {
  Periodogram out;
  const std::size_t n = t.size();
  if (n < 4 || !(pmax > pmin)) return out;
  double mean = 0, var = 0;
  for (double v : y) mean += v;
  mean /= n;
  for (double v : y) var += (v - mean) * (v - mean);
  var /= (n - 1);
  if (!(var > 0)) return out;
  // Frequencies evenly spaced between 1/pmax and 1/pmin.
  const double fmin = 1.0 / pmax, fmax = 1.0 / pmin;
  for (int k = 0; k < nf; ++k) {
    const double f = fmin + (fmax - fmin) * k / (nf - 1);
    const double w = 2.0 * frames::kPi * f;
    double s2 = 0, c2 = 0;
    for (double ti : t) {
      s2 += std::sin(2 * w * ti);
      c2 += std::cos(2 * w * ti);
    }
    const double tau = std::atan2(s2, c2) / (2 * w);
    double yc = 0, ys = 0, cc = 0, ss = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double c = std::cos(w * (t[i] - tau)), s = std::sin(w * (t[i] - tau));
      yc += (y[i] - mean) * c;
      ys += (y[i] - mean) * s;
      cc += c * c;
      ss += s * s;
    }
    const double P = 0.5 * (yc * yc / cc + ys * ys / ss) / var;
    out.periods_days.push_back(1.0 / f);
    out.powers.push_back(P);
    if (P > out.power) {
      out.power = P;
      out.period_days = 1.0 / f;
    }
  }
  // Independent frequencies: about the number of samples (Horne & Baliunas 1986).
  const double M = static_cast<double>(n);
  out.false_alarm = 1.0 - std::pow(1.0 - std::exp(-out.power), M);
  return out;
}

Periodogram series_periodogram(const std::vector<double>& t_days, const std::vector<double>& y) {
  if (t_days.size() < 6 || y.size() != t_days.size())
    throw std::runtime_error(std::to_string(t_days.size()) + " usable segments, a periodogram needs 6");
  const double span = t_days.back() - t_days.front();
  const double step = span / static_cast<double>(t_days.size() - 1);
  return lomb_scargle(t_days, y, std::max(2.5 * step, 2.0), std::max(span, 3.0 * step));
}

ResidualStats model_residuals(const std::vector<VectorSample>& s, const EulerResult& r, const EulerOptions& o,
                              bool selected_only) {
  ResidualStats st;
  const Mat3 R = rotation::dcm_from_euler323_deg(r.euler_deg);
  for (const auto& x : s) {
    if (selected_only && x.flags != 0) continue;
    Vec3 bm = x.b_model_itrf;
    if (o.external_dst) bm += external_field_itrf(r.external_nT, x.dst, x.r_itrf_m, o.q1_induction);
    const Mat3 nec = frames::dcm_nec_from_itrf(frames::spherical_from_cartesian(x.r_itrf_m));
    const Vec3 meas = nec * (x.dcm_asc_itrf.transpose() * (R.transpose() * x.b_fgm));
    const Vec3 model = nec * bm;
    const Vec3 dn = meas - model;
    for (int k = 0; k < 3; ++k) st.necf[k].add(dn[k]);
    st.necf[3].add(x.b_fgm.norm() - bm.norm());
  }
  return st;
}

ResidualStats vfm_residuals(const std::vector<VectorSample>& s, const EulerResult& r,
                            const std::array<double, 3>& vfm_euler_deg, bool selected_only) {
  ResidualStats st;
  const Mat3 R = rotation::dcm_from_euler323_deg(r.euler_deg);
  const Mat3 Rv = rotation::dcm_from_euler323_deg(vfm_euler_deg);
  for (const auto& x : s) {
    if ((selected_only && x.flags != 0) || !x.b_vfm) continue;
    const Mat3 nec = frames::dcm_nec_from_itrf(frames::spherical_from_cartesian(x.r_itrf_m));
    const Vec3 fgm = nec * (x.dcm_asc_itrf.transpose() * (R.transpose() * x.b_fgm));
    const Vec3 vfm = nec * (x.dcm_asc_itrf.transpose() * (Rv.transpose() * *x.b_vfm));
    const Vec3 dn = fgm - vfm;
    for (int k = 0; k < 3; ++k) st.necf[k].add(dn[k]);
    st.necf[3].add(x.b_fgm.norm() - x.b_vfm->norm());
  }
  return st;
}

}  // namespace fgmcal::euler
